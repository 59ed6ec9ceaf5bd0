#include "muscle_fixture.h"
#include "test_util.h"

#include <sinew/context.h>
#include <sinew/error.h>
#include <sinew/io.h>
#include <sinew/penetration.h>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>

using namespace sinew;

namespace {

constexpr int kSkin = 1, kMuscle = 2, kBone = 3, kFat = 4;

}  // namespace

TEST(RegionContext, PrincipalAxesBoxPlaneAndRoomOfAnEllipsoid) {
  Volume v({100, 100, 100}, 0.0f);
  v.index_to_world.block<3, 1>(0, 3) = Eigen::Vector3d(-50, -50, -50);  // centre voxel at the origin
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.5, Eigen::Vector3d(0, 1, 0)) *
                             Eigen::AngleAxisd(0.3, Eigen::Vector3d(0, 0, 1))).toRotationMatrix();
  const Eigen::Vector3d c(3, -2, 1), semi(30, 12, 6);
  for (std::int64_t k = 0; k < 100; ++k)
    for (std::int64_t j = 0; j < 100; ++j)
      for (std::int64_t i = 0; i < 100; ++i) {
        const Eigen::Vector3d p = Eigen::Vector3d(i, j, k) - Eigen::Vector3d(50, 50, 50);
        const Eigen::Vector3d q = R.transpose() * (p - c);
        float id = 0;
        if ((q.array() / semi.array()).matrix().squaredNorm() <= 1.0) id = kMuscle;
        if ((q - Eigen::Vector3d(40, 0, 0)).norm() <= 4) id = kBone;
        if (std::abs((p - c).norm() - 45.5) <= 0.5) id = kSkin;
        if ((p - Eigen::Vector3d(-40, 38, 38)).norm() < 5) id = kMuscle;  // another, disconnected muscle
        v.values[v.index(i, j, k)] = id;
      }
  const RegionContext ctx = region_context(v, kMuscle, c + Eigen::Vector3d(1, 1, 0), kBone, kSkin);
  const double volume = 4.0 / 3.0 * M_PI * semi.prod();
  EXPECT_NEAR(double(ctx.voxel_count), volume, 0.03 * volume);
  EXPECT_LT((ctx.centroid - c).norm(), 0.1);
  for (int a = 0; a < 3; ++a) {
    EXPECT_GT(std::abs(ctx.axes.col(a).dot(R.col(a))), 0.999) << a;
    EXPECT_NEAR(ctx.spread[a], semi[a] / std::sqrt(5.0), 0.05 * semi[a]);  // a solid ellipsoid's deviation
    EXPECT_NEAR(ctx.box_max[a], semi[a], 1.0);
    EXPECT_NEAR(ctx.box_min[a], -semi[a], 1.0);
  }
  EXPECT_NEAR(ctx.axes.determinant(), 1.0, 1e-9);
  EXPECT_GE(ctx.axes.col(0).z(), 0.0);  // long axis up the volume's z
  EXPECT_LT((ctx.plane.origin - ctx.centroid).norm(), 1e-12);
  EXPECT_LT((ctx.plane.u - ctx.axes.col(0)).norm(), 1e-12);
  EXPECT_LT((ctx.plane.v - ctx.axes.col(1)).norm(), 1e-12);
  ctx.plane.validate();
  // The bone sits 36..44 along the long axis on one side; skin is 45 away all round.
  const int bone_side = R.col(0).dot(ctx.axes.col(0)) > 0 ? 0 : 1;
  EXPECT_NEAR(ctx.bone_distance[bone_side], 36.0, 1.0);
  EXPECT_EQ(ctx.bone_distance[1 - bone_side], -1.0);
  for (int d = 2; d < 6; ++d) EXPECT_EQ(ctx.bone_distance[d], -1.0);
  for (int d = 0; d < 6; ++d) EXPECT_NEAR(ctx.skin_distance[d], 45.0, 1.0) << d;

  EXPECT_THROW(region_context(v, kMuscle, Eigen::Vector3d(-45, 45, -45), kBone, kSkin), Error);
}

