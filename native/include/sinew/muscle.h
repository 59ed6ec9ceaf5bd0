#pragma once
// Muscle modeling (paper section 5): contours drawn in a slicing plane, the muscle shape
// built from two contours (medial axis, half-widths, cross-sections, surface mesh) and the
// fiber bundle that fills it. All positions are world (the CT's physical space, mm).
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace sinew {

// A plane through `origin` spanned by two in-plane axes (world). Plane coordinates (s, t)
// map to origin + s*u + t*v, so scaling the axes scales everything drawn on the plane.
struct SlicingPlane {
  Eigen::Vector3d origin{0, 0, 0};
  Eigen::Vector3d u{1, 0, 0};
  Eigen::Vector3d v{0, 1, 0};

  // Throws Error when an axis has zero length or the axes are (nearly) parallel.
  void validate() const;
  Eigen::Vector3d normal() const;  // unit u x v
  Eigen::Vector3d to_world(const Eigen::Vector2d& st) const { return origin + st.x() * u + st.y() * v; }
  // Plane coordinates of the orthogonal projection of a world point onto the plane.
  Eigen::Vector2d to_plane(const Eigen::Vector3d& p) const;
};

// A clamped cubic B-spline in plane coordinates with a uniform knot vector (the knots of a
// Blender NURBS curve of order 4 with "Endpoint" set), parameter in [0, 1].
class BSplineCurve {
 public:
  BSplineCurve() = default;
  explicit BSplineCurve(std::vector<Eigen::Vector2d> control_points);  // >= 4 points

  const std::vector<Eigen::Vector2d>& control_points() const { return ctrl_; }
  void set_control_point(std::size_t i, const Eigen::Vector2d& p);
  std::vector<double> knots() const;
  Eigen::Vector2d evaluate(double t) const;
  // Parameter interval where control point i has influence (its basis is non-zero).
  std::pair<double, double> support(std::size_t i) const;
  BSplineCurve reversed() const;

 private:
  std::vector<Eigen::Vector2d> ctrl_;
};

// A contour: a B-spline curve on a slicing plane.
struct Contour {
  SlicingPlane plane;
  BSplineCurve curve;

  Eigen::Vector3d evaluate(double t) const { return plane.to_world(curve.evaluate(t)); }
  std::vector<Eigen::Vector3d> control_points_world() const;
  double length() const;
  // n >= 2 points equally spaced by arc length (world), with their curve parameters.
  std::vector<Eigen::Vector3d> resample(int n, std::vector<double>* params = nullptr) const;
};

// Least-squares cubic B-spline fit of a stroke (world points, projected onto the plane) with
// chord-length parameters and the end points kept. control_points = 0 picks a modest count
// from the number of stroke points. Throws Error for fewer than 4 distinct points, a
// zero-length stroke or a stroke that crosses itself; `what` names the stroke in messages.
Contour fit_contour(const SlicingPlane& plane, const std::vector<Eigen::Vector3d>& stroke,
                    int control_points = 0, const std::string& what = "stroke");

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
