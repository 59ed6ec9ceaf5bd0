// NIfTI-1 reader (https://nifti.nimh.nih.gov/nifti-1/): .nii, .nii.gz and .hdr/.img pairs, both
// byte orders, the scalar datatypes, sform (preferred) / qform / pixdim geometry, scl_slope.
// World coordinates stay the file's RAS space, in millimetres (xyzt_units converts metres and
// microns). NIfTI says nothing about Hounsfield units, so `units` stays empty.
#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <optional>

namespace sinew {

using namespace detail;

namespace {

constexpr std::size_t kHeaderBytes = 348;

std::optional<ValueType> nifti_type(int datatype) {
  switch (datatype) {
    case 2: return ValueType::UInt8;
    case 4: return ValueType::Int16;
    case 8: return ValueType::Int32;
    case 16: return ValueType::Float32;
    case 64: return ValueType::Float64;
    case 256: return ValueType::Int8;
    case 512: return ValueType::UInt16;
    case 768: return ValueType::UInt32;
    case 1024: return ValueType::Int64;
    case 1280: return ValueType::UInt64;
    default: return std::nullopt;
  }
}

// Fields of the 348-byte header, read at their byte offsets in the file's byte order.
class RawHeader {
 public:
  RawHeader(const std::string& bytes, bool swap) : bytes_(bytes), swap_(swap) {}
  template <typename T>
  T get(std::size_t offset) const {
    unsigned char b[sizeof(T)];
    std::memcpy(b, bytes_.data() + offset, sizeof(T));
    if (swap_) std::reverse(b, b + sizeof(T));
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
  std::int16_t i16(std::size_t o) const { return get<std::int16_t>(o); }
  double f32(std::size_t o) const { return get<float>(o); }

 private:
  const std::string& bytes_;
  bool swap_;
};

bool is_gzip(const std::string& path) {
  if (file_size(path) < 2) return false;
  const std::string magic = read_file(path, 0, 2);
  return static_cast<unsigned char>(magic[0]) == 0x1f && static_cast<unsigned char>(magic[1]) == 0x8b;
}

// Index->world from the header: sform when its code is set, else qform, else pixdim alone.
Eigen::Matrix4d nifti_affine(const std::string& path, const RawHeader& h) {
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  const int qform_code = h.i16(252), sform_code = h.i16(254);
  double pixdim[4];
  for (int i = 0; i < 4; ++i) pixdim[i] = h.f32(76 + 4 * i);
  for (int i = 1; i < 4; ++i)
    if (!std::isfinite(pixdim[i]))
      throw FileError(path, "NIfTI pixdim[" + std::to_string(i) + "] is " + show_number(pixdim[i]) +
                                ", not a finite voxel size");
  auto step = [&](int i) {
    const double d = std::abs(pixdim[i]);
    return std::isfinite(d) && d > 0 ? d : 1.0;
  };
  if (sform_code > 0) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) A(r, c) = h.f32(280 + 16 * r + 4 * c);
  } else if (qform_code > 0) {
    double b = h.f32(256), c = h.f32(260), d = h.f32(264);
    double a = 1.0 - (b * b + c * c + d * d);
    if (a < 1e-7) {  // a 180 degree rotation: renormalise (b, c, d)
      const double n = std::sqrt(b * b + c * c + d * d);
      if (n > 0) b /= n, c /= n, d /= n;
      a = 0;
    } else {
      a = std::sqrt(a);
    }
    Eigen::Matrix3d R;
    R << a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c),
        2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b),
        2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - c * c - b * b;
    const double qfac = pixdim[0] < 0 ? -1.0 : 1.0;
    const Eigen::Vector3d scale(step(1), step(2), qfac * step(3));
    A.block<3, 3>(0, 0) = R * scale.asDiagonal();
    for (int r = 0; r < 3; ++r) A(r, 3) = h.f32(268 + 4 * r);
  } else {
    for (int a = 0; a < 3; ++a) A(a, a) = step(a + 1);
  }
  if (!A.allFinite()) throw FileError(path, "NIfTI orientation (sform/qform) is not finite");
  if (std::abs(A.block<3, 3>(0, 0).determinant()) < 1e-12)
    throw FileError(path, "NIfTI orientation (sform/qform) is degenerate");
  // World in millimetres.
  const int space_unit = static_cast<unsigned char>(h.get<char>(123)) & 0x07;
  const double to_mm = space_unit == 1 ? 1000.0 : space_unit == 3 ? 0.001 : 1.0;
  A.block<3, 4>(0, 0) *= to_mm;
  if (!A.allFinite() || !std::isfinite(A.block<3, 3>(0, 0).determinant()))
    throw FileError(path, "NIfTI orientation (sform/qform) is too large to use");
  return A;
}

