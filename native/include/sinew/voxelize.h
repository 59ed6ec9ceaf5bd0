#pragma once
// Muscle volume (paper section 5.4): Gaussian-weighted line voxelization of fiber bundles into
// sparse OpenVDB grids, built in parallel with TBB. OpenVDB stays out of this header (its
// headers are slow to compile); code that needs the grids includes sinew/voxelize_vdb.h.
#include <sinew/muscle.h>
#include <sinew/volume.h>

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace sinew {

// The index space the fibers are voxelized into.
struct VoxelSpace {
  std::array<std::int64_t, 3> dims{0, 0, 0};
  Eigen::Matrix4d index_to_world = Eigen::Matrix4d::Identity();
};

// The CT's index space refined `factor` times per axis, voxel centres placed so that the
// fine voxels tile the coarse ones exactly (the paper voxelized at 512^3).
VoxelSpace upsampled_space(const Volume& ct, int factor);

struct VoxelizeSettings {
  double line_width_voxels = 7.0;  // the paper's line width; voxels within half of it are active
  double sigma_voxels = 0.0;       // Gaussian s; 0 means line_width / 5
  int threads = 0;                 // 0: as many as TBB offers
  int upsample = 1;                // the caller's upsampled_space factor (fine voxels per CT voxel edge)
};

// The Gaussian s in voxels: sigma_voxels, or line_width / 5 when that is 0.
double line_sigma_voxels(const VoxelizeSettings& settings);

// muscle = exp(-d^2 / (2 s^2)) with d the distance to the nearest fiber segment, so the peak is
// 1 on each fiber and the value is the same whatever the order segments are visited in (the
// result does not depend on the thread count). fiber_direction is the world unit tangent of
// that nearest segment (ties go to the earlier segment), tagged as a contravariant (tangent)
// vector in world space for OpenVDB's tools and Houdini; tendon is the same weight over the
// tendon segments only (a segment is tendon when both its vertices are). fiber_tone (0..1,
// on the muscle grid's voxels) is the nearest fiber's own tone, varied smoothly along it: a
// renderer shades neighbouring fibers apart with it, so the bundle reads as fibers where the
// lines overlap into one density.
class MuscleVolume {
 public:
  struct Grids;  // the OpenVDB grids: sinew/voxelize_vdb.h
  MuscleVolume(VoxelSpace space, std::shared_ptr<const Grids> grids);

  const VoxelSpace& space() const { return space_; }
  std::uint64_t active_voxels() const;  // of the muscle grid
  std::uint64_t tendon_voxels() const;
  std::uint64_t memory_bytes() const;   // of all its grids
  float muscle(std::int64_t i, std::int64_t j, std::int64_t k) const;
  float tendon(std::int64_t i, std::int64_t j, std::int64_t k) const;
  Eigen::Vector3f direction(std::int64_t i, std::int64_t j, std::int64_t k) const;
  const Grids& grids() const { return *grids_; }

 private:
  VoxelSpace space_;
  std::shared_ptr<const Grids> grids_;
};

// Throws Error for bad settings or fibers with non-finite points; segments outside the space
// are clipped away.
MuscleVolume voxelize_fibers(const std::vector<FiberBundle>& bundles, const VoxelSpace& space,
                             const VoxelizeSettings& settings = {});

struct MuscleVdbExtras {
  const Volume* ct = nullptr;      // carried over as `ct`; with it comes `density`
  const Volume* labels = nullptr;  // carried over as `label`
  std::array<float, 2> density_window{0.0f, 1500.0f};  // CT values mapped to density 0..1
  std::map<int, std::string> region_names;
  std::vector<std::string> muscle_names;
  std::string source;        // the CT as a reader of the file finds it (relative to it, or a file name)
  double world_scale = 1.0;  // multiplies every grid's world coordinates (0.001: mm to metres)
};

// Writes grids muscle, tendon (fog volumes), fiber_direction (vec3f), fiber_tone, and where given label
// (Int32 ids), ct and density (CT window mapped to 0..1, replaced by the muscle value where the
// muscle grid is non-zero, at the CT's resolution; a fog volume), atomically. Metadata:
// generator, version, source_ct (extras.source), regions, muscles, voxel size (in the scaled
// world units), plus `metadata`.
void write_muscle_vdb(const std::string& path, const MuscleVolume& muscles, const MuscleVdbExtras& extras,
                      const std::map<std::string, std::string>& metadata = {});

}  // namespace sinew
