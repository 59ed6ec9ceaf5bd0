#pragma once
// Muscle modeling (paper section 5): the muscle shape built from two contours (medial axis,
// half-widths, cross-sections, surface mesh) and the fiber bundle that fills it. The contours
// themselves are sinew/contour.h. All positions are world (the CT's physical space, mm).
#include <sinew/contour.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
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

// Everything that defines one muscle; muscles are values built from this.
struct MuscleSpec {
  std::string name = "muscle";
  Contour contour_a, contour_b;  // the two sides, on the same slicing plane
  int stations = 128;            // cross-sections along the medial axis
  double thickness = 1.0;        // out-of-plane depth = thickness * in-plane half-width
  int fiber_count = 400;
  double fiber_extent = 0.9;     // fibers fill this fraction of each cross-section's radius
  TendonSettings tendon;
  int ring_vertices = 32;        // cross-section boundary vertices for the surface mesh
  Eigen::Vector3d up{0, 0, 1};   // the volume's z: orients the local frames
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
  std::vector<Eigen::Vector3d> axis;        // medial axis: midpoints of paired contour samples
  std::vector<Eigen::Vector3d> side_a, side_b;  // the paired contour samples
  std::vector<double> param_a, param_b;     // their contour curve parameters
  std::vector<double> half_width;           // in-plane, perpendicular to the axis
  std::vector<double> depth;                // out-of-plane half-depth
  std::vector<double> axis_fraction;        // arc length along the axis, 0..1
  // Local frame per station: tangent along the axis, normal in the plane towards contour a,
  // binormal out of the plane, signed so it points up the volume's z where it can.
  std::vector<Eigen::Vector3d> tangent, normal, binormal;
  std::vector<std::vector<Eigen::Vector3d>> cross_sections;  // boundary rings
  SurfaceMesh surface;                      // closed: rings joined, both ends capped

  int stations() const { return int(axis.size()); }
  // Point of station i at normalised polar coordinates (r in 0..1, angle from the normal).
  Eigen::Vector3d cross_section_point(int i, double r, double angle) const;
};

// Throws Error for bad settings (fewer than 2 stations, thickness <= 0, ...).
MuscleShape build_shape(const MuscleSpec& spec);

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