namespace {

// A label volume from the real leg CT by Hounsfield thresholds (a stand-in for the classifier):
// air < -500, fat up to -30, muscle up to 150, bone above 200, skin the body's outer voxels.
Volume leg_labels(const Volume& ct) {
  Volume lab(ct.dims, 0.0f);
  lab.index_to_world = ct.index_to_world;
  for (std::size_t n = 0; n < ct.values.size(); ++n) {
    const float hu = ct.values[n];
    lab.values[n] = hu < -500 ? 0 : hu < -30 ? kFat : hu <= 150 ? kMuscle : hu > 200 ? kBone : kFat;
  }
  const auto& d = ct.dims;
  std::vector<float> out = lab.values;
  for (std::int64_t k = 1; k + 1 < d[2]; ++k)
    for (std::int64_t j = 1; j + 1 < d[1]; ++j)
      for (std::int64_t i = 1; i + 1 < d[0]; ++i) {
        if (lab.at(i, j, k) == 0) continue;
        if (lab.at(i - 1, j, k) == 0 || lab.at(i + 1, j, k) == 0 || lab.at(i, j - 1, k) == 0 ||
            lab.at(i, j + 1, k) == 0)
          out[lab.index(i, j, k)] = kSkin;
      }
  lab.values = out;
  return lab;
}

// True when every voxel in the box about (i, j, k) has the label.
bool box_is(const Volume& v, std::int64_t i, std::int64_t j, std::int64_t k, int r, int rz, int id) {
  for (std::int64_t z = k - rz; z <= k + rz; ++z)
    for (std::int64_t y = j - r; y <= j + r; ++y)
      for (std::int64_t x = i - r; x <= i + r; ++x)
        if (x < 0 || y < 0 || z < 0 || x >= v.dims[0] || y >= v.dims[1] || z >= v.dims[2] || v.at(x, y, z) != id)
          return false;
  return true;
}

}  // namespace

TEST(LegCt, ContextAndPenetrationOnAThresholdedLabelVolume) {
  const Volume ct = read_volume(test::shared_data("vhf_lower_limb/vhf_leg_right_1mm.nhdr"));
  const Volume lab = leg_labels(ct);
  // A spot deep in the calf: the first voxel (scanning slice 250) inside a box of muscle.
  std::int64_t pi = -1, pj = -1, pk = -1;
  for (std::int64_t k = 250; k < 300 && pi < 0; k += 5)
    for (std::int64_t j = 0; j < ct.dims[1] && pi < 0; ++j)
      for (std::int64_t i = 0; i < ct.dims[0] && pi < 0; ++i)
        if (box_is(lab, i, j, k, 4, 12, kMuscle)) pi = i, pj = j, pk = k;
  ASSERT_GE(pi, 0) << "no muscle box in the thresholded leg";
  const Eigen::Vector3d p = (ct.index_to_world * Eigen::Vector4d(double(pi), double(pj), double(pk), 1)).head<3>();

  const RegionContext ctx = region_context(lab, kMuscle, p, kBone, kSkin);
  EXPECT_GT(ctx.voxel_count, 20000);
  EXPECT_GT(std::abs(ctx.axes.col(0).z()), 0.9);  // the calf muscles run along the leg
  EXPECT_GT(ctx.spread[0], ctx.spread[1]);
  int skin_found = 0, bone_found = 0;
  for (int d = 0; d < 6; ++d) {
    skin_found += ctx.skin_distance[d] > 0;
    bone_found += ctx.bone_distance[d] >= 0;
  }
  EXPECT_GE(skin_found, 3);  // across the leg the skin encloses the muscles
  EXPECT_GE(bone_found, 1);

  // A thin muscle (half-width 3 mm, 20 mm long) inside the all-muscle box passes ...
  const SlicingPlane plane{p - Eigen::Vector3d(0, 0, 10), Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0)};
  auto side = [&](double s) {
    std::vector<Eigen::Vector3d> pts;
    for (int k = 0; k < 20; ++k) pts.push_back(plane.to_world(Eigen::Vector2d(20.0 * k / 19, s * 3.0)));
    return pts;
  };
  MuscleSpec m = muscle_from_strokes("calf", plane, {side(1), side(-1)});
  m.stations = 21;
  // Fitted to the CT around it, with every other region a wall.
  const ShapeContext walls{&ct, &lab, {0, kFat, kBone, kSkin}};
  const MuscleShape sh = build_shape(m, walls);
  check_inside_volume(m.name, sh, lab);
  const PenetrationResult clear = check_muscle_penetration(m, sh, lab, {kMuscle});
  EXPECT_TRUE(clear.ok) << clear.message << " label " << (clear.hit_labels.empty() ? -9 : clear.hit_labels[0])
                        << " depth " << sh.depth[0] << " centre " << sh.centre[0].transpose() << " p " << p.transpose();

  // ... and the same muscle moved onto the tibia fails, naming bone.
  std::int64_t bi = -1, bj = -1;
  for (std::int64_t j = 0; j < ct.dims[1] && bi < 0; ++j)
    for (std::int64_t i = 0; i < ct.dims[0] && bi < 0; ++i)
      if (box_is(lab, i, j, pk, 1, 10, kBone)) bi = i, bj = j;
  ASSERT_GE(bi, 0) << "no bone in slice " << pk;
  const Eigen::Vector3d b = (ct.index_to_world * Eigen::Vector4d(double(bi), double(bj), double(pk), 1)).head<3>();
  const MuscleSpec pushed = translated(m, b - p);
  const PenetrationResult r = check_muscle_penetration(pushed, build_shape(pushed, walls), lab, {kMuscle});
  EXPECT_FALSE(r.ok);
  EXPECT_GT(r.colliding_stations.size(), 10u);
  EXPECT_GT(std::count(r.hit_labels.begin(), r.hit_labels.end(), kBone), 0);
  EXPECT_NE(r.message.find("calf"), std::string::npos);
}

