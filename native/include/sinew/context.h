#pragma once
// The context of a muscle region in a label volume (paper section 5; the automatic axis
// estimation the paper leaves as future work): its connected component, principal axes
// (PCA), oriented bounding box, a suggested slicing plane and the room to bone and skin; and
// what a slicing plane cuts of a volume, so strokes are drawn in context. Label volumes hold
// region ids as values (DESIGN section 4).
#include <sinew/contour.h>
#include <sinew/volume.h>

#include <array>
#include <cstdint>
#include <vector>

namespace sinew {

struct RegionContext {
  std::int64_t voxel_count = 0;          // of the connected component
  Eigen::Vector3d centroid{0, 0, 0};     // world
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  // columns: principal axes, longest first
  Eigen::Vector3d spread{0, 0, 0};       // standard deviation along each axis (mm)
  // Oriented box, in axes coordinates about the plane's origin (the centroid; with near_radius,
  // the point).
  Eigen::Vector3d box_min{0, 0, 0}, box_max{0, 0, 0};
  SlicingPlane plane;                    // through the centroid, u = long axis, v = second axis (unit)
  // Distance (mm) from the centroid to the nearest bone / skin voxel along +u, -u, +v, -v,
  // +normal, -normal of the plane; -1 where none lies in that direction.
  std::array<double, 6> bone_distance{}, skin_distance{};
};

// The 6-connected component of `region_id` at (or within a few voxels of) a world point.
// bone_id / skin_id < 0 skip those distances. Throws Error when no such region is near.
// near_radius > 0 (mm): the part of the component near the point, for a plane to draw one
// muscle on in a region that holds many (a limb's muscles are one component): the axes stay
// the whole component's (the limb's direction), but voxel_count, centroid, spread, box and
// plane are of its voxels within near_radius of the line through the point along the long
// axis; the plane passes through the point, its origin the near part's centroid moved along
// the plane's normal to the point's depth.
RegionContext region_context(const Volume& labels, int region_id, const Eigen::Vector3d& point,
                             int bone_id = -1, int skin_id = -1, double near_radius = 0.0);

// What a slicing plane cuts, for drawing on it: the volume's values on a width x height grid
// of plane coordinates from `lo` to `hi` (sample centres, row 0 at lo.t, x fastest).
// Trilinear for scalar volumes; `nearest` for label volumes (interpolated ids would invent
// a third region at every boundary). Samples outside the volume take `outside`.
std::vector<float> sample_plane(const Volume& volume, const SlicingPlane& plane, const Eigen::Vector2d& lo,
                                const Eigen::Vector2d& hi, int width, int height, bool nearest, float outside);

// Outward unit normals of the surface of the regions `region_ids` (their union), to shade
// them in a render (a volume has no surface normal of its own): minus the gradient of the
// union's 0/1 mask smoothed by a box of 2 * radius + 1 voxels along each axis, in the world
// axes of the labels' affine, normalised; 0 where the smoothed mask is flat (deep inside,
// outside). Returns the x, y and z components as volumes in the labels' geometry.
std::array<Volume, 3> surface_normals(const Volume& labels, const std::vector<int>& region_ids, int radius = 1);

}  // namespace sinew
