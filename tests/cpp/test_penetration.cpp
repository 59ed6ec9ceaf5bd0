#include "muscle_fixture.h"

#include <sinew/error.h>
#include <sinew/penetration.h>

#include <Eigen/LU>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

using namespace sinew;

namespace {

constexpr int kMuscle = 2, kBone = 3;

int label_at(const Volume& v, const Eigen::Vector3d& p) {
  const Eigen::Vector4d x = v.index_to_world.inverse() * Eigen::Vector4d(p.x(), p.y(), p.z(), 1.0);
  const std::int64_t i = std::llround(x.x()), j = std::llround(x.y()), k = std::llround(x.z());
  if (i < 0 || j < 0 || k < 0 || i >= v.dims[0] || j >= v.dims[1] || k >= v.dims[2]) return -1;
  return int(v.at(i, j, k));
}

// Muscle cylinder of radius 25 about (30, 30, z); a bone rod of radius 5 at (bone_x, 30) for
// z in 40..80.
Volume cylinder_mask(double bone_x) {
  Volume v({60, 60, 120}, 0.0f);
  for (std::int64_t k = 0; k < 120; ++k)
    for (std::int64_t j = 0; j < 60; ++j)
      for (std::int64_t i = 0; i < 60; ++i) {
        float id = std::hypot(i - 30.0, j - 30.0) < 25 ? kMuscle : 0;
        if (std::hypot(i - bone_x, j - 30.0) < 5 && k >= 40 && k <= 80) id = kBone;
        v.values[v.index(i, j, k)] = id;
      }
  return v;
}

}  // namespace

TEST(Penetration, MuscleInsideItsRegionPassesOnePushedIntoBoneFails) {
  // The spindle's +x side reaches x = 45 at mid-height.
  MuscleSpec m = test::spindle(50, 41, Eigen::Vector3d(30, 30, 10));
  const MuscleShape sh = build_shape(m);
  const Volume clear = cylinder_mask(70.0);  // rod outside the muscle cylinder
  const PenetrationResult ok = check_muscle_penetration(m, sh, clear, {kMuscle});
  EXPECT_TRUE(ok.ok);
  EXPECT_TRUE(ok.colliding_stations.empty());
  EXPECT_TRUE(ok.message.empty());
  for (int i = 0; i < sh.stations(); ++i) EXPECT_DOUBLE_EQ(ok.safe_half_width[i], sh.half_width[i]);

  const Volume bone = cylinder_mask(48.0);
  const PenetrationResult bad = check_muscle_penetration(m, sh, bone, {kMuscle});
  EXPECT_FALSE(bad.ok);
  ASSERT_FALSE(bad.colliding_stations.empty());
  for (std::size_t c = 0; c < bad.colliding_stations.size(); ++c) {
    const int i = bad.colliding_stations[c];
    EXPECT_GE(sh.axis[i].z(), 38.0);
    EXPECT_LE(sh.axis[i].z(), 82.0);
    EXPECT_EQ(bad.hit_labels[c], kBone);
    EXPECT_EQ(label_at(bone, bad.hit_points[c]), kBone);
    EXPECT_LT(bad.safe_half_width[i], sh.half_width[i]);
    EXPECT_GT(bad.safe_half_width[i], 5.0);  // the rod's near face is at x = 43
  }
  EXPECT_NE(bad.message.find("station " + std::to_string(bad.colliding_stations.front())), std::string::npos);
  // Stations away from the rod are not reported.
  EXPECT_EQ(std::count(bad.colliding_stations.begin(), bad.colliding_stations.end(), 0), 0);
}

TEST(Penetration, ControlPointCheckCoversItsSupportAndTheSafeRadiusIsSafe) {
  MuscleSpec m = test::spindle(50, 81, Eigen::Vector3d(30, 30, 10));
  const MuscleShape sh = build_shape(m);
  const Volume bone = cylinder_mask(48.0);
  // Side b is at -x, far from the rod.
  const int n = int(m.contour_a.curve.control_points().size());
  for (int c = 0; c < n; ++c) EXPECT_TRUE(check_penetration(m, sh, bone, {kMuscle}, 1, c).ok) << c;
  const PenetrationResult end = check_penetration(m, sh, bone, {kMuscle}, 0, 0);
  EXPECT_TRUE(end.ok);
  const auto [lo, hi] = m.contour_a.curve.support(0);
  for (int i : end.stations) EXPECT_TRUE(sh.param_a[i] >= lo && sh.param_a[i] <= hi);
  EXPECT_LT(end.stations.size(), std::size_t(sh.stations()));
  const PenetrationResult mid = check_penetration(m, sh, bone, {kMuscle}, 0, n / 2);
  ASSERT_FALSE(mid.ok);
  // Shrinking a colliding station to its safe half-width clears its whole half section.
  for (std::size_t s = 0; s < mid.stations.size(); ++s) {
    const int i = mid.stations[s];
    const double f = mid.safe_half_width[s] / sh.half_width[i];
    for (int k = 0; k <= 64; ++k)
      for (double r : {0.5 * f, f})
        EXPECT_EQ(label_at(bone, sh.cross_section_point(i, r, -0.5 * M_PI + M_PI * k / 64)), kMuscle);
  }
  EXPECT_THROW(check_penetration(m, sh, bone, {kMuscle}, 0, n), Error);
  EXPECT_THROW(check_penetration(m, sh, bone, {}, 0, 0), Error);
}

