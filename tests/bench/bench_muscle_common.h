#pragma once
// Muscles for the modeling benchmarks: spindles along z, half-width 15 + 8 sin, on x-z planes.
#include <sinew/muscle.h>

#include <cmath>
#include <vector>

namespace sinew::bench {

inline MuscleSpec spindle(const Eigen::Vector3d& origin, double length, int fibers, int stations) {
  const SlicingPlane plane{origin, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0)};
  std::vector<std::vector<Eigen::Vector3d>> strokes(2);
  for (int k = 0; k < 80; ++k) {
    const double s = length * k / 79, w = 15.0 + 8.0 * std::sin(M_PI * s / length);
    strokes[0].push_back(plane.to_world(Eigen::Vector2d(s, w)));
    strokes[1].push_back(plane.to_world(Eigen::Vector2d(s, -w)));
  }
  MuscleSpec m = muscle_from_strokes("bench", plane, strokes, 8);
  m.fiber_count = fibers;
  m.stations = stations;
  m.thickness = 0.8;
  m.shape = CrossSectionShape::Rotated;  // no CT around it (bench_cross_section fits one)
  return m;
}

}  // namespace sinew::bench
