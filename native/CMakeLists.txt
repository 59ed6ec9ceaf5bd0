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
target_compile_options(sinew_core PRIVATE -Wall -Wextra)
# Lets GCC turn the voxelizer's float comparisons into vector selects; results stay IEEE exact.
set_source_files_properties(src/voxelize.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)

# The Python module: type conversion only. It is built into the add-on package folder so
# `addon/` is importable as-is from python3 and Blender.
file(GLOB SINEW_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/*.cpp)
pybind11_add_module(_native MODULE ${SINEW_BINDING_SOURCES})
target_link_libraries(_native PRIVATE sinew_core)
set_target_properties(_native PROPERTIES
  CXX_VISIBILITY_PRESET default
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_SOURCE_DIR}/addon/sinew)
