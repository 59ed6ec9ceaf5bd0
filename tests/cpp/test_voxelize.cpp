#include "muscle_fixture.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/voxelize_vdb.h>

#include <cmath>

using namespace sinew;

namespace {

// A bundle of one fiber through the given points.
FiberBundle polyline(const std::vector<Eigen::Vector3d>& pts, const std::vector<std::uint8_t>& tendon = {}) {
  FiberBundle b;
  b.name = "line";
  b.fiber_count = 1;
  b.stations = int(pts.size());
  b.points = pts;
  b.tendon = tendon.empty() ? std::vector<std::uint8_t>(pts.size(), 0) : tendon;
  return b;
}

double segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d d = b - a;
  const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (p - a - t * d).norm();
}

VoxelSpace cube(int n, double voxel = 1.0) {
  VoxelSpace s;
  s.dims = {n, n, n};
  s.index_to_world.topLeftCorner<3, 3>() *= voxel;
  return s;
}

}  // namespace

TEST(Voxelize, GaussianPeakOnTheLineFallsOffAndStopsAtTheRadius) {
  const double voxel = 0.5;  // distances are world (mm); the line width is in voxels
  const VoxelSpace space = cube(48, voxel);
  const Eigen::Vector3d a(4, 12, 12), b(20, 12, 12);  // through voxel centres (index 8..40, 24, 24)
  VoxelizeSettings st;
  st.line_width_voxels = 7;
  st.sigma_voxels = 1.5;
  const MuscleVolume mv = voxelize_fibers({polyline({a, b})}, space, st);
  const double R = 3.5 * voxel, s = 1.5 * voxel;
  for (int i = 8; i <= 40; ++i) EXPECT_FLOAT_EQ(mv.muscle(i, 24, 24), 1.0f);
  for (int dy = 0; dy <= 5; ++dy)
    for (int dz = 0; dz <= 5; ++dz) {
      const double d = voxel * std::hypot(dy, dz);
      const float expect = d < R ? float(std::exp(-d * d / (2 * s * s))) : 0.0f;
      EXPECT_NEAR(mv.muscle(24, 24 + dy, 24 + dz), expect, 1e-6) << dy << " " << dz;
    }
  // Every active voxel lies within the radius; every voxel well within it is active.
  const auto& grid = *mv.grids().muscle;
  std::uint64_t expected_active = 0;
  for (int k = 0; k < 48; ++k)
    for (int j = 0; j < 48; ++j)
      for (int i = 0; i < 48; ++i) expected_active += segment_distance(voxel * Eigen::Vector3d(i, j, k), a, b) < R;
  EXPECT_EQ(mv.active_voxels(), expected_active);
  for (auto it = grid.cbeginValueOn(); it; ++it) {
    const auto c = it.getCoord();
    EXPECT_LT(segment_distance(voxel * Eigen::Vector3d(c.x(), c.y(), c.z()), a, b), R);
  }
  EXPECT_EQ(mv.tendon_voxels(), 0u);
  EXPECT_GT(mv.memory_bytes(), 0u);
}

TEST(Voxelize, DirectionIsTheUnitTangentOfTheNearestSegment) {
  const std::vector<Eigen::Vector3d> pts = {{5, 5, 5}, {15, 9, 6}, {22, 20, 14}, {12, 28, 20}};
  const MuscleVolume mv = voxelize_fibers({polyline(pts)}, cube(36), {});
  const auto& grid = *mv.grids().fiber_direction;
  ASSERT_EQ(grid.activeVoxelCount(), mv.active_voxels());
  int checked = 0;
  for (auto it = grid.cbeginValueOn(); it; ++it) {
    const auto c = it.getCoord();
    const Eigen::Vector3d p(c.x(), c.y(), c.z());
    const Eigen::Vector3f d(it->x(), it->y(), it->z());
    EXPECT_NEAR(d.norm(), 1.0f, 1e-6f);
    int best = 0;
    for (int s = 1; s + 1 < int(pts.size()); ++s)
      if (segment_distance(p, pts[s], pts[s + 1]) < segment_distance(p, pts[best], pts[best + 1])) best = s;
    const Eigen::Vector3d seg = (pts[best + 1] - pts[best]).normalized();
    const double other = std::min({segment_distance(p, pts[(best + 1) % 3], pts[(best + 1) % 3 + 1]),
                                   segment_distance(p, pts[(best + 2) % 3], pts[(best + 2) % 3 + 1])});
    if (other - segment_distance(p, pts[best], pts[best + 1]) < 1e-3) continue;  // near a tie
    EXPECT_NEAR(d.cast<double>().dot(seg), 1.0, 1e-6);  // parallel to its segment, same sense
    ++checked;
  }
  EXPECT_GT(checked, 1000);
}