TEST(SamplePlane, LinearValuesAreExactAndOutsideIsMarked) {
  // value = 2x + 3y + 5z (index space) on a volume with 2 mm voxels shifted to (10, 0, 0).
  Volume v({8, 6, 5});
  for (std::int64_t k = 0; k < 5; ++k)
    for (std::int64_t j = 0; j < 6; ++j)
      for (std::int64_t i = 0; i < 8; ++i) v.values[v.index(i, j, k)] = float(2 * i + 3 * j + 5 * k);
  v.index_to_world.diagonal() << 2, 2, 2, 1;
  v.index_to_world(0, 3) = 10;
  // The plane z = 4 mm (k = 2), u along x, v along y, both in mm.
  const SlicingPlane p{{10, 0, 4}, {1, 0, 0}, {0, 1, 0}};
  const int w = 7, h = 5;
  const auto s = sample_plane(v, p, {0, 0}, {14, 10}, w, h, false, -1.0f);
  ASSERT_EQ(s.size(), std::size_t(w * h));
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double x = (c + 0.5) * 2.0, y = (r + 0.5) * 2.0;  // mm from the plane origin
      EXPECT_NEAR(s[std::size_t(r) * w + c], 2 * (x / 2) + 3 * (y / 2) + 5 * 2, 1e-4) << r << " " << c;
    }
  // Half the plane beyond the volume's x (index 7.5 = 25 mm): outside.
  const auto far = sample_plane(v, p, {10, 0}, {30, 10}, 4, 1, false, -1.0f);
  EXPECT_GE(far[0], 0.0f);
  EXPECT_EQ(far[3], -1.0f);
}

