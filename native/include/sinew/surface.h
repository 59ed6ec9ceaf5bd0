#pragma once
// Muscle surfaces: a closed, manifold triangle mesh of a muscle volume's muscle or tendon grid
// (OpenVDB's volume-to-mesh), for tools that take meshes rather than volumes (OBJ, PLY).
// OpenVDB stays out of this header.
#include <sinew/voxelize.h>

#include <array>
#include <cstdint>
#include <vector>

namespace sinew {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;                 // world, the grid's space (mm for CT)
  std::vector<std::array<std::int32_t, 3>> triangles;   // counter-clockwise seen from outside
};

struct SurfaceSettings {
  // The surface lies this far (voxels) inside the edge of the fiber lines (half the line width
  // from the nearest fiber): there the Gaussian weight is still sampled on both sides of every
  // edge the surface crosses, so it is smooth rather than the staircase of the active voxels,
  // and its bounding box is within a voxel of the grid's.
  double inset_voxels = 1.0;
};

enum class MuscleGrid { Muscle, Tendon };

// The isovalue: the voxelization's weight exp(-d^2 / (2 s^2)) at d = line_width / 2 - inset
// voxels from the nearest fiber. Throws Error when the inset is negative or not below half
// the line width.
double surface_isovalue(const VoxelizeSettings& voxelize, const SurfaceSettings& surface = {});

// How far (world units) the surface lies outside the fibers it wraps: half the line width less
// the inset, in the smallest voxel of `space` (the voxelization's). Fibers kept this far inside
// their cross-sections (MuscleSpec::surface_offset) put the muscle's surface on the boundary.
double surface_offset(const VoxelSpace& space, const VoxelizeSettings& voxelize, const SurfaceSettings& surface = {});

// The surface of one grid of `volume` (voxelized with `voxelize`), quads split into triangles,
// oriented outwards. Empty when the grid is (a muscle without tendon). One bundle per volume
// gives one muscle's surface.
TriangleMesh muscle_surface(const MuscleVolume& volume, MuscleGrid grid, const VoxelizeSettings& voxelize,
                            const SurfaceSettings& surface = {});

}  // namespace sinew