TEST(Voxelize, BentFibersGetTheDistanceToTheNearestSegmentEverywhere) {
  // Gentle and sharp bends, a reversal and a repeated vertex: every voxel's weight comes from
  // its distance to the whole polyline.
  const std::vector<Eigen::Vector3d> pts = {{4, 4, 4},    {12, 6, 5},  {20, 7, 5},   {26, 14, 9},
                                            {26, 14, 9},  {20, 22, 12}, {24, 30, 12}, {30, 30, 20},
                                            {22, 31, 21}};
  VoxelizeSettings st;
  st.sigma_voxels = 1.5;
  const MuscleVolume mv = voxelize_fibers({polyline(pts)}, cube(36), st);
  std::uint64_t inside = 0;
  for (int k = 0; k < 36; ++k)
    for (int j = 0; j < 36; ++j)
      for (int i = 0; i < 36; ++i) {
        const Eigen::Vector3d p(i, j, k);
        double d = 1e9;
        for (std::size_t s = 0; s + 1 < pts.size(); ++s)
          if (pts[s] != pts[s + 1]) d = std::min(d, segment_distance(p, pts[s], pts[s + 1]));
        if (d < 3.5 - 1e-4) {
          ++inside;
          ASSERT_NEAR(mv.muscle(i, j, k), std::exp(-d * d / (2 * 1.5 * 1.5)), 1e-5) << i << " " << j << " " << k;
        } else if (d > 3.5 + 1e-4) {
          ASSERT_EQ(mv.muscle(i, j, k), 0.0f) << i << " " << j << " " << k;
        }
      }
  EXPECT_NEAR(double(mv.active_voxels()), double(inside), 0.002 * inside);
}

TEST(Voxelize, TendonMaskOnlyAlongTendonSegments) {
  // Vertices 0..2 muscle, 2..4 tendon: segments 2-3 and 3-4 are tendon.
  const std::vector<Eigen::Vector3d> pts = {{4, 16, 16}, {10, 16, 16}, {16, 16, 16}, {22, 16, 16}, {28, 16, 16}};
  const MuscleVolume mv = voxelize_fibers({polyline(pts, {0, 0, 1, 1, 1})}, cube(32), {});
  const auto& tendon = *mv.grids().tendon;
  ASSERT_GT(tendon.activeVoxelCount(), 0u);
  for (auto it = tendon.cbeginValueOn(); it; ++it) {
    const auto c = it.getCoord();
    const Eigen::Vector3d p(c.x(), c.y(), c.z());
    EXPECT_LT(segment_distance(p, pts[2], pts[4]), 3.5);
    if (segment_distance(p, pts[0], pts[2]) > segment_distance(p, pts[2], pts[4])) {
      EXPECT_FLOAT_EQ(*it, mv.muscle(c.x(), c.y(), c.z()));  // same weight where tendon is nearest
    }
  }
  // Across the junction too, the tendon weight is that of the distance to the tendon part.
  const double s = 7.0 / 5.0;
  for (int k = 10; k < 23; ++k)
    for (int j = 10; j < 23; ++j)
      for (int i = 8; i < 24; ++i) {
        const double d = segment_distance(Eigen::Vector3d(i, j, k), pts[2], pts[4]);
        if (d < 3.5 - 1e-4) {
          ASSERT_NEAR(mv.tendon(i, j, k), std::exp(-d * d / (2 * s * s)), 1e-5);
        } else if (d > 3.5 + 1e-4) {
          ASSERT_EQ(mv.tendon(i, j, k), 0.0f);
        }
      }
  EXPECT_EQ(mv.tendon(6, 16, 16), 0.0f);
  EXPECT_FLOAT_EQ(mv.tendon(24, 16, 16), 1.0f);
  EXPECT_FLOAT_EQ(mv.muscle(6, 16, 16), 1.0f);  // muscle covers the whole fiber
}

