// VTK SLC reader (the VolVis slice format of VTK's vw_knee.slc, as vtkSLCReader reads it): an
// ASCII header "11111 nx ny nz bits sx sy sz unit_type data_origin data_modification
// compression", an icon "w h X" followed by its r, g and b planes, then nz slices of 8-bit
// samples, each raw (compression 0) or "size X" and run-length encoded bytes (compression 1).
// The origin is 0 and unit_type is ignored, as VTK does.
#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>

namespace sinew {

using namespace detail;

namespace {

// A cursor over the whole file that reads the header's whitespace-separated tokens.
class Cursor {
 public:
  Cursor(const std::string& path, const std::string& bytes) : path_(path), bytes_(bytes) {}

  std::int64_t integer(const char* what) {
    const std::string tok = token(what);
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(tok.c_str(), &end, 10);
    if (*end != '\0' || errno == ERANGE)
      throw FileError(path_, std::string("SLC ") + what + " is not an integer: '" + tok + "'");
    return v;
  }
  double real(const char* what) {
    const std::string tok = token(what);
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (*end != '\0' || !std::isfinite(v))
      throw FileError(path_, std::string("SLC ") + what + " is not a number: '" + tok + "'");
    return v;
  }
  // The 'X' that ends the icon size and each compressed slice size.
  void marker(const char* what) {
    skip_space();
    if (pos_ >= bytes_.size() || bytes_[pos_] != 'X')
      throw FileError(path_, std::string("SLC ") + what + " misses its 'X' marker");
    ++pos_;
  }
  // `n` binary bytes; throws when the file ends first.
  const char* take(std::int64_t n, const std::string& what) {
    if (n < 0 || n > static_cast<std::int64_t>(bytes_.size() - pos_))
      throw FileError(path_, "file is truncated: " + what + " needs " + std::to_string(n) +
                                 " bytes, " + std::to_string(bytes_.size() - pos_) + " are left");
    const char* p = bytes_.data() + pos_;
    pos_ += static_cast<std::size_t>(n);
    return p;
  }
  std::size_t left() const { return bytes_.size() - pos_; }
  std::size_t left_after_space() {
    skip_space();
    return bytes_.size() - pos_;
  }

 private:
  void skip_space() {
    while (pos_ < bytes_.size() && std::isspace(static_cast<unsigned char>(bytes_[pos_]))) ++pos_;
  }
  std::string token(const char* what) {
    skip_space();
    const std::size_t start = pos_;
    while (pos_ < bytes_.size() && pos_ - start < 64 &&
           !std::isspace(static_cast<unsigned char>(bytes_[pos_])) && bytes_[pos_] != 'X')
      ++pos_;
    if (pos_ == start) throw FileError(path_, std::string("SLC header is truncated before the ") + what);
    return bytes_.substr(start, pos_ - start);
  }

