#pragma once
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace sinew {

// Sample type a volume had in its file (values are always held as float32).
enum class ValueType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Int64, UInt64, Float32, Float64 };

std::size_t value_type_size(ValueType t);
const char* value_type_name(ValueType t);

// A dense scalar volume: float32 values, x fastest, and the index->world affine that maps
// voxel centres (integer indices) to the file's physical space (millimetres for CT).
struct Volume {
  std::array<std::int64_t, 3> dims{0, 0, 0};
  std::vector<float> values;
  Eigen::Matrix4d index_to_world = Eigen::Matrix4d::Identity();
  ValueType original_type = ValueType::Float32;
  std::string units;   // "HU" where the file says so, else empty
  // The anatomical frame of the world axes: "LPS" (DICOM, MetaImage, most NRRD), "RAS" (NIfTI),
  // or empty where the file does not say. Label maps written back for medical tools need it.
  std::string space;
  std::string source;  // path it was read from

  Volume() = default;
  Volume(std::array<std::int64_t, 3> d, float fill = 0.0f);

  std::size_t voxel_count() const {
    return static_cast<std::size_t>(dims[0] * dims[1] * dims[2]);
  }
  std::size_t index(std::int64_t i, std::int64_t j, std::int64_t k) const {
    return static_cast<std::size_t>((k * dims[1] + j) * dims[0] + i);
  }
  float at(std::int64_t i, std::int64_t j, std::int64_t k) const { return values[index(i, j, k)]; }
  Eigen::Vector3d spacing() const;  // lengths of the affine's columns
  // Whether index coordinates x lie within the voxels' extent (centres at integers, +-0.5).
  bool contains_index(const Eigen::Vector3d& x) const {
    for (int a = 0; a < 3; ++a)
      if (!(x[a] >= -0.5 && x[a] <= double(dims[a]) - 0.5)) return false;
    return true;
  }
  Eigen::Vector3d origin() const { return index_to_world.block<3, 1>(0, 3); }
  // Smallest and largest finite value (NaN and infinite voxels are skipped); {0, 0} when empty.
  // Throws Error when no voxel is finite: no window or background can be derived from it.
  std::array<float, 2> value_range() const;
};

// Largest volume any reader accepts (2^31 voxels = 8 GiB of float32): a header asking for
// more is taken as corrupt rather than allocated.
constexpr std::int64_t kMaxVoxels = std::int64_t(1) << 31;

// Checks dimensions are positive and their product within kMaxVoxels; throws FileError.
void check_dims(const std::string& path, const std::array<std::int64_t, 3>& dims);

}  // namespace sinew
