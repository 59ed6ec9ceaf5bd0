// Writes seed files with Sinew's own writers for tests/fuzz/make_corpus.py:
//   sinew_fuzz_seed vdb IN OUT    reads any volume IN, writes it to OUT as a VDB ("ct" grid)
//   sinew_fuzz_seed nrrd IN OUT   ... as a float gzip NRRD
#include <sinew/error.h>
#include <sinew/io.h>

#include <cstdio>
#include <string>

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s vdb|nrrd IN OUT\n", argv[0]);
    return 2;
  }
  const std::string what = argv[1];
  try {
    const sinew::Volume v = sinew::read_volume(argv[2]);
    if (what == "vdb")
      sinew::write_vdb(argv[3], {{"ct", &v, v.value_range()[0]}});
    else if (what == "nrrd")
      sinew::write_nrrd(argv[3], v);
    else
      return 2;
  } catch (const sinew::Error& e) {
    std::fprintf(stderr, "sinew_fuzz_seed: %s\n", e.what());
    return 1;
  }
  return 0;
}
