#pragma once
// Contours (paper section 5): the slicing plane the user draws on, and the cubic B-spline
// each stroke is fitted with (least squares; the control points the user then edits as a
// Blender NURBS curve). All positions are world (the CT's physical space, mm); plane
// coordinates are (s, t) along the plane's axes.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <string>
#include <utility>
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

}  // namespace sinew
