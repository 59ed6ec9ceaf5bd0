// OpenVDB reading and writing. OpenVDB headers dominate compile time, so only this file and
// voxelize.cpp include them.
#include "io_detail.h"
#include "vdb_check.h"
#include "vdb_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>
#include <sinew/memory.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#include <Eigen/LU>
#include <tbb/parallel_for.h>

#include <cmath>
#include <mutex>
#include <vector>

namespace sinew {

namespace detail {

void init_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

openvdb::math::Transform::Ptr to_transform(const Eigen::Matrix4d& A, double world_scale) {
  openvdb::math::Mat4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = A(c, r) * (c < 3 ? world_scale : 1.0);
  return openvdb::math::Transform::createLinearTransform(m);
}

openvdb::GridBase::Ptr dense_to_grid(const VdbGrid& g, double world_scale) {
  const Volume& v = *g.volume;
  if (v.values.size() != v.voxel_count())
    throw Error("write_vdb: grid '" + g.name + "' has values that disagree with its dims");
  const openvdb::CoordBBox box(openvdb::Coord(0, 0, 0),
                               openvdb::Coord(int(v.dims[0] - 1), int(v.dims[1] - 1), int(v.dims[2] - 1)));
  openvdb::GridBase::Ptr out;
  if (g.kind == GridKind::Label) {
    // Region ids as integers; a volume holds them as floats, so they are rounded.
    std::vector<std::int32_t> ids(v.values.size());
    std::transform(v.values.begin(), v.values.end(), ids.begin(),
                   [](float x) { return static_cast<std::int32_t>(std::lround(x)); });
    auto grid = openvdb::Int32Grid::create(static_cast<std::int32_t>(std::lround(g.background)));
    openvdb::tools::Dense<const std::int32_t, openvdb::tools::LayoutXYZ> dense(box, ids.data());
    openvdb::tools::copyFromDense(dense, grid->tree(), 0);
    grid->pruneGrid();
    out = grid;
  } else {
    auto grid = openvdb::FloatGrid::create(g.background);
    const float* values = v.values.data();
    std::vector<float> mask;
    if (g.kind == GridKind::Mask) {
      if (g.background != 0.0f) throw Error("write_vdb: the mask grid '" + g.name + "' needs background 0");
      // A renderer interpolates this grid, never the ids: no boundary blends two regions' ids.
      mask.resize(v.values.size());
      const float id = float(g.region);
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mask.size(), std::size_t(1) << 16), [&](const auto& r) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) mask[i] = std::abs(v.values[i] - id) < 0.5f ? 1.0f : 0.0f;
      });
      values = mask.data();
    }
    // OpenVDB's LayoutXYZ is x fastest, like our values.
    openvdb::tools::Dense<const float, openvdb::tools::LayoutXYZ> dense(box, values);
    // Voxels equal to the background stay inactive (tolerance 0).
    openvdb::tools::copyFromDense(dense, grid->tree(), 0.0f);
    grid->pruneGrid();
    out = grid;
  }
  out->setTransform(to_transform(v.index_to_world, world_scale));
  out->setName(g.name);
  out->setGridClass(g.kind == GridKind::Fog || g.kind == GridKind::Mask ? openvdb::GRID_FOG_VOLUME
                                                                        : openvdb::GRID_UNKNOWN);
  return out;
}

namespace {

// io::File::write streams into its own std::ofstream and never looks at it again: on a full
// disk it "succeeds" with a truncated file. Archive's own write takes any seekable stream, so
// the grids go through a CheckedFileBuf, which notices every failed write.
class CheckedArchive : public openvdb::io::Archive {
 public:
  void write_to(std::ostream& os, const openvdb::GridPtrVec& grids, const openvdb::MetaMap& meta) const {
    openvdb::io::Archive::write(os, grids, /*seekable=*/true, meta);
  }
};

}  // namespace

void write_grids_to(const std::string& file, const std::string& blame, const openvdb::GridPtrVec& grids,
                    const openvdb::MetaMap& meta) {
  CheckedFileBuf buf(file, blame);
  std::ostream os(&buf);
  try {
    CheckedArchive archive;
    archive.setCompression(openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
    archive.write_to(os, grids, meta);
    os.flush();
  } catch (const openvdb::Exception& e) {
    throw FileError(blame, std::string("VDB write failed: ") + e.what());
  }
  // A failed write leaves the stream bad and the reason in the buffer; close() reports it.
  if (!os && !buf.error()) throw FileError(blame, "VDB write failed (the output stream went bad)");
  buf.close();
}

void write_grids(const std::string& path, const openvdb::GridPtrVec& grids, const openvdb::MetaMap& meta) {
  write_atomically(path, [&](const std::string& tmp) { write_grids_to(tmp, path, grids, meta); });
}

}  // namespace detail

using detail::init_openvdb;

