#include "muscle_fixture.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/muscle.h>

#include <Eigen/Geometry>

#include <map>

using namespace sinew;
using sinew::test::profile;
using sinew::test::side_stroke;
using sinew::test::spindle;
using sinew::test::z_plane;

namespace {

// Ray-casting parity test against a closed triangle mesh (Moller-Trumbore).
bool inside_mesh(const SurfaceMesh& m, const Eigen::Vector3d& p) {
  const Eigen::Vector3d dir = Eigen::Vector3d(0.3, 0.9, 0.1).normalized();  // avoid axis-aligned edges
  int hits = 0;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = m.vertices[t[0]], e1 = m.vertices[t[1]] - a, e2 = m.vertices[t[2]] - a;
    const Eigen::Vector3d h = dir.cross(e2);
    const double det = e1.dot(h);
    if (std::abs(det) < 1e-14) continue;
    const Eigen::Vector3d s = p - a;
    const double u = s.dot(h) / det;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = dir.dot(q) / det;
    if (v < 0 || u + v > 1) continue;
    if (e2.dot(q) / det > 0) ++hits;
  }
  return hits % 2 == 1;
}

}  // namespace

TEST(MuscleShape, MedialAxisHalfWidthsAndFrames) {
  const MuscleSpec m = spindle(100, 41);
  const MuscleShape sh = build_shape(m);
  ASSERT_EQ(sh.stations(), 41);
  for (int i = 0; i < sh.stations(); ++i) {
    // Paired samples' midpoints are the axis; the sides are mirror images about x = 0.
    EXPECT_LT((sh.axis[i] - 0.5 * (sh.side_a[i] + sh.side_b[i])).norm(), 1e-12);
    EXPECT_NEAR(sh.axis[i].x(), 0.0, 1e-6);
    EXPECT_NEAR(sh.axis[i].y(), 0.0, 1e-9);
    EXPECT_NEAR(sh.half_width[i], profile(sh.axis[i].z()), 0.02);
    EXPECT_NEAR(sh.depth[i], m.thickness * sh.half_width[i], 1e-12);
    EXPECT_NEAR(sh.tangent[i].norm(), 1.0, 1e-12);
    EXPECT_NEAR(sh.tangent[i].z(), 1.0, 1e-6);
    EXPECT_NEAR(sh.tangent[i].dot(sh.normal[i]), 0.0, 1e-12);
    EXPECT_NEAR(sh.tangent[i].dot(sh.binormal[i]), 0.0, 1e-12);
    EXPECT_LT((sh.normal[i].cross(sh.binormal[i]) - sh.tangent[i]).norm(), 1e-12);  // right-handed
  }
  EXPECT_NEAR(sh.axis.front().z(), 0.0, 1e-9);
  EXPECT_NEAR(sh.axis.back().z(), 100.0, 1e-9);
  EXPECT_DOUBLE_EQ(sh.axis_fraction.back(), 1.0);
}

TEST(MuscleShape, SideDrawnBackwardsIsPairedStartToStart) {
  auto b = side_stroke(-1.0);
  std::reverse(b.begin(), b.end());
  MuscleSpec m = muscle_from_strokes("m", z_plane(), {side_stroke(1.0), b}, 8);
  m.stations = 21;
  m.shape = CrossSectionShape::Rotated;
  const MuscleShape sh = build_shape(m);
  for (int i = 0; i < sh.stations(); ++i) {
    EXPECT_NEAR(sh.axis[i].x(), 0.0, 1e-6);
    EXPECT_NEAR(sh.side_b[i].z(), sh.side_a[i].z(), 1e-6);
    EXPECT_LT((m.contour_b.evaluate(sh.param_b[i]) - sh.side_b[i]).norm(), 1e-9);
  }
}

TEST(MuscleShape, SurfaceIsClosedAndOutwardFacing) {
  MuscleSpec m = spindle(50, 30);
  m.thickness = 0.6;
  const MuscleShape sh = build_shape(m);
  std::map<std::pair<int, int>, int> directed;
  double volume = 0.0;
  for (const auto& t : sh.surface.triangles) {
    for (int e = 0; e < 3; ++e) ++directed[{t[e], t[(e + 1) % 3]}];
    const auto &a = sh.surface.vertices[t[0]], &b = sh.surface.vertices[t[1]], &c = sh.surface.vertices[t[2]];
    volume += a.dot(b.cross(c)) / 6.0;
  }
  for (const auto& [edge, count] : directed) {
    EXPECT_EQ(count, 1);  // consistently wound
    EXPECT_EQ(directed.count({edge.second, edge.first}), 1u) << "open edge";
  }
  // Positive volume means outward normals; it matches the integral of the elliptic sections.
  double expect = 0.0;
  for (int k = 0; k < 1000; ++k) {
    const double z = 100.0 * (k + 0.5) / 1000, w = profile(z);
    expect += M_PI * w * (m.thickness * w) * 0.1;
  }
  EXPECT_GT(volume, 0.0);
  EXPECT_NEAR(volume, expect, 0.03 * expect);  // the 32-gon rings are slightly inside the ellipses
}

