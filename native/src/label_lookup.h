#pragma once
/// @file label_lookup.h
/// @brief Nearest-voxel lookups of region ids at world points of a label volume.
///
/// Private to sinew_core; shared by the penetration check (penetration.cpp, thousands of
/// lookups per station, so in index coordinates where it can) and the region context
/// (context.cpp). Label volumes hold region ids as values (DESIGN section 4).
#include <sinew/error.h>
#include <sinew/volume.h>

#include <Eigen/LU>

#include <cmath>
#include <cstdint>

namespace sinew::detail {

class LabelLookup {
 public:
  /// Throws Error for an empty volume.
  explicit LabelLookup(const Volume& v) : v_(v), to_index_(v.index_to_world.inverse()) {
    if (v.values.size() != v.voxel_count() || v.values.empty()) throw Error("label volume is empty");
  }
  Eigen::Vector3d index_of(const Eigen::Vector3d& p) const {
    return to_index_.topLeftCorner<3, 3>() * p + to_index_.block<3, 1>(0, 3);
  }
  /// Region id at index coordinates x (nearest voxel); -1 outside the volume.
  int at_index(const Eigen::Vector3d& x) const {
    const double fx = std::floor(x.x() + 0.5), fy = std::floor(x.y() + 0.5), fz = std::floor(x.z() + 0.5);
    if (!(fx >= 0 && fy >= 0 && fz >= 0 && fx < v_.dims[0] && fy < v_.dims[1] && fz < v_.dims[2])) return -1;
    return int(std::lround(v_.values[v_.index(std::int64_t(fx), std::int64_t(fy), std::int64_t(fz))]));
  }
  /// Region id at a world point; -1 outside the volume.
  int at(const Eigen::Vector3d& p) const { return at_index(index_of(p)); }
  /// A world direction in index coordinates.
  Eigen::Vector3d index_dir(const Eigen::Vector3d& d) const { return to_index_.topLeftCorner<3, 3>() * d; }
  double min_spacing() const { return v_.spacing().minCoeff(); }

 private:
  const Volume& v_;
  Eigen::Matrix4d to_index_;
};

}  // namespace sinew::detail
