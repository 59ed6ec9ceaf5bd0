// Fitted cross-sections (issue 23) on phantom CTs of known shape: each fails with the paper's
// rotated contours, which are round, symmetric about the plane and ignore what lies around them.
#include "muscle_fixture.h"

#include <sinew/error.h>
#include <sinew/muscle.h>
#include <sinew/penetration.h>

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>

namespace sinew {
namespace {

constexpr float kFat = -100.0f, kMuscle = 40.0f, kBone = 1200.0f;

// A 1 mm CT of fat, x, y in [-50, 50] and z in [-10, 110] (voxel centres at integers + the
// origin), with `tissue` giving the value at each voxel centre.
Volume phantom(const std::function<float(const Eigen::Vector3d&)>& tissue) {
  Volume v({101, 101, 121}, kFat);
  v.index_to_world.block<3, 1>(0, 3) = Eigen::Vector3d(-50, -50, -10);
  for (std::int64_t k = 0; k < v.dims[2]; ++k)
    for (std::int64_t j = 0; j < v.dims[1]; ++j)
      for (std::int64_t i = 0; i < v.dims[0]; ++i)
        v.values[v.index(i, j, k)] = tissue(Eigen::Vector3d(i - 50.0, j - 50.0, k - 10.0));
  return v;
}

// Two strokes along z at x = +-half_width on the plane y = plane_y (plane axes z and x).
MuscleSpec straight_muscle(double half_width, double plane_y = 0.0, const std::string& name = "m") {
  const SlicingPlane plane{Eigen::Vector3d(0, plane_y, 0), Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0)};
  auto side = [&](double sign) {
    std::vector<Eigen::Vector3d> s;
    for (int k = 0; k <= 40; ++k) s.push_back(Eigen::Vector3d(sign * half_width, plane_y, 2.5 * k));
    return s;
  };
  MuscleSpec m = muscle_from_strokes(name, plane, {side(1), side(-1)}, 6);
  m.stations = 41;
  m.up = Eigen::Vector3d(0, 1, 0);  // binormal +y: "up" is the +y side of the plane
  return m;
}

// Height of station i's boundary above (+1) or below (-1) the plane at in-plane offset x.
double height_at(const MuscleShape& sh, int i, double x, int side) {
  const double a = std::acos(std::clamp(x / sh.half_width[i], -1.0, 1.0));
  return (sh.boundary_offset(i, side > 0 ? a : 2 * M_PI - a)).dot(sh.binormal[i]) * side;
}

TEST(FittedCrossSection, AFlatAsymmetricSlabBesideARodTakesItsOwnThicknessOnEachSide) {
  // A slab 60 mm wide from y = -3 to +9 (the plane at y = 0 is off its middle), a bone rod
  // running along it just above, touching it, and fat around.
  const Volume ct = phantom([](const Eigen::Vector3d& p) {
    if (std::hypot(p.x() - 10.0, p.y() - 15.0) <= 6.0) return kBone;
    return std::abs(p.x()) <= 30.0 && p.y() >= -3.0 && p.y() <= 9.0 ? kMuscle : kFat;
  });
  MuscleSpec m = straight_muscle(30.0);
  const MuscleShape fitted = build_shape(m, {&ct});
  for (int i = 5; i < 36; i += 5)
    for (double x : {-20.0, -10.0, 0.0, 10.0, 20.0}) {
      EXPECT_NEAR(height_at(fitted, i, x, +1), 9.0, 1.0) << "station " << i << " x " << x;
      EXPECT_NEAR(height_at(fitted, i, x, -1), 3.0, 1.0) << "station " << i << " x " << x;
    }
  // The medial axis sits in the slab's middle, off the plane.
  EXPECT_NEAR(fitted.axis[20].y(), 3.0, 0.8);

  m.shape = CrossSectionShape::Rotated;
  const MuscleShape rotated = build_shape(m);
  EXPECT_NEAR(height_at(rotated, 20, 0.0, +1), 30.0, 0.5);  // round: into the rod and the fat
  EXPECT_NEAR(rotated.axis[20].y(), 0.0, 1e-9);
}

TEST(FittedCrossSection, TheMedialAxisFollowsATubeThatCurvesOffThePlane) {
  // A tube of radius 8 mm whose centre leaves the plane y = 0 by up to 4 mm.
  auto centre_y = [](double z) { return 4.0 * std::sin(M_PI * z / 100.0); };
  const Volume ct = phantom([&](const Eigen::Vector3d& p) {
    return std::hypot(p.x(), p.y() - centre_y(p.z())) <= 8.0 && p.z() >= 0 && p.z() <= 100 ? kMuscle : kFat;
  });
  // The strokes where the plane cuts the tube.
  const SlicingPlane plane{Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0)};
  auto side = [&](double sign) {
    std::vector<Eigen::Vector3d> s;
    for (int k = 0; k <= 40; ++k) {
      const double z = 2.5 * k, y = centre_y(z);
      s.push_back(Eigen::Vector3d(sign * std::sqrt(64.0 - y * y), 0, z));
    }
    return s;
  };
  MuscleSpec m = muscle_from_strokes("tube", plane, {side(1), side(-1)}, 8);
  m.stations = 41;
  m.up = Eigen::Vector3d(0, 1, 0);
  const MuscleShape sh = build_shape(m, {&ct});
  for (int i = 8; i <= 32; i += 4) {
    const double z = sh.axis[i].z();
    EXPECT_NEAR(sh.axis[i].y(), centre_y(z), 1.0) << "station " << i;
    EXPECT_NEAR(height_at(sh, i, 0.0, +1), 8.0 + centre_y(z), 1.0) << "station " << i;
    EXPECT_NEAR(height_at(sh, i, 0.0, -1), 8.0 - centre_y(z), 1.0) << "station " << i;
  }
  m.shape = CrossSectionShape::Rotated;
  EXPECT_NEAR(build_shape(m).axis[20].y(), 0.0, 1e-9);  // the paper's axis stays in the plane
}

