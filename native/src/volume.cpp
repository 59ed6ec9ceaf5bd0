#include <sinew/error.h>
#include <sinew/volume.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace sinew {

std::size_t value_type_size(ValueType t) {
  switch (t) {
    case ValueType::Int8: case ValueType::UInt8: return 1;
    case ValueType::Int16: case ValueType::UInt16: return 2;
    case ValueType::Int32: case ValueType::UInt32: case ValueType::Float32: return 4;
    case ValueType::Int64: case ValueType::UInt64: case ValueType::Float64: return 8;
  }
  return 0;
}

const char* value_type_name(ValueType t) {
  switch (t) {
    case ValueType::Int8: return "int8";
    case ValueType::UInt8: return "uint8";
    case ValueType::Int16: return "int16";
    case ValueType::UInt16: return "uint16";
    case ValueType::Int32: return "int32";
    case ValueType::UInt32: return "uint32";
    case ValueType::Int64: return "int64";
    case ValueType::UInt64: return "uint64";
    case ValueType::Float32: return "float32";
    case ValueType::Float64: return "float64";
  }
  return "?";
}

Volume::Volume(std::array<std::int64_t, 3> d, float fill) : dims(d) {
  check_dims("<volume>", d);
  values.assign(voxel_count(), fill);
}

Eigen::Vector3d Volume::spacing() const {
  return {index_to_world.block<3, 1>(0, 0).norm(), index_to_world.block<3, 1>(0, 1).norm(),
          index_to_world.block<3, 1>(0, 2).norm()};
}

std::array<float, 2> Volume::value_range() const {
  if (values.empty()) return {0.0f, 0.0f};
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (float v : values)
    if (std::isfinite(v)) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  if (lo > hi)
    throw Error((source.empty() ? std::string("volume") : source) +
                ": has no finite values (every voxel is NaN or infinite), so it has no value range");
  return {lo, hi};
}

void check_dims(const std::string& path, const std::array<std::int64_t, 3>& dims) {
  std::int64_t n = 1;
  for (auto d : dims) {
    if (d <= 0) throw FileError(path, "dimensions must be positive, got " + std::to_string(d));
    if (d > kMaxVoxels || n > kMaxVoxels / d)
      throw FileError(path, "dimensions " + std::to_string(dims[0]) + "x" +
                                std::to_string(dims[1]) + "x" + std::to_string(dims[2]) +
                                " exceed the limit of " + std::to_string(kMaxVoxels) + " voxels");
    n *= d;
  }
}

}  // namespace sinew
