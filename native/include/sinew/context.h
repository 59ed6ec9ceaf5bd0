#pragma once
// Muscle modeling against a label volume: the penetration check (a contour vertex swept about
// the medial axis must stay in allowed regions) and the context of a muscle region (its
// connected component, principal axes, oriented box, a suggested slicing plane and the room
// to bone and skin). Label volumes hold region ids as values (DESIGN section 4).
#include <sinew/muscle.h>
#include <sinew/volume.h>

#include <array>
#include <string>
#include <vector>

namespace sinew {

// Throws Error naming the muscle and station when a cross-section leaves the volume's box.
void check_inside_volume(const std::string& name, const MuscleShape& shape, const Volume& volume);

struct PenetrationResult {
  bool ok = true;
  std::vector<int> stations;               // the stations checked
  std::vector<int> colliding_stations;
  std::vector<Eigen::Vector3d> hit_points;  // first offending voxel centre per colliding station
  std::vector<int> hit_labels;              // its region id (-1: outside the volume)
  // Per checked station, the largest half-width (mm) at which the swept path stays allowed,
  // found by shrinking it from the current one (the current half-width where nothing collides).
  std::vector<double> safe_half_width;
  std::string message;                      // what collides where, for the user
};

// Sweeps the contour vertex of each station about the medial axis (half a cross-section
// boundary, the side of `contour`: 0 = a, 1 = b) and looks up every voxel it passes.
// control_point >= 0 checks only the stations that control point of that contour moves
// (its B-spline support); -1 checks all stations.
PenetrationResult check_penetration(const MuscleSpec& spec, const MuscleShape& shape, const Volume& labels,
                                    const std::vector<int>& allowed_ids, int contour, int control_point);
// Both sides at every station.
PenetrationResult check_muscle_penetration(const MuscleSpec& spec, const MuscleShape& shape,
                                           const Volume& labels, const std::vector<int>& allowed_ids);

struct RegionContext {
  std::int64_t voxel_count = 0;          // of the connected component
  Eigen::Vector3d centroid{0, 0, 0};     // world
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  // columns: principal axes, longest first
  Eigen::Vector3d spread{0, 0, 0};       // standard deviation along each axis (mm)
  Eigen::Vector3d box_min{0, 0, 0}, box_max{0, 0, 0};  // oriented box, in axes coordinates about the centroid
  SlicingPlane plane;                    // through the centroid, u = long axis, v = second axis (unit)
  // Distance (mm) from the centroid to the nearest bone / skin voxel along +u, -u, +v, -v,
  // +normal, -normal of the plane; -1 where none lies in that direction.
  std::array<double, 6> bone_distance{}, skin_distance{};
};

// The 6-connected component of `region_id` at (or within a few voxels of) a world point.
// bone_id / skin_id < 0 skip those distances. Throws Error when no such region is near.
RegionContext region_context(const Volume& labels, int region_id, const Eigen::Vector3d& point,
                             int bone_id = -1, int skin_id = -1);

// What a slicing plane cuts, for drawing on it: the volume's values on a width x height grid
// of plane coordinates from `lo` to `hi` (sample centres, row 0 at lo.t, x fastest).
// Trilinear for scalar volumes; `nearest` for label volumes (interpolated ids would invent
// a third region at every boundary). Samples outside the volume take `outside`.
std::vector<float> sample_plane(const Volume& volume, const SlicingPlane& plane, const Eigen::Vector2d& lo,
                                const Eigen::Vector2d& hi, int width, int height, bool nearest, float outside);

}  // namespace sinew