TEST(FittedCrossSection, TwoTouchingSlabsShareTheirBoundaryAndNeverOverlap) {
  // Two slabs of muscle, y in [-5, 5] and [5, 15], with no septum between them: the CT cannot
  // tell them apart, so only the walls keep the second out of the first.
  const Volume ct = phantom([](const Eigen::Vector3d& p) {
    return std::abs(p.x()) <= 20.0 && p.y() >= -5.0 && p.y() <= 15.0 ? kMuscle : kFat;
  });
  const MuscleSpec a = straight_muscle(20.0, 0.0, "a"), b = straight_muscle(20.0, 10.0, "b");
  Volume walls(ct.dims, 0.0f);
  walls.index_to_world = ct.index_to_world;
  // What b's strokes enclose is b's (the strokes win inside their outline), so a stops short of it.
  MuscleSpec flat_b = b;
  flat_b.shape = CrossSectionShape::Rotated;
  flat_b.thickness = 1e-6;
  mark_muscle(build_shape(flat_b), walls, 2.0f);
  const MuscleShape sa = build_shape(a, {&ct, &walls, {2}});
  mark_muscle(sa, walls, 1.0f);
  const MuscleShape sb = build_shape(b, {&ct, &walls, {1}});
  for (int i = 5; i < 36; i += 5) {
    EXPECT_NEAR(height_at(sa, i, 0.0, -1), 5.0, 1.0);  // its own edge below
    EXPECT_LT(height_at(sa, i, 0.0, +1), 10.0);        // short of b's outline above
    EXPECT_NEAR(height_at(sb, i, 0.0, +1), 5.0, 1.0);
    // b reaches down to a's boundary and no further: one boundary, not two.
    EXPECT_NEAR(10.0 - height_at(sb, i, 0.0, -1), height_at(sa, i, 0.0, +1), 1.5);
  }
  Volume only_b(ct.dims, 0.0f);
  only_b.index_to_world = ct.index_to_world;
  mark_muscle(sb, only_b, 1.0f);
  Volume only_a(ct.dims, 0.0f);
  only_a.index_to_world = ct.index_to_world;
  mark_muscle(sa, only_a, 1.0f);
  std::size_t both = 0, in_a = 0;
  for (std::size_t n = 0; n < ct.values.size(); ++n) {
    in_a += only_a.values[n] > 0;
    both += only_a.values[n] > 0 && only_b.values[n] > 0;
  }
  EXPECT_GT(in_a, 5000u);
  EXPECT_LT(double(both), 0.05 * double(in_a));  // at most the shared boundary's voxels
}

