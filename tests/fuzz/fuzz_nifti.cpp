// NIfTI-1: the input as a .nii, then the same bytes gzip-compressed as a .nii.gz (an input that
// is gzip already is read as it is); two parts are an .hdr/.img pair.
#include "fuzz_common.h"

#include <zlib.h>

namespace {

std::string gzip(std::string_view bytes) {
  z_stream z{};
  if (deflateInit2(&z, 1, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) std::abort();
  std::string out(deflateBound(&z, bytes.size()) + 32, '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  z.avail_in = static_cast<uInt>(bytes.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  if (deflate(&z, Z_FINISH) != Z_STREAM_END) std::abort();
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto parts = sinew_fuzz::split_files(data, size);
  sinew_fuzz::Files files;
  if (parts.size() >= 2) {
    const std::string hdr = files.put("x.hdr", parts[0]);
    files.put("x.img", parts[1]);
    sinew_fuzz::read_guarded([&] { return sinew::read_nifti(hdr); });
    return 0;
  }
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const bool is_gz = size >= 2 && data[0] == 0x1f && data[1] == 0x8b;
  const std::string nii = files.put(is_gz ? "x.nii.gz" : "x.nii", bytes);
  sinew_fuzz::read_guarded([&] { return sinew::read_nifti(nii); });
  if (!is_gz) {
    const std::string gz = files.put("y.nii.gz", gzip(bytes));
    sinew_fuzz::read_guarded([&] { return sinew::read_nifti(gz); });
  }
  return 0;
}
