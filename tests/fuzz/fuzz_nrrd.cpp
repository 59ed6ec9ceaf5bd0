// NRRD with the data attached (.nrrd): raw, gzip and ascii encodings, every sample type.
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  sinew_fuzz::Files files;
  const std::string path = files.put("x.nrrd", {reinterpret_cast<const char*>(data), size});
  sinew_fuzz::read_guarded([&] { return sinew::read_nrrd(path); });
  return 0;
}