TEST(FittedCrossSection, AWallRefusesOnlyWhereItReachesAVoxelIntoTheMuscle) {
  // A slab of muscle whose strokes run at x = +-20 mm; the labels put bone (4) at x = 20 only
  // (an edge voxel the stroke lies on: the classification's partial volume), then from 17 mm
  // (a bone the strokes are drawn across).
  const Volume ct = phantom([](const Eigen::Vector3d& p) {
    return std::abs(p.x()) <= 30.0 && std::abs(p.y()) <= 6.0 ? kMuscle : kFat;
  });
  auto labels_with_bone_from = [&](double x0) {
    Volume lab(ct.dims, 0.0f);
    lab.index_to_world = ct.index_to_world;
    for (std::int64_t k = 0; k < ct.dims[2]; ++k)
      for (std::int64_t j = 0; j < ct.dims[1]; ++j)
        for (std::int64_t i = 0; i < ct.dims[0]; ++i) {
          const double x = double(i) - 50.0;
          lab.values[lab.index(i, j, k)] = x >= x0 && x <= 20.0 ? 4.0f : 2.0f;
        }
    return lab;
  };
  const MuscleSpec m = straight_muscle(20.0);
  for (const auto& [x0, refused] : {std::pair{20.0, false}, std::pair{17.0, true}}) {
    const Volume lab = labels_with_bone_from(x0);
    const MuscleShape sh = build_shape(m, {&ct, &lab, {4}});
    EXPECT_EQ(check_muscle_penetration(m, sh, lab, {0, 2}).ok, !refused) << "bone from x = " << x0;
    MuscleSpec rotated = m;
    rotated.shape = CrossSectionShape::Rotated;  // the paper's check refuses even the edge voxel
    EXPECT_FALSE(check_muscle_penetration(rotated, build_shape(rotated), lab, {0, 2}).ok);
  }
}

TEST(FittedCrossSection, WithoutACtItIsAnErrorAndTheRotatedShapeNeedsNone) {
  MuscleSpec m = straight_muscle(10.0);
  EXPECT_THROW(build_shape(m), Error);
  // A CT of NaN has no muscle values to fit to: an error naming the muscle, not a crash.
  const Volume nan_ct = phantom([](const Eigen::Vector3d&) { return std::numeric_limits<float>::quiet_NaN(); });
  try {
    build_shape(m, {&nan_ct});
    ADD_FAILURE() << "a CT without a finite value was fitted to";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("muscle 'm'"), std::string::npos) << e.what();
  }
  m.shape = CrossSectionShape::Rotated;
  EXPECT_NO_THROW(build_shape(m));
}

TEST(FittedCrossSection, ACrossSectionReachingPastTheCtIsClippedNotRefused) {
  // Muscle to the CT's edge at y = +50: the strokes are inside, the section stops at the edge.
  const Volume ct = phantom([](const Eigen::Vector3d& p) { return std::abs(p.x()) <= 10.0 ? kMuscle : kFat; });
  const MuscleSpec m = straight_muscle(10.0, 45.0);
  const MuscleShape sh = build_shape(m, {&ct});
  EXPECT_NO_THROW(check_inside_volume(m.name, sh, ct));
  EXPECT_LE(sh.centre[20].y() + height_at(sh, 20, 0.0, +1), 50.5);
}

}  // namespace
}  // namespace sinew
