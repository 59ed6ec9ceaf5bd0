cmake_minimum_required(VERSION 3.20)
project(sinew VERSION 0.1.0 LANGUAGES CXX)

# What to build. Only the packages an enabled part needs are looked for: with the tests and
# benchmarks off, neither GoogleTest nor Google Benchmark has to be installed.
option(SINEW_BUILD_PYTHON "Build the Python module and stage the add-on package and its zip" ON)
option(SINEW_BUILD_TESTS "Build the C++ tests (needs GoogleTest)" ON)
option(SINEW_BUILD_BENCHMARKS "Build the Google Benchmark binaries (needs Google Benchmark)" ON)
# Reliability builds (docs/reliability.md), each in a build folder of its own:
# SINEW_SANITIZE instruments every target we build (`./run sanitize`: address,undefined with
# gcc); SINEW_BUILD_FUZZERS builds the libFuzzer targets in tests/fuzz (clang only) against an
# ASan+UBSan, coverage-instrumented core (`./run fuzz`).
set(SINEW_SANITIZE "" CACHE STRING
    "Sanitizers for every target we build, as -fsanitize= takes them (e.g. address,undefined)")
option(SINEW_BUILD_FUZZERS "Build the libFuzzer targets in tests/fuzz (needs clang and libFuzzer)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Release unless the user chose a build type (single-config generators only; a multi-config
# generator picks the configuration at build time).
get_property(SINEW_MULTI_CONFIG GLOBAL PROPERTY GENERATOR_IS_MULTI_CONFIG)
if(NOT SINEW_MULTI_CONFIG AND NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type (Debug, Release, RelWithDebInfo, MinSizeRel)" FORCE)
  set_property(CACHE CMAKE_BUILD_TYPE PROPERTY STRINGS Debug Release RelWithDebInfo MinSizeRel)
endif()

if(SINEW_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SINEW_BUILD_FUZZERS needs clang (libFuzzer is clang's), not "
                        "${CMAKE_CXX_COMPILER_ID}: configure a build folder of its own with "
                        "CC=clang CXX=clang++ (Debian: clang and libclang-rt-14-dev), or run ./run fuzz")
  endif()
  if(NOT SINEW_SANITIZE)
    set(SINEW_SANITIZE address,undefined)  # a finding is a sanitizer report, not only a crash
  endif()
endif()
if(SINEW_SANITIZE)
  # Every report ends the process (UBSan only prints by default), with stacks that name lines.
  # One exception: alignment reports stay recoverable so that tests/sanitizers/ubsan.supp can
  # name the one in TBB's concurrent_hash_map (OpenVDB's accessor registry); run with
  # UBSAN_OPTIONS=halt_on_error=1, every other alignment report still ends the process.
  add_compile_options(-fsanitize=${SINEW_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  if(SINEW_SANITIZE MATCHES "undefined|alignment")
    add_compile_options(-fsanitize-recover=alignment)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
      add_compile_options(-fsanitize-ignorelist=${PROJECT_SOURCE_DIR}/tests/sanitizers/ubsan-ignorelist.txt)
    endif()
  endif()
  add_link_options(-fsanitize=${SINEW_SANITIZE})
endif()
if(SINEW_BUILD_FUZZERS)
  # Coverage feedback in the core too; the fuzz targets add libFuzzer's main (tests/fuzz).
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# A pybind11 module with hidden visibility segfaults in openvdb::initialize() (DESIGN 8):
# the core library and the module keep default visibility.
set(CMAKE_CXX_VISIBILITY_PRESET default)
set(CMAKE_VISIBILITY_INLINES_HIDDEN OFF)

# Warnings on every target we build (core, module, tests, benchmarks); never -Werror.
function(sinew_warnings target)
  target_compile_options(${target} PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Wall -Wextra>)
endfunction()

# Debian ships OpenVDB's FindOpenVDB.cmake outside CMake's search path (DESIGN 8). A hint, not
# forced: point it elsewhere, or empty it when OpenVDB's module is already on CMAKE_MODULE_PATH.
if(CMAKE_LIBRARY_ARCHITECTURE)
  set(SINEW_DEFAULT_OPENVDB_MODULE_DIR /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB)
else()
  set(SINEW_DEFAULT_OPENVDB_MODULE_DIR /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
endif()
set(SINEW_OPENVDB_MODULE_DIR ${SINEW_DEFAULT_OPENVDB_MODULE_DIR} CACHE PATH
    "Folder holding OpenVDB's FindOpenVDB.cmake (appended to CMAKE_MODULE_PATH when it exists)")
if(SINEW_OPENVDB_MODULE_DIR AND IS_DIRECTORY "${SINEW_OPENVDB_MODULE_DIR}")
  list(APPEND CMAKE_MODULE_PATH "${SINEW_OPENVDB_MODULE_DIR}")
endif()

find_package(OpenVDB)
if(NOT OpenVDB_FOUND)
  message(FATAL_ERROR "OpenVDB not found: install libopenvdb-dev and libboost-iostreams-dev, or set "
                      "SINEW_OPENVDB_MODULE_DIR to the folder holding FindOpenVDB.cmake")
endif()
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(ZLIB REQUIRED)
find_package(GDCM REQUIRED)

if(SINEW_BUILD_PYTHON)
  # Blender 3.4 from Debian runs the system Python 3.11, not the python3 first on PATH
  # (DESIGN 8). A default: -DPython_EXECUTABLE=... overrides it.
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH
      "Python the module is built for (the one Blender runs)")
  find_package(Python 3.11 EXACT COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 CONFIG REQUIRED)
endif()
if(SINEW_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()
if(SINEW_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# Where the importable add-on package is staged in the build tree (the module is built into
# it, the Python sources are mirrored into it) and where `cmake --install` puts it.
include(GNUInstallDirs)
set(SINEW_ADDON_STAGE_DIR ${PROJECT_BINARY_DIR}/addon/sinew)
set(SINEW_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/sinew CACHE STRING
    "Install folder (relative to the prefix) of sinew-addon.zip and of the package addon/sinew")

add_subdirectory(native)
if(SINEW_BUILD_TESTS OR SINEW_BUILD_BENCHMARKS)
  add_subdirectory(tests)
endif()
if(SINEW_BUILD_PYTHON)
  add_subdirectory(addon)
endif()
if(SINEW_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
