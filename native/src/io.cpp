#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <filesystem>

namespace sinew {

Volume read_volume(const std::string& path) {
  const std::string name = detail::lower(std::filesystem::path(path).filename().string());
  auto is = [&](const char* ext) { return detail::ends_with(name, ext); };
  if (is(".nrrd") || is(".nhdr")) return read_nrrd(path);
  if (is(".vdb")) return read_vdb(path);
  if (!std::filesystem::exists(path)) throw FileError(path, "file not found");
  throw FileError(path, "unknown volume format (supported: .nrrd, .nhdr, .vdb)");
}

}  // namespace sinew
