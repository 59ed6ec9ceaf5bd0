// MetaImage: one part is an .mha (ElementDataFile = LOCAL); more parts are an .mhd header and
// its data files d0.raw, d1.raw, ... (each also as d0.zraw, ... for CompressedData = True).
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto parts = sinew_fuzz::split_files(data, size);
  sinew_fuzz::Files files;
  const std::string path = files.put(parts.size() == 1 ? "x.mha" : "x.mhd", parts[0]);
  for (std::size_t i = 1; i < parts.size(); ++i) {
    files.put("d" + std::to_string(i - 1) + ".raw", parts[i]);
    files.put("d" + std::to_string(i - 1) + ".zraw", parts[i]);
  }
  sinew_fuzz::read_guarded([&] { return sinew::read_metaimage(path); });
  return 0;
}