TEST(Voxelize, SameGridsWithOneAndTwoThreads) {
  std::vector<FiberBundle> bundles;
  for (int m = 0; m < 3; ++m) {
    MuscleSpec spec = test::spindle(120, 40, Eigen::Vector3d(30 + 25 * m, 40, 10));
    spec.tendon = {TendonSettings::Mode::Both, 0.15, 0.0};
    bundles.push_back(build_fibers(spec, build_shape(spec)));
  }
  VoxelSpace space = cube(128, 1.0);
  VoxelizeSettings one, two;
  one.threads = 1;
  two.threads = 2;
  const MuscleVolume a = voxelize_fibers(bundles, space, one), b = voxelize_fibers(bundles, space, two);
  ASSERT_GT(a.active_voxels(), 10000u);
  EXPECT_EQ(a.active_voxels(), b.active_voxels());
  EXPECT_EQ(a.tendon_voxels(), b.tendon_voxels());
  EXPECT_GT(a.tendon_voxels(), 0u);
  auto ba = b.grids().muscle->getConstAccessor();
  for (auto it = a.grids().muscle->cbeginValueOn(); it; ++it) {
    ASSERT_TRUE(ba.isValueOn(it.getCoord()));
    ASSERT_EQ(*it, ba.getValue(it.getCoord()));  // bit for bit
  }
  auto bd = b.grids().fiber_direction->getConstAccessor();
  for (auto it = a.grids().fiber_direction->cbeginValueOn(); it; ++it) ASSERT_EQ(*it, bd.getValue(it.getCoord()));
  auto bt = b.grids().tendon->getConstAccessor();
  for (auto it = a.grids().tendon->cbeginValueOn(); it; ++it) ASSERT_EQ(*it, bt.getValue(it.getCoord()));
}

TEST(Voxelize, UpsampledSpaceTilesTheCtVoxels) {
  Volume ct({10, 8, 6});
  ct.index_to_world << 0.8, 0, 0, 121, 0, 0.8, 0, 198, 0, 0, 1.5, 150, 0, 0, 0, 1;
  const VoxelSpace s = upsampled_space(ct, 2);
  EXPECT_EQ(s.dims, (std::array<std::int64_t, 3>{20, 16, 12}));
  // Fine voxels 0 and 1 straddle coarse voxel 0's centre.
  const Eigen::Vector4d f0 = s.index_to_world * Eigen::Vector4d(0, 0, 0, 1);
  const Eigen::Vector4d f1 = s.index_to_world * Eigen::Vector4d(1, 1, 1, 1);
  const Eigen::Vector4d c0 = ct.index_to_world * Eigen::Vector4d(0, 0, 0, 1);
  EXPECT_LT((0.5 * (f0 + f1) - c0).norm(), 1e-12);
  EXPECT_NEAR(f1.x() - f0.x(), 0.4, 1e-12);
  EXPECT_NEAR(f1.z() - f0.z(), 0.75, 1e-12);
  EXPECT_THROW(upsampled_space(ct, 0), Error);
}