  const std::string& path_;
  const std::string& bytes_;
  std::size_t pos_ = 0;
};

// Runs: a count byte c (low 7 bits; 0 ends the slice); with the high bit set c literal bytes
// follow, else one byte repeated c times.
void decode_rle(const std::string& path, std::int64_t slice, const unsigned char* in, std::size_t in_size,
                unsigned char* out, std::size_t out_size) {
  std::size_t i = 0, o = 0;
  auto corrupt = [&](const std::string& why) {
    return FileError(path, "run-length data of slice " + std::to_string(slice) + " is corrupt: " + why);
  };
  while (i < in_size) {
    const unsigned char c = in[i++];
    const std::size_t n = c & 0x7f;
    if (n == 0) break;
    if (o + n > out_size) throw corrupt("decodes to more than one slice");
    if (c & 0x80) {
      if (i + n > in_size) throw corrupt("a literal run passes its end");
      std::copy(in + i, in + i + n, out + o);
      i += n;
    } else {
      if (i >= in_size) throw corrupt("a repeat run misses its value");
      std::fill(out + o, out + o + n, in[i++]);
    }
    o += n;
  }
  if (o != out_size)
    throw corrupt("decodes to " + std::to_string(o) + " of " + std::to_string(out_size) + " bytes");
}

Volume read_slc_file(const std::string& path) {
  const std::string bytes = read_file(path);
  Cursor in(path, bytes);
  if (in.integer("magic number") != 11111) throw FileError(path, "not an SLC file (magic number is not 11111)");
  Volume vol;
  for (auto& d : vol.dims) d = in.integer("size");
  check_dims(path, vol.dims);
  const std::int64_t bits = in.integer("bits per voxel");
  if (bits != 8) throw FileError(path, "only 8-bit SLC files are supported (bits per voxel " + std::to_string(bits) + ")");
  Eigen::Vector3d spacing;
  for (int a = 0; a < 3; ++a) {
    spacing[a] = in.real("spacing");
    if (!(spacing[a] > 0)) throw FileError(path, "SLC spacing must be positive");
  }
  in.integer("unit type");
  in.integer("data origin");
  in.integer("data modification");
  const std::int64_t compression = in.integer("data compression");
  if (compression != 0 && compression != 1)
    throw FileError(path, "unsupported SLC compression " + std::to_string(compression) +
                              " (0 raw and 1 run-length are read)");
  const std::int64_t icon_w = in.integer("icon width"), icon_h = in.integer("icon height");
  in.marker("icon size");
  if (icon_w < 0 || icon_h < 0 || icon_w > (1 << 16) || icon_h > (1 << 16))
    throw FileError(path, "bad SLC icon size");
  in.take(3 * icon_w * icon_h, "the icon");

  const std::int64_t plane = vol.dims[0] * vol.dims[1];
  // Before allocating: raw slices need nx*ny*nz bytes, and a run of at most 127 bytes takes
  // at least 2 bytes of run-length data.
  const std::int64_t samples_needed = plane * vol.dims[2];
  const std::int64_t left = static_cast<std::int64_t>(in.left());
  if (compression == 0 ? left < samples_needed : left < samples_needed / 127 * 2)
    throw FileError(path, "file is truncated: " + std::to_string(left) + " bytes cannot hold " +
                              std::to_string(vol.dims[0]) + "x" + std::to_string(vol.dims[1]) + "x" +
                              std::to_string(vol.dims[2]) + " samples");
  vol.index_to_world = Eigen::Matrix4d::Identity();
  for (int a = 0; a < 3; ++a) vol.index_to_world(a, a) = spacing[a];
  vol.original_type = ValueType::UInt8;
  vol.source = path;
  check_volume_memory(path, vol.dims, plane);
  vol.values.resize(vol.voxel_count());
  std::string slice(static_cast<std::size_t>(plane), '\0');
  for (std::int64_t z = 0; z < vol.dims[2]; ++z) {
    const unsigned char* samples;
    if (compression == 0) {
      samples = reinterpret_cast<const unsigned char*>(in.take(plane, "slice " + std::to_string(z)));
    } else {
      const std::int64_t size = in.integer("compressed slice size");
      in.marker("compressed slice size");
      const char* rle = in.take(size, "compressed slice " + std::to_string(z));
      decode_rle(path, z, reinterpret_cast<const unsigned char*>(rle), static_cast<std::size_t>(size),
                 reinterpret_cast<unsigned char*>(slice.data()), slice.size());
      samples = reinterpret_cast<const unsigned char*>(slice.data());
    }
    float* out = vol.values.data() + z * plane;
    for (std::int64_t i = 0; i < plane; ++i) out[i] = samples[i];
  }
  if (in.left_after_space() != 0)
    throw FileError(path, "data length disagrees with the header: " + std::to_string(in.left_after_space()) +
                              " bytes follow the last slice");
  return vol;
}

}  // namespace

Volume read_slc(const std::string& path) {
  return guard_reader(path, [&] { return read_slc_file(path); });
}

}  // namespace sinew
