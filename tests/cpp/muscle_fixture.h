#pragma once
// A muscle drawn on a plane through the origin: the axis runs along world z (plane u), the
// sides are at +/- (10 + 5 sin(pi s / L)) along world x (plane v), s the height.
#include <sinew/muscle.h>

#include <cmath>
#include <vector>

namespace sinew::test {

inline double profile(double s, double length = 100.0) { return 10.0 + 5.0 * std::sin(M_PI * s / length); }

inline SlicingPlane z_plane(const Eigen::Vector3d& origin = Eigen::Vector3d::Zero()) {
  return SlicingPlane{origin, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0)};
}

inline std::vector<Eigen::Vector3d> side_stroke(double sign, int points = 60, double length = 100.0,
                                                const Eigen::Vector3d& origin = Eigen::Vector3d::Zero()) {
  std::vector<Eigen::Vector3d> s;
  for (int k = 0; k < points; ++k) {
    const double z = length * k / (points - 1);
    s.push_back(origin + Eigen::Vector3d(sign * profile(z, length), 0, z));
  }
  return s;
}

inline MuscleSpec spindle(int fibers = 200, int stations = 64,
                          const Eigen::Vector3d& origin = Eigen::Vector3d::Zero()) {
  MuscleSpec m = muscle_from_strokes("spindle", z_plane(origin),
                                     {side_stroke(1.0, 60, 100.0, origin), side_stroke(-1.0, 60, 100.0, origin)}, 8);
  m.fiber_count = fibers;
  m.stations = stations;
  m.shape = CrossSectionShape::Rotated;  // no CT around it to fit to
  m.fiber_extent = 0.9;
  return m;
}

}  // namespace sinew::test
