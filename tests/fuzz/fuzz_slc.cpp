// VTK SLC: header, icon and raw or run-length encoded 8-bit slices.
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  sinew_fuzz::Files files;
  const std::string path = files.put("x.slc", {reinterpret_cast<const char*>(data), size});
  sinew_fuzz::read_guarded([&] { return sinew::read_slc(path); });
  return 0;
}