TEST(SamplePlane, NearestKeepsLabelIdsAndBadSizesAreErrors) {
  Volume v({4, 1, 1});
  v.values = {1, 1, 4, 4};
  const SlicingPlane p{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  // Between voxel 1 (id 1) and voxel 2 (id 4): trilinear invents 2.5, nearest keeps an id.
  const auto lin = sample_plane(v, p, {1.0, -0.5}, {2.0, 0.5}, 1, 1, false, 0.0f);
  const auto ids = sample_plane(v, p, {1.0, -0.5}, {2.2, 0.5}, 1, 1, true, 0.0f);
  EXPECT_NEAR(lin[0], 2.5f, 1e-5);
  EXPECT_EQ(ids[0], 4.0f);
  EXPECT_THROW(sample_plane(v, p, {0, 0}, {1, 1}, 0, 3, false, 0.0f), Error);
  EXPECT_THROW(sample_plane(v, SlicingPlane{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {0, 0}, {1, 1}, 2, 2, false, 0.0f), Error);
}

TEST(RegionContext, NearRadiusSizesThePlaneToThePartNearThePoint) {
  // One muscle region 80 wide (x), 20 deep (y), 100 long (z), as a limb's muscles are one
  // component: near a point at x = 70 the plane spans the region's length but only the part
  // within 12 mm across, and passes through the point, along the whole region's axes.
  Volume v({100, 40, 120}, 0.0f);
  for (std::int64_t k = 10; k < 110; ++k)
    for (std::int64_t j = 10; j < 30; ++j)
      for (std::int64_t i = 10; i < 90; ++i) v.values[v.index(i, j, k)] = kMuscle;
  const Eigen::Vector3d point(70, 19.5, 60);
  const RegionContext whole = region_context(v, kMuscle, point);
  const RegionContext near = region_context(v, kMuscle, point, -1, -1, 12.0);
  EXPECT_GT(std::abs(near.axes.col(0).z()), 0.999);
  EXPECT_LT((near.axes - whole.axes).norm(), 1e-9);
  const Eigen::Vector3d n = near.plane.u.cross(near.plane.v);
  EXPECT_LT(std::abs((near.plane.origin - point).dot(n)), 1e-9);  // the plane passes through the point
  EXPECT_LT((near.plane.origin - point).norm(), 1.0);
  EXPECT_NEAR(whole.box_max[1] - whole.box_min[1], 79.0, 1.0);
  EXPECT_NEAR(near.box_max[1] - near.box_min[1], 23.0, 1.5);  // voxel centres within 12 mm
  EXPECT_NEAR(near.box_max[0] - near.box_min[0], 99.0, 1.0);
  EXPECT_LT(near.voxel_count, whole.voxel_count / 3);
  EXPECT_LT(std::abs((near.centroid - point).dot(near.axes.col(1))), 1.0);
  // A point nearer the region's back: the plane moves to its depth, not the centroid's.
  const RegionContext deeper = region_context(v, kMuscle, Eigen::Vector3d(70, 26, 60), -1, -1, 12.0);
  EXPECT_NEAR(deeper.plane.origin.y(), 26.0, 1e-9);
  EXPECT_THROW(region_context(v, kMuscle, point, -1, -1, -1.0), Error);
}

TEST(SurfaceNormals, PointOutOfASphereInWorldAxesAndVanishWhereTheMaskIsFlat) {
  // A bone sphere of radius 12 mm beside a muscle ball (not asked for), anisotropic voxels and a
  // flipped x axis: the normals are the world's, whatever the index axes.
  Volume v({48, 40, 30}, 0.0f);
  v.index_to_world = Eigen::Matrix4d::Identity();
  v.index_to_world(0, 0) = -1.0;
  v.index_to_world(2, 2) = 1.5;
  const Eigen::Vector3d c = (v.index_to_world * Eigen::Vector4d(20, 20, 15, 1)).head<3>();
  for (std::int64_t k = 0; k < 30; ++k)
    for (std::int64_t j = 0; j < 40; ++j)
      for (std::int64_t i = 0; i < 48; ++i) {
        const Eigen::Vector3d p = (v.index_to_world * Eigen::Vector4d(double(i), double(j), double(k), 1)).head<3>();
        if ((p - c).norm() <= 12.0) v.values[v.index(i, j, k)] = kBone;
        else if ((p - c - Eigen::Vector3d(-22, 0, 0)).norm() <= 4.0) v.values[v.index(i, j, k)] = kMuscle;
      }
  const auto n = surface_normals(v, {kBone}, 1);
  int surface = 0;
  double alignment = 0.0;  // of the normals with the sphere's radial direction, summed
  for (std::int64_t k = 1; k < 29; ++k)
    for (std::int64_t j = 1; j < 39; ++j)
      for (std::int64_t i = 1; i < 47; ++i) {
        const std::size_t at = v.index(i, j, k);
        const Eigen::Vector3d normal(n[0].values[at], n[1].values[at], n[2].values[at]);
        const Eigen::Vector3d p = (v.index_to_world * Eigen::Vector4d(double(i), double(j), double(k), 1)).head<3>();
        const double r = (p - c).norm();
        if (r < 8.0 || r > 16.5) {
          EXPECT_EQ(normal.norm(), 0.0) << "flat at r = " << r;  // deep inside, outside, the muscle ball
          continue;
        }
        if (std::abs(r - 12.0) > 1.0) continue;
        ++surface;
        EXPECT_NEAR(normal.norm(), 1.0, 1e-5);
        // Off by under 18 degrees at the voxel steps, and nearly radial on the whole.
        EXPECT_GT(normal.dot((p - c) / r), 0.95) << "at r = " << r;
        alignment += normal.dot((p - c) / r);
      }
  EXPECT_GT(surface, 500);
  EXPECT_GT(alignment / surface, 0.99);
  EXPECT_THROW(surface_normals(v, {kBone}, 17), Error);
}
