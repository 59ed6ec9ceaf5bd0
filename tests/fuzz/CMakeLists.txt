# libFuzzer targets, one per reader (docs/reliability.md): built by SINEW_BUILD_FUZZERS with
# clang, against the core as the top CMakeLists instruments it (ASan, UBSan, coverage).
# `./run fuzz` configures this build in a folder of its own and runs every target.
set(SINEW_FUZZ_TARGETS nrrd nrrd_detached metaimage nifti slc raw vdb dicom)
foreach(name ${SINEW_FUZZ_TARGETS})
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE sinew_core)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  sinew_warnings(fuzz_${name})
endforeach()
target_link_libraries(fuzz_nifti PRIVATE ZLIB::ZLIB)

# Writes VDB and NRRD seeds with Sinew's own writers (make_corpus.py).
add_executable(sinew_fuzz_seed seed_tool.cpp)
target_link_libraries(sinew_fuzz_seed PRIVATE sinew_core)
sinew_warnings(sinew_fuzz_seed)