TEST(Penetration, MuscleOutsideTheVolumeIsAnError) {
  const Volume v = cylinder_mask(70.0);
  MuscleSpec m = test::spindle(10, 21, Eigen::Vector3d(30, 30, 10));
  EXPECT_NO_THROW(check_inside_volume(m.name, build_shape(m), v));
  m = translated(m, Eigen::Vector3d(0, 0, 50));  // reaches z = 160 > 119
  try {
    check_inside_volume(m.name, build_shape(m), v);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("outside the volume"), std::string::npos);
  }
  // Outside counts as a collision in the check itself.
  EXPECT_FALSE(check_muscle_penetration(m, build_shape(m), v, {kMuscle}).ok);
}

TEST(Penetration, ShrinkToFitClearsTheRodAndKeepsTheStationsAwayFromIt) {
  MuscleSpec m = test::spindle(50, 41, Eigen::Vector3d(30, 30, 10));
  const MuscleShape before = build_shape(m);
  const Volume bone = cylinder_mask(48.0);
  ASSERT_FALSE(check_muscle_penetration(m, before, bone, {kMuscle}).ok);
  const ShrinkResult fit = shrink_to_fit(m, bone, {kMuscle});
  EXPECT_TRUE(fit.check.ok) << fit.check.message;
  EXPECT_GE(fit.rounds, 1);
  const MuscleShape after = build_shape(fit.spec);
  EXPECT_TRUE(check_muscle_penetration(fit.spec, after, bone, {kMuscle}).ok);
  ASSERT_EQ(after.stations(), before.stations());
  EXPECT_EQ(fit.spec.contour_a.curve.control_points().size(), m.contour_a.curve.control_points().size());
  double narrowed_near = 1.0, kept_far = 0.0;
  for (int i = 1; i + 1 < after.stations(); ++i) {
    const double ratio = after.half_width[i] / before.half_width[i];
    const double z = before.axis[i].z();
    if (z > 50 && z < 70) narrowed_near = std::min(narrowed_near, ratio);
    if (z < 25 || z > 95) kept_far = std::max(kept_far, ratio);
  }
  EXPECT_LT(narrowed_near, 0.95);  // narrowed beside the rod (its face at x = 43, the side at 45)
  EXPECT_GT(kept_far, 0.9);        // and not everywhere
  // Nothing to shrink: the spec comes back as given.
  const ShrinkResult same = shrink_to_fit(m, cylinder_mask(70.0), {kMuscle});
  EXPECT_TRUE(same.check.ok);
  EXPECT_EQ(same.rounds, 0);
  EXPECT_EQ(same.spec.contour_a.curve.control_points(), m.contour_a.curve.control_points());
}

TEST(Penetration, ShrinkToFitCannotMoveAnAxisThatLeavesTheRegion) {
  // The muscle cylinder is cut by a slab of bone at z 50..60 that the axis crosses: no
  // half-width clears it, and the result says where it still collides.
  Volume cut = cylinder_mask(70.0);
  for (std::int64_t k = 50; k <= 60; ++k)
    for (std::int64_t j = 0; j < 60; ++j)
      for (std::int64_t i = 0; i < 60; ++i) cut.values[cut.index(i, j, k)] = kBone;
  const MuscleSpec m = test::spindle(50, 41, Eigen::Vector3d(30, 30, 10));
  const ShrinkResult fit = shrink_to_fit(m, cut, {kMuscle}, 3);
  EXPECT_FALSE(fit.check.ok);
  EXPECT_EQ(fit.rounds, 3);
  ASSERT_FALSE(fit.check.colliding_stations.empty());
  EXPECT_EQ(fit.check.hit_labels.front(), kBone);
  EXPECT_THROW(shrink_to_fit(m, cut, {kMuscle}, 0), Error);
}
