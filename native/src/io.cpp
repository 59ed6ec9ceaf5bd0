#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <filesystem>

namespace sinew {

Volume read_volume(const std::string& path) {
  const std::string name = detail::lower(std::filesystem::path(path).filename().string());
  auto is = [&](const char* ext) { return detail::ends_with(name, ext); };
  if (is(".nrrd") || is(".nhdr")) return read_nrrd(path);
  if (is(".mhd") || is(".mha")) return read_metaimage(path);
  if (is(".nii") || is(".nii.gz") || is(".hdr") || is(".img")) return read_nifti(path);
  if (is(".slc")) return read_slc(path);
  if (is(".vdb")) return read_vdb(path);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw FileError(path, "file not found");
  // DICOM files often have no extension: the "DICM" tag after the 128-byte preamble tells.
  if (std::filesystem::is_directory(path, ec) || is(".dcm") || is(".dicom") ||
      (detail::file_size(path) >= 132 && detail::read_file(path, 128, 4) == "DICM"))
    return read_dicom_series(path);
  throw FileError(path, "unknown volume format (supported: .nrrd, .nhdr, .mhd, .mha, .nii, .nii.gz, "
                        ".hdr/.img, .slc, .vdb, .dcm or a DICOM series folder)");
}

}  // namespace sinew
