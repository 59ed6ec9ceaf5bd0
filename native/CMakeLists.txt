# Core library: everything numeric, no Blender, no Python. New .cpp files under src/ are
# picked up without editing this file.
file(GLOB SINEW_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(sinew_core STATIC ${SINEW_CORE_SOURCES})
target_include_directories(sinew_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                      PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(sinew_core PUBLIC SINEW_VERSION="${PROJECT_VERSION}")
target_link_libraries(sinew_core PUBLIC Eigen3::Eigen OpenVDB::openvdb TBB::tbb ZLIB::ZLIB
                                 PRIVATE gdcmMSFF)
target_include_directories(sinew_core PRIVATE ${GDCM_INCLUDE_DIRS})
# Default visibility, like the module (DESIGN 8).
set_target_properties(sinew_core PROPERTIES CXX_VISIBILITY_PRESET default VISIBILITY_INLINES_HIDDEN OFF)
sinew_warnings(sinew_core)
# Lets GCC turn the voxelizer's float comparisons into vector selects; results stay IEEE exact.
set_source_files_properties(src/voxelize.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)

if(SINEW_BUILD_PYTHON)
  # The Python module: type conversion only. It is built into the staged add-on package in
  # the build tree (SINEW_ADDON_STAGE_DIR), never into the sources; `$<1:...>` keeps
  # multi-config generators from adding a per-configuration subfolder.
  file(GLOB SINEW_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/*.cpp)
  pybind11_add_module(_native MODULE ${SINEW_BINDING_SOURCES})
  target_link_libraries(_native PRIVATE sinew_core)
  set_target_properties(_native PROPERTIES
    CXX_VISIBILITY_PRESET default
    VISIBILITY_INLINES_HIDDEN OFF
    LIBRARY_OUTPUT_DIRECTORY $<1:${SINEW_ADDON_STAGE_DIR}>)
  sinew_warnings(_native)
  install(TARGETS _native LIBRARY DESTINATION ${SINEW_INSTALL_DIR}/addon/sinew COMPONENT addon)
endif()
