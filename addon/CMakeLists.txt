# The installable add-on: Blender Preferences > Add-ons > Install... takes this zip.
set(SINEW_ADDON_ZIP ${PROJECT_BINARY_DIR}/sinew-addon.zip)
file(GLOB_RECURSE SINEW_ADDON_PY CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sinew/*.py)
add_custom_command(
  OUTPUT ${SINEW_ADDON_ZIP}
  COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/make_zip.py
          ${CMAKE_CURRENT_SOURCE_DIR}/sinew ${SINEW_ADDON_ZIP}
  DEPENDS _native ${SINEW_ADDON_PY} ${CMAKE_CURRENT_SOURCE_DIR}/make_zip.py
  COMMENT "Packing the Blender add-on zip")
add_custom_target(addon_zip ALL DEPENDS ${SINEW_ADDON_ZIP})
