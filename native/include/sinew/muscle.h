#pragma once
// Muscle modeling (paper section 5): the muscle shape built from two contours (medial axis,
// half-widths, cross-sections, surface mesh) and the fiber bundle that fills it. The contours
// themselves are sinew/contour.h. All positions are world (the CT's physical space, mm).
#include <sinew/contour.h>
#include <sinew/volume.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace sinew {

// Where the rear of each fiber becomes tendon.
struct TendonSettings {
  enum class Mode { None, Rear, Both, Taper };
  Mode mode = Mode::Rear;
  double fraction = 0.15;     // Rear / Both: fraction of the axis length at each tendon end
  double taper_radius = 3.0;  // Taper: stations whose mean half-width is below this (mm)
};

// How a cross-section gets its shape out of the slicing plane. In the plane it always runs
// from stroke to stroke.
enum class CrossSectionShape {
  Fitted,   // each side of the plane takes the shape of the context (ShapeContext)
  Rotated,  // the paper's: the contour rotated about the axis, depth = thickness * half-width
};

// How a fitted cross-section reads the context. Out of the plane, from each of its columns
// (points of the in-plane outline), the section reaches each side until the CT's value leaves
// the muscle's own (the values between the strokes on the plane), a wall's label, another
// muscle or the volume's edge.
struct FitSettings {
  double reach = 2.0;      // the farthest a section reaches out of the plane, in the muscle's widest half-width
  double tolerance = 2.5;  // the muscle's values: median +- tolerance * robust spread (at least 10 units)
  int smooth = 3;          // a station's reach: the median, then the mean, over this many stations each side
};

// Everything that defines one muscle; muscles are values built from this.
struct MuscleSpec {
  std::string name = "muscle";
  Contour contour_a, contour_b;  // the two sides, on the same slicing plane
  int stations = 128;            // cross-sections along the medial axis
  CrossSectionShape shape = CrossSectionShape::Fitted;
  FitSettings fit;
  double thickness = 1.0;        // Rotated: out-of-plane depth = thickness * in-plane half-width
  int fiber_count = 400;
  double fiber_extent = 1.0;     // fibers fill this fraction of each cross-section (inside the surface offset)
  // Fibers stay this far (mm) inside the cross-section's boundary: the voxelization's lines
  // reach out by it (sinew::surface_offset_mm), so the muscle's surface lies on the boundary.
  double surface_offset = 0.0;
  TendonSettings tendon;
  int ring_vertices = 32;        // cross-section boundary vertices for the surface mesh (even)
  Eigen::Vector3d up{0, 0, 1};   // the volume's z: orients the local frames
};

// What a fitted cross-section takes its shape from. The CT is required for CrossSectionShape::
// Fitted; `labels` (region ids, any geometry) is optional: a section never enters a voxel whose
// id is among `wall_ids` (bone, air, the muscles already modeled), while any other label is
// evidence the CT's values decide. The volumes are borrowed for the call.
struct ShapeContext {
  const Volume* ct = nullptr;
  const Volume* labels = nullptr;
  std::vector<int> wall_ids;
};

// Makes a spec from two strokes on one plane (fit_contour on each, messages name them).
MuscleSpec muscle_from_strokes(const std::string& name, const SlicingPlane& plane,
                               const std::vector<std::vector<Eigen::Vector3d>>& strokes,
                               int control_points = 0);

struct SurfaceMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;
};

// The muscle shape at `stations` cross-sections along the medial axis.
struct MuscleShape {
  std::vector<Eigen::Vector3d> centre;      // midpoints of paired contour samples (in the plane)
  std::vector<Eigen::Vector3d> axis;        // medial axis: the cross-sections' centroids (may leave the plane)
  std::vector<Eigen::Vector3d> side_a, side_b;  // the paired contour samples
  std::vector<double> param_a, param_b;     // their contour curve parameters
  std::vector<double> half_width;           // in-plane, perpendicular to the axis
  std::vector<double> depth;                // out-of-plane half-depth: the mean of both sides' largest
  // The cross-section's boundary: its height above the plane (depth_up, towards the binormal)
  // and below it (depth_down), tabled at columns at angles a = pi c / (columns - 1) from the
  // normal, where the boundary is centre + w cos(a) normal +- height binormal (w the half-width),
  // and interpolated between them by angle. An ellipse has height = depth sin(a); a fitted
  // section any closed curve over its in-plane outline, each side its own.
  std::vector<std::vector<double>> depth_up, depth_down;
  std::vector<double> axis_fraction;        // arc length along the axis, 0..1
  // Local frame per station: tangent along the axis, normal in the plane towards contour a,
  // binormal out of the plane, signed so it points up the volume's z where it can.
  std::vector<Eigen::Vector3d> tangent, normal, binormal;
  std::vector<std::vector<Eigen::Vector3d>> cross_sections;  // boundary rings
  SurfaceMesh surface;                      // closed: rings joined, both ends capped

  int stations() const { return int(centre.size()); }
  // From the centre of station i to its boundary at `angle` from the normal.
  Eigen::Vector3d boundary_offset(int i, double angle) const;
  // Point of station i at normalised polar coordinates (r in 0..1, angle from the normal).
  Eigen::Vector3d cross_section_point(int i, double r, double angle) const {
    return centre[i] + r * boundary_offset(i, angle);
  }
};

// Throws Error for bad settings (fewer than 2 stations, thickness <= 0, ...) and for a fitted
// shape without a CT in `context`.
MuscleShape build_shape(const MuscleSpec& spec, const ShapeContext& context = {});

// Sets `id` in every voxel of `labels` (any geometry) that the shape's cross-sections sweep,
// sampled at half the voxel spacing (in_plane: only their chord in the slicing plane, between
// the strokes): how a muscle becomes a wall for the ones modeled after it. Returns how many
// voxels of each other non-zero id it took.
std::map<int, std::size_t> mark_muscle(const MuscleShape& shape, Volume& labels, float id, bool in_plane = false);

// A fiber bundle: fiber f's vertex at station i is points[f * stations + i].
struct FiberBundle {
  std::string name;
  int fiber_count = 0;
  int stations = 0;
  std::vector<Eigen::Vector3d> points;
  std::vector<std::uint8_t> tendon;  // per vertex, 1 where the fiber is tendon
  const Eigen::Vector3d& point(int f, int i) const { return points[std::size_t(f) * stations + i]; }
  bool is_tendon(int f, int i) const { return tendon[std::size_t(f) * stations + i] != 0; }
};

// Fibers at fixed normalised polar coordinates (a sunflower pattern) in every cross-section.
FiberBundle build_fibers(const MuscleSpec& spec, const MuscleShape& shape);

// Edits: muscles are values, so each returns a new spec (clone is a copy).
MuscleSpec translated(const MuscleSpec& m, const Eigen::Vector3d& offset);
MuscleSpec rotated(const MuscleSpec& m, const Eigen::Matrix3d& rotation, const Eigen::Vector3d& center);
MuscleSpec scaled(const MuscleSpec& m, double factor, const Eigen::Vector3d& center);

}  // namespace sinew
