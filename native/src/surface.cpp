// Muscle surfaces through OpenVDB's volume-to-mesh (see sinew/surface.h).
#include <sinew/error.h>
#include <sinew/surface.h>
#include <sinew/voxelize_vdb.h>

#include <openvdb/tools/VolumeToMesh.h>

#include <cmath>

namespace sinew {

double surface_isovalue(const VoxelizeSettings& v, const SurfaceSettings& s) {
  const double half = 0.5 * v.line_width_voxels;
  if (!(s.inset_voxels >= 0.0) || !(s.inset_voxels < half))
    throw Error("surface inset must be 0 or more voxels and less than half the line width (" +
                std::to_string(half) + "), got " + std::to_string(s.inset_voxels));
  const double d = half - s.inset_voxels, sigma = line_sigma_voxels(v);
  return std::exp(-d * d / (2.0 * sigma * sigma));
}

double surface_offset(const VoxelSpace& space, const VoxelizeSettings& v, const SurfaceSettings& s) {
  surface_isovalue(v, s);  // checks the inset
  return (0.5 * v.line_width_voxels - s.inset_voxels) * space.index_to_world.topLeftCorner<3, 3>().colwise().norm().minCoeff();
}

TriangleMesh muscle_surface(const MuscleVolume& volume, MuscleGrid which, const VoxelizeSettings& v,
                            const SurfaceSettings& s) {
  const double iso = surface_isovalue(v, s);
  const openvdb::FloatGrid& grid = which == MuscleGrid::Tendon ? *volume.grids().tendon : *volume.grids().muscle;
  TriangleMesh mesh;
  if (grid.activeVoxelCount() == 0) return mesh;
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
  // Adaptivity 0: every voxel the surface crosses keeps its own vertices (no merging that
  // could pinch the thin tendons); the points come in world space.
  openvdb::tools::volumeToMesh(grid, points, triangles, quads, iso, 0.0, true);
  mesh.vertices.reserve(points.size());
  for (const auto& p : points) mesh.vertices.emplace_back(p.x(), p.y(), p.z());
  mesh.triangles.reserve(triangles.size() + 2 * quads.size());
  // OpenVDB orients polygons for level sets, whose inside lies below the isovalue; a fog
  // volume's inside lies above it, so each polygon is reversed to face outwards.
  auto add = [&](unsigned a, unsigned b, unsigned c) {
    mesh.triangles.push_back({std::int32_t(c), std::int32_t(b), std::int32_t(a)});
  };
  for (const auto& t : triangles) add(t[0], t[1], t[2]);
  for (const auto& q : quads) {
    add(q[0], q[1], q[2]);
    add(q[0], q[2], q[3]);
  }
  return mesh;
}

}  // namespace sinew
