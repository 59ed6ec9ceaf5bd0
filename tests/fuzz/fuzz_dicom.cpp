// DICOM through GDCM: one part is a single slice file read on its own; more parts are the
// slices of a series folder (s0.dcm, s1.dcm, ...) read as a folder.
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto parts = sinew_fuzz::split_files(data, size);
  sinew_fuzz::Files files;
  if (parts.size() == 1) {
    const std::string path = files.put("x.dcm", parts[0]);
    sinew_fuzz::read_guarded([&] { return sinew::read_dicom_series(path); });
    return 0;
  }
  const std::string dir = files.folder("series");
  for (std::size_t i = 0; i < parts.size(); ++i) files.put("series/s" + std::to_string(i) + ".dcm", parts[i]);
  sinew_fuzz::read_guarded([&] { return sinew::read_dicom_series(dir); });
  return 0;
}