TEST(Voxelize, WrittenVdbReadsBackWithOpenVdb) {
  const auto dir = test::scratch_dir();
  Volume ct({40, 40, 64}, -1000.0f);
  ct.index_to_world << 2, 0, 0, -20, 0, 2, 0, -20, 0, 0, 2, -10, 0, 0, 0, 1;
  ct.source = "synthetic.nhdr";
  for (std::int64_t k = 0; k < 64; ++k)
    for (std::int64_t j = 0; j < 40; ++j) ct.values[ct.index(35, j, k)] = 750.0f;  // a bone wall
  Volume labels({40, 40, 64}, 0.0f);
  labels.index_to_world = ct.index_to_world;
  labels.values[labels.index(3, 4, 5)] = 2.0f;
  MuscleSpec spec = test::spindle(60, 20, Eigen::Vector3d(10, 20, 0));
  const FiberBundle fb = build_fibers(spec, build_shape(spec));
  const VoxelSpace space = upsampled_space(ct, 2);
  const MuscleVolume mv = voxelize_fibers({fb}, space, {});
  MuscleVdbExtras ex;
  ex.ct = &ct;
  ex.labels = &labels;
  ex.region_names = {{1, "skin"}, {2, "muscle"}};
  ex.muscle_names = {"spindle"};
  ex.density_window = {-1000.0f, 1000.0f};
  ex.source = "synthetic.nhdr";
  write_muscle_vdb(dir + "/muscles.vdb", mv, ex, {{"session", "unit-test"}});

  openvdb::initialize();
  openvdb::io::File f(dir + "/muscles.vdb");
  f.open();
  const auto meta = f.getMetadata();
  EXPECT_EQ(meta->metaValue<std::string>("generator"), "sinew");
  EXPECT_EQ(meta->metaValue<std::string>("version"), SINEW_VERSION);
  EXPECT_EQ(meta->metaValue<std::string>("source_ct"), "synthetic.nhdr");
  EXPECT_EQ(meta->metaValue<std::string>("regions"), "1:skin,2:muscle");
  EXPECT_EQ(meta->metaValue<std::string>("muscles"), "spindle");
  EXPECT_EQ(meta->metaValue<std::string>("voxel_size"), "1 1 1");
  EXPECT_EQ(meta->metaValue<std::string>("session"), "unit-test");
  auto muscle = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("muscle"));
  auto tendon = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("tendon"));
  auto direction = openvdb::gridPtrCast<openvdb::Vec3SGrid>(f.readGrid("fiber_direction"));
  auto label = openvdb::gridPtrCast<openvdb::Int32Grid>(f.readGrid("label"));
  auto ctg = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("ct"));
  auto density = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("density"));
  ASSERT_TRUE(muscle && tendon && direction && label && ctg && density);
  f.close();
  EXPECT_EQ(muscle->getGridClass(), openvdb::GRID_FOG_VOLUME);
  EXPECT_EQ(density->getGridClass(), openvdb::GRID_FOG_VOLUME);
  EXPECT_EQ(direction->getVectorType(), openvdb::VEC_CONTRAVARIANT_RELATIVE);
  EXPECT_TRUE(direction->getMetadata<openvdb::StringMetadata>(openvdb::GridBase::META_GRID_CLASS));
  EXPECT_TRUE(direction->isInWorldSpace());
  EXPECT_EQ(muscle->activeVoxelCount(), mv.active_voxels());
  EXPECT_EQ(tendon->activeVoxelCount(), mv.tendon_voxels());
  EXPECT_GT(mv.tendon_voxels(), 0u);  // the default rear tendon
  for (auto it = muscle->cbeginValueOn(); it; ++it) {
    const auto c = it.getCoord();
    ASSERT_EQ(*it, mv.muscle(c.x(), c.y(), c.z()));
    ASSERT_GE(*it, 0.0f);
    ASSERT_LE(*it, 1.0f);
  }
  // Grid transforms place fine and coarse voxels in the same world.
  const auto w = muscle->indexToWorld(openvdb::Vec3d(0.5, 0.5, 0.5));
  EXPECT_NEAR(w.x(), -20.0, 1e-9);  // fine (1,1,1) and (0,0,0) straddle coarse (0,0,0)
  EXPECT_NEAR(w.z(), -10.0, 1e-9);
  const auto wc = ctg->indexToWorld(openvdb::Vec3d(35, 0, 0));
  EXPECT_NEAR(wc.x(), 50.0, 1e-9);
  EXPECT_EQ(ctg->tree().getValue(openvdb::Coord(35, 3, 3)), 750.0f);
  EXPECT_EQ(label->tree().getValue(openvdb::Coord(3, 4, 5)), 2);
  // Density: the CT window away from the muscle, the muscle where it is.
  EXPECT_FLOAT_EQ(density->tree().getValue(openvdb::Coord(35, 3, 3)), 0.875f);
  EXPECT_FALSE(density->tree().isValueOn(openvdb::Coord(2, 2, 2)));  // air (-1000) maps to 0
  const openvdb::Vec3d axis_mid = ctg->worldToIndex(openvdb::Vec3d(10, 20, 25));  // on the medial axis
  const openvdb::Coord ca(int(std::lround(axis_mid.x())), int(std::lround(axis_mid.y())), int(std::lround(axis_mid.z())));
  EXPECT_GT(density->tree().getValue(ca), 0.5f);
  EXPECT_GT(ctg->tree().getValue(ca), -1001.0f);

  // In metres every grid's transform, and the voxel size, are scaled; the values are not.
  ex.world_scale = 0.001;
  write_muscle_vdb(dir + "/muscles_m.vdb", mv, ex);
  openvdb::io::File fm(dir + "/muscles_m.vdb");
  fm.open();
  EXPECT_EQ(fm.getMetadata()->metaValue<std::string>("voxel_size"), "0.001 0.001 0.001");
  for (const char* name : {"muscle", "fiber_direction", "label", "ct", "density"}) {
    const auto w_m = fm.readGrid(name)->indexToWorld(openvdb::Vec3d(35, 0, 0));
    const auto w_mm = (std::string(name) == "muscle" || std::string(name) == "fiber_direction" ? muscle : ctg)
                          ->indexToWorld(openvdb::Vec3d(35, 0, 0));
    EXPECT_NEAR(w_m.x(), w_mm.x() * 0.001, 1e-12) << name;
  }
  fm.close();
}

