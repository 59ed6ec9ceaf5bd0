#include "muscle_fixture.h"

#include <sinew/contour.h>
#include <sinew/error.h>
#include <sinew/muscle.h>

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

using namespace sinew;
using sinew::test::side_stroke;
using sinew::test::spindle;
using sinew::test::z_plane;

TEST(Contour, FitFollowsTheStrokeAndKeepsItsEnds) {
  // A quarter circle of radius 50 drawn on a tilted, scaled plane.
  const SlicingPlane plane{Eigen::Vector3d(5, -3, 40), Eigen::Vector3d(2, 0, 0), Eigen::Vector3d(0, 1.2, 1.6)};
  std::vector<Eigen::Vector3d> stroke;
  for (int k = 0; k < 80; ++k) {
    const double a = 0.5 * M_PI * k / 79;
    stroke.push_back(plane.origin + 50 * std::cos(a) * plane.u.normalized() + 50 * std::sin(a) * plane.v.normalized());
  }
  const Contour c = fit_contour(plane, stroke, 8);
  EXPECT_EQ(c.curve.control_points().size(), 8u);
  EXPECT_LT((c.evaluate(0.0) - stroke.front()).norm(), 1e-9);
  EXPECT_LT((c.evaluate(1.0) - stroke.back()).norm(), 1e-9);
  for (int k = 0; k <= 200; ++k) {
    const Eigen::Vector3d p = c.evaluate(k / 200.0) - plane.origin;
    EXPECT_NEAR(p.norm(), 50.0, 0.02);              // on the circle
    EXPECT_NEAR(p.dot(plane.normal()), 0.0, 1e-9);  // in the plane
  }
  EXPECT_NEAR(c.length(), 0.5 * M_PI * 50, 0.05);
}

TEST(Contour, ResampleIsEquallySpacedByArcLength) {
  const Contour c = fit_contour(z_plane(), side_stroke(1.0), 8);
  std::vector<double> t;
  const auto pts = c.resample(33, &t);
  const double step = c.length() / 32;
  for (int i = 0; i + 1 < 33; ++i) {
    EXPECT_NEAR((pts[i + 1] - pts[i]).norm(), step, 1e-3 * step);
    EXPECT_LT(t[i], t[i + 1]);
    EXPECT_LT((c.evaluate(t[i]) - pts[i]).norm(), 1e-12);
  }
}

TEST(Contour, EditingAControlPointMovesOnlyItsSupport) {
  Contour c = fit_contour(z_plane(), side_stroke(1.0), 8);
  const Contour before = c;
  c.curve.set_control_point(3, c.curve.control_points()[3] + Eigen::Vector2d(0, 4));
  const auto [lo, hi] = c.curve.support(3);
  int moved = 0;
  for (int k = 0; k <= 100; ++k) {
    const double t = k / 100.0;
    const double d = (c.evaluate(t) - before.evaluate(t)).norm();
    if (t <= lo || t >= hi) EXPECT_LT(d, 1e-12) << t;
    else moved += d > 1e-6;
  }
  EXPECT_GT(moved, 0);
  // The edited control point is where the world position says.
  EXPECT_LT((c.control_points_world()[3] - c.plane.to_world(c.curve.control_points()[3])).norm(), 1e-12);
}

TEST(Contour, BadStrokesAndPlanesGiveClearErrors) {
  auto message = [](auto fn) {
    try {
      fn();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const SlicingPlane plane = z_plane();
  auto stroke = side_stroke(1.0);
  EXPECT_NE(message([&] { fit_contour(plane, {stroke[0], stroke[1], stroke[2]}); }).find("at least 4"), std::string::npos);
  EXPECT_NE(message([&] { fit_contour(plane, std::vector<Eigen::Vector3d>(10, stroke[3])); }).find("zero length"),
            std::string::npos);
  const std::vector<Eigen::Vector3d> bow = {{0, 0, 0}, {10, 0, 10}, {10, 0, 0}, {0, 0, 10}, {0, 0, 20}};
  EXPECT_NE(message([&] { fit_contour(plane, bow); }).find("crosses itself"), std::string::npos);
  SlicingPlane parallel{Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(2, 0, 0)};
  EXPECT_NE(message([&] { fit_contour(parallel, stroke); }).find("parallel"), std::string::npos);
  SlicingPlane zero{Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::Zero()};
  EXPECT_NE(message([&] { fit_contour(zero, stroke); }).find("zero length"), std::string::npos);
  EXPECT_NE(message([&] { muscle_from_strokes("m", plane, {stroke}); }).find("exactly two strokes"), std::string::npos);
  EXPECT_NE(message([&] { fit_contour(plane, stroke, 3); }).find("at least 4 control points"), std::string::npos);
  stroke[5].x() = std::nan("");
  EXPECT_NE(message([&] { fit_contour(plane, stroke); }).find("finite"), std::string::npos);

  MuscleSpec m = spindle();
  m.fiber_count = 0;
  const MuscleShape sh = build_shape(m);
  EXPECT_NE(message([&] { build_fibers(m, sh); }).find("fiber count"), std::string::npos);
  m = spindle();
  m.stations = 1;
  EXPECT_NE(message([&] { build_shape(m); }).find("stations"), std::string::npos);
  m = spindle();
  m.thickness = 0;
  EXPECT_NE(message([&] { build_shape(m); }).find("thickness"), std::string::npos);
}
