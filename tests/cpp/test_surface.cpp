// Muscle surfaces (surface.h): closed, consistently oriented outwards, at the grid's extent.
#include "muscle_fixture.h"

#include <sinew/error.h>
#include <sinew/surface.h>
#include <sinew/voxelize_vdb.h>

#include <gtest/gtest.h>

#include <map>
#include <utility>

using namespace sinew;

namespace {

// The spindle in a 1 mm space around it.
MuscleVolume spindle_volume(const VoxelizeSettings& st) {
  const MuscleSpec spec = test::spindle(120, 40);
  const FiberBundle fb = build_fibers(spec, build_shape(spec));
  VoxelSpace space;
  space.dims = {48, 48, 112};
  space.index_to_world(0, 3) = -24, space.index_to_world(1, 3) = -24, space.index_to_world(2, 3) = -6;
  return voxelize_fibers({fb}, space, st);
}

}  // namespace

TEST(Surface, ClosedOutwardAndWithinAVoxelOfTheGrid) {
  const VoxelizeSettings st;
  const MuscleVolume mv = spindle_volume(st);
  for (MuscleGrid which : {MuscleGrid::Muscle, MuscleGrid::Tendon}) {
    const TriangleMesh mesh = muscle_surface(mv, which, st);
    ASSERT_GT(mesh.triangles.size(), 100u);
    // Every directed edge once, and its reverse too: closed and consistently oriented.
    std::map<std::pair<int, int>, int> edges;
    for (const auto& t : mesh.triangles)
      for (int k = 0; k < 3; ++k) ++edges[{t[k], t[(k + 1) % 3]}];
    for (const auto& [e, n] : edges) {
      ASSERT_EQ(n, 1);
      ASSERT_EQ(edges.count({e.second, e.first}), 1u);
    }
    double volume = 0;  // divergence theorem: positive when the faces point outwards
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
    for (const auto& t : mesh.triangles)
      volume += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]])) / 6.0;
    for (const auto& v : mesh.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
    EXPECT_GT(volume, 0.0);
    const auto& grid = which == MuscleGrid::Muscle ? *mv.grids().muscle : *mv.grids().tendon;
    const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
    const openvdb::Vec3d glo = grid.indexToWorld(box.min()), ghi = grid.indexToWorld(box.max());
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(lo[a], glo[a], 1.0) << a;  // 1 mm voxels
      EXPECT_NEAR(hi[a], ghi[a], 1.0) << a;
    }
  }
}

TEST(Surface, IsovalueFromTheLineAndBadInsets) {
  VoxelizeSettings st;  // width 7, s = 1.4 voxels
  EXPECT_NEAR(surface_isovalue(st), std::exp(-2.5 * 2.5 / (2 * 1.4 * 1.4)), 1e-12);
  EXPECT_THROW(surface_isovalue(st, {3.5}), Error);
  EXPECT_THROW(surface_isovalue(st, {-1.0}), Error);
  st.sigma_voxels = 2.0;
  EXPECT_NEAR(surface_isovalue(st, {0.5}), std::exp(-9.0 / 8.0), 1e-12);
  // A volume without a tendon gives an empty tendon surface.
  const MuscleVolume empty = voxelize_fibers({}, {{8, 8, 8}, Eigen::Matrix4d::Identity()}, {});
  EXPECT_TRUE(muscle_surface(empty, MuscleGrid::Tendon, {}).triangles.empty());
}