Volume read_nifti_file(const std::string& path) {
  const std::string name = lower(std::filesystem::path(path).filename().string());
  // A pair is named by either half; the header is in .hdr, the samples in .img.
  std::string header_path = path, image_path = path;
  const bool pair = ends_with(name, ".hdr") || ends_with(name, ".img");
  if (pair) {
    const std::string stem = path.substr(0, path.size() - 4);
    const std::string ext = path.substr(path.size() - 4);
    const bool upper = ext == ".HDR" || ext == ".IMG";
    header_path = stem + (upper ? ".HDR" : ".hdr");
    image_path = stem + (upper ? ".IMG" : ".img");
    std::error_code ec;
    if (!std::filesystem::exists(header_path, ec)) throw FileError(header_path, "file not found");
    if (!std::filesystem::exists(image_path, ec))
      throw FileError(header_path, "image file '" + image_path + "' of the header/image pair not found");
  }
  const bool gz = is_gzip(header_path);
  std::string compressed, header;
  if (gz) {
    if (pair) throw FileError(header_path, "gzip-compressed .hdr/.img pairs are not supported");
    compressed = read_file(header_path);
    header = inflate(compressed, kHeaderBytes, header_path);
  } else {
    if (file_size(header_path) < static_cast<std::int64_t>(kHeaderBytes))
      throw FileError(header_path, "file is truncated: a NIfTI-1 header needs 348 bytes, the file has " +
                                       std::to_string(file_size(header_path)));
    header = read_file(header_path, 0, kHeaderBytes);
  }

  // sizeof_hdr is 348 in the file's byte order: that tells the byte order.
  const std::int32_t native = RawHeader(header, false).get<std::int32_t>(0);
  const std::int32_t swapped = RawHeader(header, true).get<std::int32_t>(0);
  if (native == 540 || swapped == 540) throw FileError(header_path, "NIfTI-2 files are not supported");
  if (native != 348 && swapped != 348)
    throw FileError(header_path, "not a NIfTI-1 file (sizeof_hdr is not 348)");
  const bool swap = native != 348;
  const RawHeader h(header, swap);
  const std::string magic = header.substr(344, 3);
  if (magic != (pair ? "ni1" : "n+1")) {
    if (pair && magic[0] == '\0')
      throw FileError(header_path, "Analyze 7.5 headers (no NIfTI magic) are not supported");
    throw FileError(header_path, "bad NIfTI-1 magic '" + magic + "' (a single file needs 'n+1', a "
                                 ".hdr/.img pair 'ni1')");
  }

  const int ndim = h.i16(40);
  if (ndim < 1 || ndim > 7) throw FileError(header_path, "bad NIfTI dim[0] " + std::to_string(ndim));
  Volume vol;
  vol.dims = {1, 1, 1};
  for (int a = 1; a <= ndim; ++a) {
    const std::int64_t d = h.i16(40 + 2 * a);
    if (a <= 3) vol.dims[a - 1] = d;
    else if (d > 1)
      throw FileError(header_path, "only 3D NIfTI volumes are supported (dim[" + std::to_string(a) +
                                       "] = " + std::to_string(d) + ")");
  }
  check_dims(header_path, vol.dims);
  const int datatype = h.i16(70);
  const auto type = nifti_type(datatype);
  if (!type) throw FileError(header_path, "unsupported NIfTI datatype " + std::to_string(datatype));
  const std::size_t tsize = value_type_size(*type);
  if (h.i16(72) != static_cast<int>(tsize * 8))
    throw FileError(header_path, "NIfTI bitpix " + std::to_string(h.i16(72)) + " disagrees with datatype " +
                                     std::to_string(datatype));
  const double vox_offset = h.f32(108);
  // Bounded before the cast (a float can hold 3e38 or inf); files have it below 2^31.
  if (!(vox_offset >= 0) || !std::isfinite(vox_offset) || vox_offset != std::floor(vox_offset) ||
      vox_offset > 2147483647.0 || (!pair && vox_offset < static_cast<double>(kHeaderBytes)))
    throw FileError(header_path, "bad NIfTI vox_offset " + show_number(vox_offset));
  vol.index_to_world = nifti_affine(header_path, h);
  vol.original_type = *type;
  vol.source = path;
  vol.space = "RAS";

  const std::size_t count = vol.voxel_count();
  const std::int64_t bytes = checked_mul(header_path, static_cast<std::int64_t>(count),
                                         static_cast<std::int64_t>(tsize), "the data size");
  const std::int64_t offset = static_cast<std::int64_t>(vox_offset);
  std::string raw;
  if (gz) {
    const std::int64_t needed = checked_add(path, offset, bytes, "the data size");
    check_inflatable(path, static_cast<std::int64_t>(compressed.size()), needed);
    check_volume_memory(path, vol.dims, needed);
    raw = inflate(compressed, static_cast<std::size_t>(needed), path);
  } else {
    const std::int64_t avail = file_size(image_path) - offset;
    if (avail < bytes)
      throw FileError(image_path, "data is truncated: the header needs " + std::to_string(bytes) +
                                      " bytes after vox_offset " + std::to_string(offset) +
                                      ", the file has " + std::to_string(std::max<std::int64_t>(avail, 0)));
    if (avail > bytes)
      throw FileError(image_path, "data length disagrees with the header: " + std::to_string(avail) +
                                      " bytes after vox_offset for " + std::to_string(bytes) + " expected");
    check_volume_memory(image_path, vol.dims, bytes);
    raw = read_file(image_path, offset, bytes);
  }
  const char* samples = raw.data() + (gz ? offset : 0);
  vol.values.resize(count);
  decode_samples(samples, count, *type, swap != (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__),
                 vol.values.data());

  const double slope = h.f32(112), inter = h.f32(116);
  if (std::isfinite(slope) && slope != 0) {
    const double b = std::isfinite(inter) ? inter : 0.0;
    if (slope != 1 || b != 0)
      for (float& v : vol.values) v = static_cast<float>(slope * v + b);
  }
  return vol;
}

}  // namespace

Volume read_nifti(const std::string& path) {
  return guard_reader(path, [&] { return read_nifti_file(path); });
}

}  // namespace sinew