TEST(Voxelize, BadSettingsAreErrors) {
  const FiberBundle b = polyline({{1, 1, 1}, {5, 5, 5}});
  VoxelizeSettings st;
  st.line_width_voxels = 0;
  EXPECT_THROW(voxelize_fibers({b}, cube(8), st), Error);
  st = {};
  st.threads = -1;
  EXPECT_THROW(voxelize_fibers({b}, cube(8), st), Error);
  FiberBundle broken = b;
  broken.tendon.clear();
  EXPECT_THROW(voxelize_fibers({broken}, cube(8), {}), Error);
  // Fibers outside the index space leave it empty rather than failing.
  const FiberBundle far = polyline({{100, 100, 100}, {120, 100, 100}});
  EXPECT_EQ(voxelize_fibers({far}, cube(8), {}).active_voxels(), 0u);
}

TEST(Voxelize, DistancesAreWorldDistancesUnderAnAnisotropicRotatedAffine) {
  VoxelSpace space;
  space.dims = {40, 40, 24};
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  space.index_to_world.topLeftCorner<3, 3>() = R * Eigen::Vector3d(0.5, 0.5, 1.25).asDiagonal();
  space.index_to_world.block<3, 1>(0, 3) = Eigen::Vector3d(100, -20, 7);
  auto world = [&](double i, double j, double k) {
    return Eigen::Vector3d((space.index_to_world * Eigen::Vector4d(i, j, k, 1)).head<3>());
  };
  const Eigen::Vector3d a = world(8, 10, 6), b = world(30, 28, 17);
  VoxelizeSettings st;
  st.line_width_voxels = 6;  // radius 3 voxels of the smallest edge: 1.5 mm
  const MuscleVolume mv = voxelize_fibers({polyline({a, b})}, space, st);
  const double radius = 1.5, s = 6.0 / 5.0 * 0.5;
  std::uint64_t inside = 0;
  for (int k = 0; k < 24; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i) {
        const double d = segment_distance(world(i, j, k), a, b);
        if (d < radius - 1e-4) {
          ++inside;
          ASSERT_NEAR(mv.muscle(i, j, k), std::exp(-d * d / (2 * s * s)), 1e-5);
        } else if (d > radius + 1e-4) {
          ASSERT_EQ(mv.muscle(i, j, k), 0.0f);
        }
      }
  EXPECT_GT(inside, 300u);
  EXPECT_NEAR(double(mv.active_voxels()), double(inside), 0.01 * inside);
}
