// NRRD with a detached header (.nhdr): the input is the header, then each data file after the
// separator "\n--8<--\n", written as d0.raw, d1.raw, ... so that `data file: d0.raw`,
// `data file: d%d.raw 0 1 1` and `data file: LIST` all find theirs.
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto parts = sinew_fuzz::split_files(data, size);
  sinew_fuzz::Files files;
  const std::string path = files.put("x.nhdr", parts[0]);
  for (std::size_t i = 1; i < parts.size(); ++i) files.put("d" + std::to_string(i - 1) + ".raw", parts[i]);
  sinew_fuzz::read_guarded([&] { return sinew::read_nrrd(path); });
  return 0;
}
