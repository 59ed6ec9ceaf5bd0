// OpenVDB files: the first float grid (stream header, metadata, transform, topology, blosc or
// zip buffers all come from the input).
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  sinew_fuzz::Files files;
  const std::string path = files.put("x.vdb", {reinterpret_cast<const char*>(data), size});
  sinew_fuzz::read_guarded([&] { return sinew::read_vdb(path); });
  return 0;
}