TEST(Fibers, SunflowerFibersLieInTheirCrossSectionsInsideTheSurface) {
  MuscleSpec m = spindle(150, 25);
  m.thickness = 0.7;
  const MuscleShape sh = build_shape(m);
  const FiberBundle fb = build_fibers(m, sh);
  ASSERT_EQ(fb.fiber_count, 150);
  ASSERT_EQ(fb.points.size(), 150u * 25u);
  for (int f = 0; f < fb.fiber_count; ++f)
    for (int i = 0; i < fb.stations; ++i) {
      const Eigen::Vector3d rel = fb.point(f, i) - sh.axis[i];
      EXPECT_NEAR(rel.dot(sh.tangent[i]), 0.0, 1e-9);  // in the cross-section's plane
      const double x = rel.dot(sh.normal[i]) / sh.half_width[i], y = rel.dot(sh.binormal[i]) / sh.depth[i];
      EXPECT_LE(std::hypot(x, y), m.fiber_extent + 1e-9);
      if (i > 0 && i + 1 < fb.stations) {
        EXPECT_TRUE(inside_mesh(sh.surface, fb.point(f, i))) << f << " " << i;
      }
    }
  // Fibers keep their normalised polar coordinates from station to station.
  for (int f = 0; f < fb.fiber_count; f += 7) {
    const auto polar = [&](int i) {
      const Eigen::Vector3d rel = fb.point(f, i) - sh.axis[i];
      return Eigen::Vector2d(rel.dot(sh.normal[i]) / sh.half_width[i], rel.dot(sh.binormal[i]) / sh.depth[i]);
    };
    for (int i = 1; i < fb.stations; ++i) EXPECT_LT((polar(i) - polar(0)).norm(), 1e-9);
  }
  // Equal area per fiber: half the fibers lie within 1/sqrt(2) of the extent.
  int inner = 0;
  for (int f = 0; f < fb.fiber_count; ++f) {
    const Eigen::Vector3d rel = fb.point(f, 12) - sh.axis[12];
    inner += std::hypot(rel.dot(sh.normal[12]) / sh.half_width[12], rel.dot(sh.binormal[12]) / sh.depth[12]) <
             m.fiber_extent / std::sqrt(2.0);
  }
  EXPECT_NEAR(inner, 75, 1);
}

TEST(Fibers, TendonFractionsAtTheRearBothEndsOrWhereTheSectionTapers) {
  MuscleSpec m = spindle(20, 101);
  const MuscleShape sh = build_shape(m);
  auto tendon_stations = [&](const FiberBundle& fb) {
    std::vector<int> s;
    for (int i = 0; i < fb.stations; ++i) {
      for (int f = 1; f < fb.fiber_count; ++f) EXPECT_EQ(fb.is_tendon(f, i), fb.is_tendon(0, i));
      if (fb.is_tendon(0, i)) s.push_back(i);
    }
    return s;
  };
  m.tendon = {TendonSettings::Mode::Rear, 0.2, 0.0};
  auto s = tendon_stations(build_fibers(m, sh));
  ASSERT_FALSE(s.empty());
  EXPECT_NEAR(double(s.size()) / 101, 0.2, 1.0 / 100);
  EXPECT_EQ(s.back(), 100);
  EXPECT_EQ(s.back() - s.front() + 1, int(s.size()));  // one run at the rear end
  m.tendon = {TendonSettings::Mode::Both, 0.1, 0.0};
  s = tendon_stations(build_fibers(m, sh));
  EXPECT_NEAR(double(s.size()) / 101, 0.2, 2.0 / 100);
  EXPECT_EQ(s.front(), 0);
  EXPECT_EQ(s.back(), 100);
  m.tendon = {TendonSettings::Mode::None, 0.1, 0.0};
  EXPECT_TRUE(tendon_stations(build_fibers(m, sh)).empty());
  // Taper: the spindle's mean radius is 10 at the ends and 15 in the middle.
  m.tendon = {TendonSettings::Mode::Taper, 0.0, 12.0};
  const auto fb = build_fibers(m, sh);
  for (int i = 0; i < sh.stations(); ++i)
    EXPECT_EQ(fb.is_tendon(0, i), 0.5 * (sh.half_width[i] + sh.depth[i]) < 12.0) << i;
  EXPECT_FALSE(fb.is_tendon(0, 50));
  EXPECT_TRUE(fb.is_tendon(0, 0));
}

TEST(MuscleEdits, TranslateRotateScaleAndCloneAreValues) {
  const MuscleSpec m = spindle(40, 16);
  const FiberBundle base = build_fibers(m, build_shape(m));
  const Eigen::Vector3d off(3, -7, 11);
  const MuscleSpec moved = translated(m, off);
  const FiberBundle fm = build_fibers(moved, build_shape(moved));
  for (std::size_t k = 0; k < base.points.size(); ++k) EXPECT_LT((fm.points[k] - base.points[k] - off).norm(), 1e-9);

  const Eigen::Vector3d c(0, 0, 50);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0, 0, 1)).toRotationMatrix();
  const MuscleSpec turned = rotated(m, R, c);
  const MuscleShape st = build_shape(turned), s0 = build_shape(m);
  for (int i = 0; i < st.stations(); ++i) {
    EXPECT_LT((st.axis[i] - (c + R * (s0.axis[i] - c))).norm(), 1e-9);
    EXPECT_NEAR(st.half_width[i], s0.half_width[i], 1e-9);
  }
  const MuscleSpec big = scaled(m, 1.5, Eigen::Vector3d::Zero());
  const MuscleShape sb = build_shape(big);
  for (int i = 0; i < sb.stations(); ++i) EXPECT_NEAR(sb.half_width[i], 1.5 * s0.half_width[i], 1e-6);

  MuscleSpec clone = m;  // a clone is a copy; editing it leaves the original alone
  clone.contour_a.curve.set_control_point(2, Eigen::Vector2d(30, 30));
  EXPECT_NE(clone.contour_a.curve.control_points()[2], m.contour_a.curve.control_points()[2]);
  EXPECT_THROW(scaled(m, 0.0, c), Error);
  EXPECT_THROW(rotated(m, 2.0 * R, c), Error);
}
