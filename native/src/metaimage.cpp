// MetaImage reader (ITK MetaIO, https://itk.org/Wiki/ITK/MetaIO/Documentation): .mhd with a
// detached data file (raw, or zlib when CompressedData = True) and .mha with LOCAL data.
// Scalar element types, both byte orders, spacing, offset and direction, HeaderSize.
#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>
#include <Eigen/LU>

#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>

namespace sinew {

using namespace detail;

namespace {

// MetaIO's sizes: MET_LONG / MET_ULONG are 4 bytes, whatever the platform's long.
std::optional<ValueType> metaio_type(const std::string& name) {
  static const std::map<std::string, ValueType> types = {
      {"MET_CHAR", ValueType::Int8},       {"MET_UCHAR", ValueType::UInt8},
      {"MET_SHORT", ValueType::Int16},     {"MET_USHORT", ValueType::UInt16},
      {"MET_INT", ValueType::Int32},       {"MET_UINT", ValueType::UInt32},
      {"MET_LONG", ValueType::Int32},      {"MET_ULONG", ValueType::UInt32},
      {"MET_LONG_LONG", ValueType::Int64}, {"MET_ULONG_LONG", ValueType::UInt64},
      {"MET_FLOAT", ValueType::Float32},   {"MET_DOUBLE", ValueType::Float64}};
  auto it = types.find(name);
  if (it == types.end()) return std::nullopt;
  return it->second;
}

struct Header {
  std::map<std::string, std::string> fields;  // keys lower-case
  std::int64_t data_offset = 0;              // just after the ElementDataFile line
};

Header parse_header(const std::string& path) {
  const std::int64_t size = file_size(path);
  const std::string head = read_file(path, 0, std::min<std::int64_t>(size, 1 << 20));
  Header h;
  std::size_t pos = 0;
  while (pos < head.size()) {
    std::size_t eol = head.find('\n', pos);
    const bool last = eol == std::string::npos;
    if (last) eol = head.size();
    const std::string line = trim(head.substr(pos, eol - pos));
    pos = last ? eol : eol + 1;
    if (line.empty()) continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos)
      throw FileError(path, "malformed MetaImage header line: '" + line.substr(0, 80) + "'");
    const std::string key = lower(trim(line.substr(0, eq)));
    h.fields[key] = trim(line.substr(eq + 1));
    // ElementDataFile ends the header; binary data may follow at once.
    if (key == "elementdatafile") {
      h.data_offset = static_cast<std::int64_t>(pos);
      return h;
    }
  }
  throw FileError(path, "not a MetaImage header (no 'ElementDataFile' field)");
}

std::string field(const Header& h, const std::string& key, const std::string& fallback = "") {
  auto it = h.fields.find(key);
  return it == h.fields.end() ? fallback : it->second;
}

// The first of several synonymous fields that is present ("" when none).
std::string first_field(const Header& h, std::initializer_list<const char*> keys) {
  for (const char* k : keys)
    if (h.fields.count(k)) return h.fields.at(k);
  return "";
}

bool flag(const std::string& path, const Header& h, const std::string& key) {
  const std::string v = lower(field(h, key, "false"));
  if (v == "true" || v == "1") return true;
  if (v == "false" || v == "0") return false;
  throw FileError(path, "field '" + key + "' must be True or False, got '" + excerpt(v, 40) + "'");
}

std::vector<double> numbers(const std::string& path, const std::string& name,
                            const std::string& text, std::size_t count) {
  auto v = parse_finite(path, name, text);
  if (v.size() != count)
    throw FileError(path, "field '" + name + "' needs " + std::to_string(count) + " numbers, has " +
                              std::to_string(v.size()));
  return v;
}

Volume read_metaimage_file(const std::string& path) {
  const Header h = parse_header(path);
  const std::string object = field(h, "objecttype", "Image");
  if (lower(object) != "image") throw FileError(path, "MetaImage ObjectType '" + object + "' is not an Image");
  const auto ndims = numbers(path, "NDims", field(h, "ndims"), 1)[0];
  if (ndims != 2 && ndims != 3)
    throw FileError(path, "only 2D and 3D MetaImages are supported (NDims = " + field(h, "ndims") + ")");
  const std::size_t n = static_cast<std::size_t>(ndims);
  const auto sizes = numbers(path, "DimSize", field(h, "dimsize"), n);
  Volume vol;
  vol.dims = {1, 1, 1};
  for (std::size_t a = 0; a < n; ++a) vol.dims[a] = whole_dimension(path, "DimSize", sizes[a]);
  check_dims(path, vol.dims);

  const std::string type_name = field(h, "elementtype");
  const auto type = metaio_type(type_name);
  if (!type) throw FileError(path, "unsupported MetaImage ElementType '" + type_name + "'");
  const std::string channels = field(h, "elementnumberofchannels", "1");
  if (channels != "1")
    throw FileError(path, "only single-channel MetaImages are supported (ElementNumberOfChannels = " +
                              channels + ")");
  if (h.fields.count("binarydata") && !flag(path, h, "binarydata"))
    throw FileError(path, "ASCII MetaImage data (BinaryData = False) is not supported");
  const bool big = flag(path, h, h.fields.count("binarydatabyteordermsb") ? "binarydatabyteordermsb"
                                                                          : "elementbyteordermsb");
  const bool compressed = flag(path, h, "compresseddata");

  // Geometry: axis a has direction (T[3a], T[3a+1], T[3a+2]) of the row-major TransformMatrix
  // (ITK's MetaImageIO reads it so), length ElementSpacing[a].
  Eigen::Matrix3d direction = Eigen::Matrix3d::Identity();
  const std::string matrix = first_field(h, {"transformmatrix", "rotation", "orientation"});
  if (!matrix.empty()) {
    const auto t = numbers(path, "TransformMatrix", matrix, n * n);
    for (std::size_t a = 0; a < n; ++a)
      for (std::size_t r = 0; r < n; ++r) direction(r, a) = t[a * n + r];
  }
  std::vector<double> spacing(n, 1.0);
  const std::string spacing_text = first_field(h, {"elementspacing", "elementsize"});
  if (!spacing_text.empty()) spacing = numbers(path, "ElementSpacing", spacing_text, n);
  std::vector<double> offset(n, 0.0);
  const std::string offset_text = first_field(h, {"offset", "position", "origin"});
  if (!offset_text.empty()) offset = numbers(path, "Offset", offset_text, n);
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  for (std::size_t a = 0; a < n; ++a) {
    A.block<3, 1>(0, a) = direction.col(a) * spacing[a];
    A(a, 3) = offset[a];
  }
  const double det = A.block<3, 3>(0, 0).determinant();
  if (!std::isfinite(det) || std::abs(det) < 1e-12)
    throw FileError(path, "MetaImage spacing or TransformMatrix is degenerate");
  vol.index_to_world = A;
  vol.original_type = *type;
  vol.source = path;
  vol.space = "LPS";  // ITK's convention for MetaImage positions
  if (field(h, "modality") == "MET_MOD_CT") vol.units = "HU";

  // Data.
  const std::string data_name = field(h, "elementdatafile");
  std::string data_path = path;
  std::int64_t offset_bytes = h.data_offset;
  if (lower(data_name) != "local") {
    if (data_name.rfind("LIST", 0) == 0 || data_name.find('%') != std::string::npos)
      throw FileError(path, "MetaImage slice-file lists (ElementDataFile = " + data_name +
                                ") are not supported");
    data_path = join_path(dirname(path), data_name);
    std::error_code ec;
    if (!std::filesystem::exists(data_path, ec))
      throw FileError(path, "detached data file '" + data_path + "' not found");
    offset_bytes = 0;
  }
  const std::int64_t fsize = file_size(data_path);
  const std::size_t count = vol.voxel_count();
  const std::int64_t bytes = checked_mul(path, static_cast<std::int64_t>(count),
                                         static_cast<std::int64_t>(value_type_size(*type)), "the data size");
  const std::int64_t header_size =
      whole_number(path, "HeaderSize", numbers(path, "HeaderSize", field(h, "headersize", "0"), 1)[0], -1,
                   std::numeric_limits<std::int64_t>::max(), "bytes");
  if (header_size == -1) {
    if (compressed) throw FileError(path, "HeaderSize = -1 with compressed data is not supported");
    offset_bytes = std::max<std::int64_t>(fsize - bytes, 0);
  } else if (header_size > 0) {
    offset_bytes = header_size;  // from the data file's start, as MetaIO
  }
  const std::int64_t avail = fsize - std::min(offset_bytes, fsize);
  std::string raw;
  if (compressed) {
    std::int64_t zsize = avail;
    if (h.fields.count("compresseddatasize")) {
      zsize = whole_number(path, "CompressedDataSize",
                           numbers(path, "CompressedDataSize", field(h, "compresseddatasize"), 1)[0], 0,
                           std::numeric_limits<std::int64_t>::max(), "bytes");
      if (zsize <= 0 || zsize > avail)
        throw FileError(data_path, "compressed data is truncated: CompressedDataSize " +
                                       std::to_string(zsize) + ", the file has " +
                                       std::to_string(std::max<std::int64_t>(avail, 0)) + " bytes");
    }
    if (zsize <= 0) throw FileError(data_path, "compressed data is missing");
    check_inflatable(data_path, zsize, bytes);
    check_volume_memory(path, vol.dims, checked_add(path, bytes, zsize, "the memory needed"));
    raw = inflate(read_file(data_path, offset_bytes, zsize), static_cast<std::size_t>(bytes), data_path);
  } else {
    if (avail < bytes)
      throw FileError(data_path, "data is truncated: the header needs " + std::to_string(bytes) +
                                     " bytes, the file has " +
                                     std::to_string(std::max<std::int64_t>(avail, 0)));
    if (avail > bytes)
      throw FileError(data_path, "data length disagrees with the header: " + std::to_string(avail) +
                                     " bytes for " + std::to_string(bytes) + " expected");
    check_volume_memory(path, vol.dims, bytes);
    raw = read_file(data_path, offset_bytes, bytes);
  }
  vol.values.resize(count);
  decode_samples(raw.data(), count, *type, big, vol.values.data());

  // Optional linear intensity map (MetaIO's ElementToIntensityFunction).
  const std::string slope_text = field(h, "elementtointensityfunctionslope", "1");
  const std::string inter_text = field(h, "elementtointensityfunctionoffset", "0");
  const double slope = numbers(path, "ElementToIntensityFunctionSlope", slope_text, 1)[0];
  const double inter = numbers(path, "ElementToIntensityFunctionOffset", inter_text, 1)[0];
  if (slope != 1 || inter != 0)
    for (float& v : vol.values) v = static_cast<float>(slope * v + inter);
  return vol;
}

}  // namespace

Volume read_metaimage(const std::string& path) {
  return guard_reader(path, [&] { return read_metaimage_file(path); });
}

}  // namespace sinew
