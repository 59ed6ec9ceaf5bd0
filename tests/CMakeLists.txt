# C++ tests and benchmarks. The Python, Blender and UI tests are run by `./run test` against
# the package staged in the build tree (SINEW_ADDON_DIR, see addon/CMakeLists.txt).
set(SINEW_TEST_DATA_DEFINITIONS
  SINEW_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
  SINEW_DEMO_DATA="${PROJECT_SOURCE_DIR}/data/demo")

if(SINEW_BUILD_TESTS)
  file(GLOB SINEW_CPP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/*.cpp)
  add_executable(sinew_tests ${SINEW_CPP_TESTS})
  target_link_libraries(sinew_tests PRIVATE sinew_core GTest::gtest_main)
  target_compile_definitions(sinew_tests PRIVATE ${SINEW_TEST_DATA_DEFINITIONS})
  sinew_warnings(sinew_tests)
  include(GoogleTest)
  gtest_discover_tests(sinew_tests DISCOVERY_TIMEOUT 60)
endif()

if(SINEW_BUILD_BENCHMARKS)
  # Each benchmark is its own Google Benchmark binary (build/tests/bench_*), run by
  # `./run bench` with the Python benchmarks in bench/*.py.
  file(GLOB SINEW_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  foreach(src ${SINEW_BENCHES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE sinew_core benchmark::benchmark)
    target_compile_definitions(${name} PRIVATE ${SINEW_TEST_DATA_DEFINITIONS})
    sinew_warnings(${name})
  endforeach()
endif()