void write_vdb(const std::string& path, const std::vector<VdbGrid>& grids,
               const std::map<std::string, std::string>& metadata, double world_scale) {
  init_openvdb();
  if (grids.empty()) throw Error("write_vdb: no grids to write to " + path);
  if (!(world_scale > 0.0) || !std::isfinite(world_scale))
    throw Error("write_vdb: the world scale must be positive, got " + std::to_string(world_scale));
  openvdb::GridPtrVec out;
  for (const auto& g : grids) out.push_back(detail::dense_to_grid(g, world_scale));
  openvdb::MetaMap meta;
  for (const auto& [k, val] : metadata) meta.insertMeta(k, openvdb::StringMetadata(val));
  detail::write_grids(path, out, meta);
}

namespace {

Volume read_vdb_checked(const std::string& path, const std::string& grid_name) {
  init_openvdb();
  detail::file_size(path);  // clear "file not found" before OpenVDB's own wording
  // The file's structure first: OpenVDB trusts every length in it (see vdb_check.h).
  const detail::VdbFileEntries entries = detail::check_vdb_file(path);
  using openvdb::io::GridDescriptor;
  auto check_grid = [&](const detail::VdbGridEntry& g) {
    const std::uint64_t tree = detail::check_vdb_scalar_grid(path, entries, g);
    check_allocation(static_cast<std::size_t>(tree),
                     "the grid '" + GridDescriptor::nameAsString(g.unique_name) + "'", path);
    return tree;
  };
  openvdb::GridBase::Ptr base;
  std::uint64_t tree_bytes = 0;
  try {
    openvdb::io::File file(path);
    file.open(/*delayLoad=*/false);
    if (grid_name.empty()) {
      for (auto it = file.beginName(); it != file.endName(); ++it) {
        const detail::VdbGridEntry* g = detail::find_vdb_grid(entries, it.gridName());
        if (!g || g->type != "Tree_float_5_4_3") continue;  // only float grids are read
        tree_bytes = check_grid(*g);
        base = file.readGrid(it.gridName());
        break;
      }
      if (!base) throw FileError(path, "holds no float grid");
    } else {
      const detail::VdbGridEntry* g = detail::find_vdb_grid(entries, grid_name);
      if (!g || !file.hasGrid(grid_name)) throw FileError(path, "has no grid named '" + grid_name + "'");
      if (g->type != "Tree_float_5_4_3" && g->type != "Tree_int32_5_4_3")
        throw FileError(path, "grid '" + grid_name + "' is neither a float nor an Int32 grid (it is a " +
                                  g->type + ")");
      tree_bytes = check_grid(*g);
      base = file.readGrid(grid_name);
    }
    file.close();
  } catch (const openvdb::Exception& e) {
    throw FileError(path, std::string("not a readable VDB file: ") + e.what());
  }
  auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  if (auto ids = openvdb::gridPtrCast<openvdb::Int32Grid>(base)) {  // a label grid: ids as floats
    grid = openvdb::FloatGrid::create(std::make_shared<openvdb::FloatTree>(ids->tree()));
    grid->setTransform(ids->transform().copy());
    grid->insertMeta(*ids);
  }
  if (!grid) throw FileError(path, "grid '" + base->getName() + "' is not a float grid");
  const auto map = grid->transform().baseMap();
  if (!map->isLinear()) throw FileError(path, "grid '" + base->getName() + "' has a non-linear transform");
  openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
  if (box.empty()) throw FileError(path, "grid '" + base->getName() + "' has no active voxels");
  Volume vol;
  const auto dim = box.dim();
  vol.dims = {dim.x(), dim.y(), dim.z()};
  check_dims(path, vol.dims);
  // The dense copy while the tree is still held.
  detail::check_volume_memory(path, vol.dims, static_cast<std::int64_t>(tree_bytes));
  const openvdb::math::Mat4d m = map->getAffineMap()->getMat4();
  Eigen::Matrix4d A;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) A(r, c) = m(c, r);
  // Index (0,0,0) of the volume is the bounding box's min corner.
  const Eigen::Vector4d shift(box.min().x(), box.min().y(), box.min().z(), 1.0);
  A.col(3) = A * shift;
  const double det = A.block<3, 3>(0, 0).determinant();
  if (!A.allFinite() || !std::isfinite(det) || std::abs(det) < 1e-12)
    throw FileError(path, "grid '" + base->getName() + "' has a degenerate or non-finite transform");
  vol.values.assign(vol.voxel_count(), grid->background());
  openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, vol.values.data());
  openvdb::tools::copyToDense(*grid, dense);
  vol.index_to_world = A;
  vol.original_type = ValueType::Float32;
  vol.source = path;
  if (auto u = grid->getMetadata<openvdb::StringMetadata>("units")) vol.units = u->value();
  return vol;
}

}  // namespace

Volume read_vdb(const std::string& path, const std::string& grid_name) {
  // std::ios_base::failure, boost's and TBB's exceptions become FileErrors (guard_reader).
  return detail::guard_reader(path, [&] { return read_vdb_checked(path, grid_name); }, "not a readable VDB file");
}

}  // namespace sinew
