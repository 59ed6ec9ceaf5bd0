#pragma once
// The OpenVDB grids behind a MuscleVolume, for code that includes OpenVDB anyway.
#include <sinew/voxelize.h>

#include <openvdb/openvdb.h>

namespace sinew {

struct MuscleVolume::Grids {
  openvdb::FloatGrid::Ptr muscle, tendon;
  openvdb::Vec3SGrid::Ptr fiber_direction;
  openvdb::FloatGrid::Ptr fiber_tone;
};

}  // namespace sinew
