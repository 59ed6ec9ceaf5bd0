#pragma once
// OpenVDB helpers shared by the VDB writers (vdb_io.cpp, voxelize.cpp); not public API.
#include <sinew/io.h>

#include <openvdb/openvdb.h>

#include <string>

namespace sinew::detail {

void init_openvdb();
// Our affines act on column vectors; OpenVDB's matrices act on row vectors. world_scale
// multiplies the world coordinates (0.001: millimetres to metres).
openvdb::math::Transform::Ptr to_transform(const Eigen::Matrix4d& index_to_world, double world_scale = 1.0);
// A float grid (Int32 for GridKind::Label) from a dense volume, its class set by its kind;
// voxels equal to the background stay inactive.
openvdb::GridBase::Ptr dense_to_grid(const VdbGrid& g, double world_scale = 1.0);
// Writes the grids and metadata to `path` atomically (Blosc, active-mask compression): every
// write is checked, the temp file is flushed to disk before it replaces `path`, and a failed
// write (disk full) leaves the old file as it was.
void write_grids(const std::string& path, const openvdb::GridPtrVec& grids, const openvdb::MetaMap& meta);
// The same, straight into `file` (not atomic); errors name `blame`. For tests of failing disks.
void write_grids_to(const std::string& file, const std::string& blame, const openvdb::GridPtrVec& grids,
                    const openvdb::MetaMap& meta);

}  // namespace sinew::detail
