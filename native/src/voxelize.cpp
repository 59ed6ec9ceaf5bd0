// Gaussian-weighted line voxelization of fiber bundles into OpenVDB grids (paper section 5.4).
//
// Segments are binned into bricks of 32^3 voxels; bricks are filled in parallel, each from its
// own segment list, into dense scratch buffers that become VDB leaves. Each voxel keeps the
// nearest segment (a minimum, ties to the lower segment id), so the grids are exactly the
// same whatever the thread count and the order bricks or segments are visited in.
#include "vdb_detail.h"

#include <sinew/error.h>
#include <sinew/voxelize_vdb.h>

#include <Eigen/LU>
#include <openvdb/tools/Interpolation.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

namespace sinew {

namespace {

constexpr int kBrickLog2 = 5;
constexpr int kBrick = 1 << kBrickLog2;                   // 32 voxels = 4 VDB leaves per axis
constexpr int kLeaf = openvdb::FloatTree::LeafNodeType::DIM;  // 8

struct Segment {
  Eigen::Vector3d p0, d;  // world start and start-to-end vector
  double inv_len2;
  openvdb::Vec3s unit;  // world unit tangent
  std::array<int, 3> lo, hi;  // index-space box of the voxels it can reach, clipped
  std::uint32_t id;
  bool tendon;
};

struct Scratch {
  std::vector<float> d2, tendon_d2;
  std::vector<std::uint32_t> seg;
};

}  // namespace

VoxelSpace upsampled_space(const Volume& ct, int factor) {
  if (factor < 1 || factor > 16) throw Error("upsampling factor must be 1..16, got " + std::to_string(factor));
  VoxelSpace s;
  for (int a = 0; a < 3; ++a) s.dims[a] = ct.dims[a] * factor;
  // Fine index I sits at coarse index (I + 0.5) / f - 0.5.
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() *= 1.0 / factor;
  T.block<3, 1>(0, 3).setConstant(0.5 / factor - 0.5);
  s.index_to_world = ct.index_to_world * T;
  return s;
}

MuscleVolume::MuscleVolume(VoxelSpace space, std::shared_ptr<const Grids> grids)
    : space_(std::move(space)), grids_(std::move(grids)) {}

std::uint64_t MuscleVolume::active_voxels() const { return grids_->muscle->activeVoxelCount(); }
std::uint64_t MuscleVolume::tendon_voxels() const { return grids_->tendon->activeVoxelCount(); }
std::uint64_t MuscleVolume::memory_bytes() const {
  return grids_->muscle->memUsage() + grids_->tendon->memUsage() + grids_->fiber_direction->memUsage();
}
float MuscleVolume::muscle(std::int64_t i, std::int64_t j, std::int64_t k) const {
  return grids_->muscle->tree().getValue(openvdb::Coord(int(i), int(j), int(k)));
}
float MuscleVolume::tendon(std::int64_t i, std::int64_t j, std::int64_t k) const {
  return grids_->tendon->tree().getValue(openvdb::Coord(int(i), int(j), int(k)));
}
Eigen::Vector3f MuscleVolume::direction(std::int64_t i, std::int64_t j, std::int64_t k) const {
  const auto v = grids_->fiber_direction->tree().getValue(openvdb::Coord(int(i), int(j), int(k)));
  return {v.x(), v.y(), v.z()};
}

MuscleVolume voxelize_fibers(const std::vector<FiberBundle>& bundles, const VoxelSpace& space,
                             const VoxelizeSettings& st) {
  detail::init_openvdb();
  for (int a = 0; a < 3; ++a)
    if (space.dims[a] < 1 || space.dims[a] > (std::int64_t(1) << 30))
      throw Error("voxelize: index space dimensions must be 1..2^30");
  if (!(st.line_width_voxels > 0.0) || !std::isfinite(st.line_width_voxels))
    throw Error("voxelize: line width must be a positive number of voxels");
  if (!(st.sigma_voxels >= 0.0) || !std::isfinite(st.sigma_voxels))
    throw Error("voxelize: sigma must be >= 0 voxels (0 picks line width / 5)");
  if (st.threads < 0) throw Error("voxelize: thread count must be >= 0");
  const Eigen::Matrix3d L = space.index_to_world.topLeftCorner<3, 3>();
  if (!(std::abs(L.determinant()) > 0.0)) throw Error("voxelize: the index-to-world affine is singular");
  const Eigen::Vector3d t0 = space.index_to_world.block<3, 1>(0, 3);
  const Eigen::Matrix3d Linv = L.inverse();
  // Voxel units are the smallest voxel edge, so the line is round in world space.
  const double voxel = L.colwise().norm().minCoeff();
  const double radius = 0.5 * st.line_width_voxels * voxel;
  const double sigma = (st.sigma_voxels > 0 ? st.sigma_voxels : st.line_width_voxels / 5.0) * voxel;
  const float r2 = float(radius * radius);
  Eigen::Vector3d reach;  // index-space half-extent of a world ball of the radius
  for (int a = 0; a < 3; ++a) reach[a] = radius * Linv.row(a).norm();
  // Index-space half-extent of a world disk of the radius with unit normal u.
  auto disk_reach = [&](const Eigen::Vector3d& u) {
    Eigen::Vector3d r;
    for (int a = 0; a < 3; ++a) {
      const double ru = Linv.row(a).dot(u);
      r[a] = radius * std::sqrt(std::max(0.0, Linv.row(a).squaredNorm() - ru * ru));
    }
    return r;
  };

  // The thread count applies to every parallel step.
  std::unique_ptr<tbb::task_arena> arena;
  if (st.threads > 0) arena = std::make_unique<tbb::task_arena>(st.threads);
  auto parallel = [&](auto&& fn) {
    if (arena) arena->execute(fn);
    else fn();
  };

  struct FiberRef {
    const FiberBundle* bundle;
    int fiber;
    std::size_t first_slot;
  };
  std::vector<FiberRef> fibers;
  std::size_t slots = 0;
  for (const auto& b : bundles) {
    if (b.points.size() != std::size_t(b.fiber_count) * b.stations || b.tendon.size() != b.points.size())
      throw Error("voxelize: fiber bundle '" + b.name + "' has arrays that disagree with its counts");
    for (const auto& p : b.points)
      if (!p.allFinite()) throw Error("voxelize: fiber bundle '" + b.name + "' has a point that is not finite");
    for (int f = 0; f < b.fiber_count && b.stations > 1; ++f) {
      fibers.push_back({&b, f, slots});
      slots += std::size_t(b.stations - 1);
    }
  }
  if (slots >= std::numeric_limits<std::uint32_t>::max()) throw Error("voxelize: too many fiber segments");

  // Segments in fiber order, one slot each; slots of empty or outside segments are dropped
  // afterwards, so ids do not depend on the thread count.
  std::vector<Segment> segs(slots);
  std::vector<std::uint8_t> keep(slots, 0);
  auto build_fiber = [&](const FiberRef& fr) {
    const FiberBundle& b = *fr.bundle;
    const int f = fr.fiber;
    auto tendon_segment = [&](int j) { return b.is_tendon(f, j) && b.is_tendon(f, j + 1); };
    // Unit direction of the neighbour j of segment i; zero (a free end) when it has no length,
    // does not exist, or is on the other side of a muscle-tendon junction (the tendon grid
    // ends there).
    auto direction = [&](int i, int j) -> Eigen::Vector3d {
      if (j < 0 || j + 1 >= b.stations || tendon_segment(i) != tendon_segment(j)) return Eigen::Vector3d::Zero();
      const Eigen::Vector3d d = b.point(f, j + 1) - b.point(f, j);
      const double n = d.norm();
      return n > 0 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::Zero();
    };
    for (int i = 0; i + 1 < b.stations; ++i) {
      const Eigen::Vector3d& p = b.point(f, i);
      const Eigen::Vector3d& q = b.point(f, i + 1);
      Segment& s = segs[fr.first_slot + i];
      s.p0 = p;
      s.d = q - p;
      const double l2 = s.d.squaredNorm();
      if (l2 == 0.0) continue;  // coincident stations: no direction to record
      s.inv_len2 = 1.0 / l2;
      const Eigen::Vector3d u = s.d / std::sqrt(l2);
      s.unit = openvdb::Vec3s(float(u.x()), float(u.y()), float(u.z()));
      // The voxels this segment can be nearest to: within the radius of it, and no further
      // past a joint than R sin(bend), because beyond that the neighbour is at least as near
      // (a voxel off the outer side of a bend is nearest the shared vertex, which both
      // segments reach). Free ends and sharp bends keep the full ball. The box is that of
      // the two end shapes: a disk across the extended end, or the ball at the vertex.
      const Eigen::Vector3d dr = disk_reach(u);
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
      auto add_end = [&](const Eigen::Vector3d& vertex, const Eigen::Vector3d& neighbour, double outwards) {
        const double c = neighbour.dot(u);
        if (neighbour.isZero() || c <= 0.0) {
          const Eigen::Vector3d x = Linv * (vertex - t0);
          lo = lo.cwiseMin(x - reach), hi = hi.cwiseMax(x + reach);
        } else {
          const double ext = radius * std::sqrt(std::max(0.0, 1.0 - c * c)) + 1e-6 * radius;
          const Eigen::Vector3d x = Linv * (vertex + outwards * ext * u - t0);
          lo = lo.cwiseMin(x - dr), hi = hi.cwiseMax(x + dr);
        }
      };
      add_end(p, direction(i, i - 1), -1.0);
      add_end(q, direction(i, i + 1), 1.0);
      bool inside = true;
      for (int k = 0; k < 3; ++k) {
        s.lo[k] = int(std::max(0.0, std::ceil(lo[k])));
        s.hi[k] = int(std::min(double(space.dims[k] - 1), std::floor(hi[k])));
        inside = inside && s.lo[k] <= s.hi[k];
      }
      s.tendon = tendon_segment(i);
      keep[fr.first_slot + i] = inside;
    }
  };
  parallel([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, fibers.size()), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t n = r.begin(); n != r.end(); ++n) build_fiber(fibers[n]);
    });
  });
  std::size_t kept = 0;
  for (std::size_t k = 0; k < slots; ++k)
    if (keep[k]) {
      segs[kept] = segs[k];
      segs[kept].id = std::uint32_t(kept);
      ++kept;
    }
  segs.resize(kept);

  // Counting sort of (brick, segment) pairs.
  std::array<std::int64_t, 3> nb;
  for (int a = 0; a < 3; ++a) nb[a] = (space.dims[a] + kBrick - 1) >> kBrickLog2;
  const std::int64_t bricks = nb[0] * nb[1] * nb[2];
  if (bricks > (std::int64_t(1) << 28)) throw Error("voxelize: index space too large");
  std::vector<std::uint32_t> start(std::size_t(bricks) + 1, 0);
  auto for_bricks = [&](const Segment& s, auto&& fn) {
    for (int bz = s.lo[2] >> kBrickLog2; bz <= s.hi[2] >> kBrickLog2; ++bz)
      for (int by = s.lo[1] >> kBrickLog2; by <= s.hi[1] >> kBrickLog2; ++by)
        for (int bx = s.lo[0] >> kBrickLog2; bx <= s.hi[0] >> kBrickLog2; ++bx)
          fn((std::int64_t(bz) * nb[1] + by) * nb[0] + bx);
  };
  for (const auto& s : segs) for_bricks(s, [&](std::int64_t b) { ++start[b + 1]; });
  for (std::int64_t b = 0; b < bricks; ++b) start[b + 1] += start[b];
  if (start.back() > std::numeric_limits<std::uint32_t>::max() / 2) throw Error("voxelize: too many segments");
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1), order(start.back());
  for (const auto& s : segs) for_bricks(s, [&](std::int64_t b) { order[fill[b]++] = s.id; });
  std::vector<std::int64_t> busy;
  for (std::int64_t b = 0; b < bricks; ++b)
    if (start[b + 1] > start[b]) busy.push_back(b);

  using FloatLeaf = openvdb::FloatTree::LeafNodeType;
  using VecLeaf = openvdb::Vec3STree::LeafNodeType;
  struct BrickOut {
    std::vector<std::unique_ptr<FloatLeaf>> muscle, tendon;
    std::vector<std::unique_ptr<VecLeaf>> dir;
  };
  std::vector<BrickOut> out(busy.size());
  tbb::enumerable_thread_specific<Scratch> scratch;
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  const double inv2s2 = 1.0 / (2.0 * sigma * sigma);

  auto fill_brick = [&](std::size_t n) {
    const std::int64_t b = busy[n];
    const int bx = int(b % nb[0]), by = int((b / nb[0]) % nb[1]), bz = int(b / (nb[0] * nb[1]));
    const int ox = bx * kBrick, oy = by * kBrick, oz = bz * kBrick;
    Scratch& sc = scratch.local();
    constexpr int V = kBrick * kBrick * kBrick;
    sc.d2.assign(V, r2);
    sc.tendon_d2.assign(V, r2);
    sc.seg.assign(V, kNone);
    float* __restrict d2 = sc.d2.data();
    float* __restrict td2 = sc.tendon_d2.data();
    std::uint32_t* __restrict seg = sc.seg.data();
    const float cx = float(L(0, 0)), cy = float(L(1, 0)), cz = float(L(2, 0));
    // A brick's segments come in increasing id, so a strict minimum keeps the lowest id on ties.
    for (std::uint32_t o = start[b]; o < start[b + 1]; ++o) {
      const Segment& s = segs[order[o]];
      const int x0 = std::max(s.lo[0], ox), x1 = std::min(s.hi[0], ox + kBrick - 1);
      const int y0 = std::max(s.lo[1], oy), y1 = std::min(s.hi[1], oy + kBrick - 1);
      const int z0 = std::max(s.lo[2], oz), z1 = std::min(s.hi[2], oz + kBrick - 1);
      const float dx = float(s.d.x()), dy = float(s.d.y()), dz = float(s.d.z()), il = float(s.inv_len2);
      const Eigen::Vector3d w00 = L * Eigen::Vector3d(x0, y0, z0) + t0 - s.p0;
      for (int z = z0; z <= z1; ++z)
        for (int y = y0; y <= y1; ++y) {
          // Voxel minus segment start, in world units, at the row's first voxel.
          const Eigen::Vector3d w = w00 + double(y - y0) * L.col(1) + double(z - z0) * L.col(2);
          const float bx = float(w.x()), by = float(w.y()), bz = float(w.z());
          const std::size_t row = std::size_t(((z - oz) * kBrick + (y - oy)) * kBrick + (x0 - ox));
          const int len = x1 - x0 + 1;
          // Branch-free loops so the compiler vectorizes them.
          float dist2[kBrick];
          for (int x = 0; x < len; ++x) {
            const float wx = bx + x * cx, wy = by + x * cy, wz = bz + x * cz;
            float t = (wx * dx + wy * dy + wz * dz) * il;
            t = t < 0.0f ? 0.0f : (t > 1.0f ? 1.0f : t);
            const float ex = wx - t * dx, ey = wy - t * dy, ez = wz - t * dz;
            dist2[x] = ex * ex + ey * ey + ez * ez;
          }
          float* __restrict rd = d2 + row;
          std::uint32_t* __restrict rs = seg + row;
          for (int x = 0; x < len; ++x) {
            const std::uint32_t nearer = -std::uint32_t(dist2[x] < rd[x]);  // all ones or zero
            rd[x] = dist2[x] < rd[x] ? dist2[x] : rd[x];
            rs[x] = (s.id & nearer) | (rs[x] & ~nearer);
          }
          if (s.tendon) {
            float* __restrict rt = td2 + row;
            for (int x = 0; x < len; ++x) rt[x] = dist2[x] < rt[x] ? dist2[x] : rt[x];
          }
        }
    }
    BrickOut& bo = out[n];
    constexpr int per = kBrick / kLeaf;
    for (int lz = 0; lz < per; ++lz)
      for (int ly = 0; ly < per; ++ly)
        for (int lx = 0; lx < per; ++lx) {
          const openvdb::Coord origin(ox + lx * kLeaf, oy + ly * kLeaf, oz + lz * kLeaf);
          std::unique_ptr<FloatLeaf> m, t;
          std::unique_ptr<VecLeaf> d;
          for (int z = 0; z < kLeaf; ++z)
            for (int y = 0; y < kLeaf; ++y)
              for (int x = 0; x < kLeaf; ++x) {
                const std::size_t cell =
                    std::size_t(((lz * kLeaf + z) * kBrick + ly * kLeaf + y) * kBrick + lx * kLeaf + x);
                const openvdb::Coord ijk = origin.offsetBy(x, y, z);
                const openvdb::Index off = FloatLeaf::coordToOffset(ijk);
                if (seg[cell] != kNone) {
                  if (!m) {
                    m = std::make_unique<FloatLeaf>(origin, 0.0f, false);
                    d = std::make_unique<VecLeaf>(origin, openvdb::Vec3s(0.0f), false);
                  }
                  m->setValueOn(off, float(std::exp(-double(d2[cell]) * inv2s2)));
                  d->setValueOn(off, segs[seg[cell]].unit);
                }
                if (td2[cell] < r2) {
                  if (!t) t = std::make_unique<FloatLeaf>(origin, 0.0f, false);
                  t->setValueOn(off, float(std::exp(-double(td2[cell]) * inv2s2)));
                }
              }
          if (m) bo.muscle.push_back(std::move(m)), bo.dir.push_back(std::move(d));
          if (t) bo.tendon.push_back(std::move(t));
        }
  };
  parallel([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, busy.size(), 1), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t n = r.begin(); n != r.end(); ++n) fill_brick(n);
    });
  });

  auto g = std::make_shared<MuscleVolume::Grids>();
  g->muscle = openvdb::FloatGrid::create(0.0f);
  g->tendon = openvdb::FloatGrid::create(0.0f);
  g->fiber_direction = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
  for (auto& bo : out) {  // bricks are disjoint, so leaves go in without conflicts
    for (auto& l : bo.muscle) g->muscle->tree().addLeaf(l.release());
    for (auto& l : bo.tendon) g->tendon->tree().addLeaf(l.release());
    for (auto& l : bo.dir) g->fiber_direction->tree().addLeaf(l.release());
  }
  const auto xf = detail::to_transform(space.index_to_world);
  g->muscle->setTransform(xf);
  g->tendon->setTransform(xf->copy());
  g->fiber_direction->setTransform(xf->copy());
  g->muscle->setName("muscle");
  g->tendon->setName("tendon");
  g->fiber_direction->setName("fiber_direction");
  g->muscle->setGridClass(openvdb::GRID_FOG_VOLUME);
  g->tendon->setGridClass(openvdb::GRID_FOG_VOLUME);
  return MuscleVolume(space, g);
}

void write_muscle_vdb(const std::string& path, const MuscleVolume& mv, const MuscleVdbExtras& ex,
                      const std::map<std::string, std::string>& metadata) {
  detail::init_openvdb();
  const auto& g = mv.grids();
  openvdb::GridPtrVec grids{g.muscle->deepCopy(), g.tendon->deepCopy(), g.fiber_direction->deepCopy()};
  if (ex.labels) grids.push_back(detail::dense_to_grid({"label", ex.labels, 0.0f, false}));
  if (ex.ct) {
    const Volume& ct = *ex.ct;
    const float bg = ct.values.empty() ? 0.0f : *std::min_element(ct.values.begin(), ct.values.end());
    grids.push_back(detail::dense_to_grid({"ct", &ct, bg, false}));
    const float lo = ex.density_window[0], hi = ex.density_window[1];
    if (!(hi > lo)) throw Error("write_muscle_vdb: density window must have high > low");
    // Density at the CT's resolution: the CT window, replaced by the muscle where there is one.
    Volume density(ct.dims, 0.0f);
    density.index_to_world = ct.index_to_world;
    const Eigen::Matrix4d to_fine = mv.space().index_to_world.inverse() * ct.index_to_world;
    const openvdb::FloatGrid& mg = *g.muscle;
    tbb::parallel_for(std::int64_t(0), ct.dims[2], [&](std::int64_t k) {
      auto acc = mg.getConstAccessor();
      for (std::int64_t j = 0; j < ct.dims[1]; ++j)
        for (std::int64_t i = 0; i < ct.dims[0]; ++i) {
          const Eigen::Vector4d f = to_fine * Eigen::Vector4d(double(i), double(j), double(k), 1.0);
          const float m = openvdb::tools::BoxSampler::sample(acc, openvdb::Vec3R(f.x(), f.y(), f.z()));
          const std::size_t idx = ct.index(i, j, k);
          density.values[idx] = m > 0.0f ? m : std::clamp((ct.values[idx] - lo) / (hi - lo), 0.0f, 1.0f);
        }
    });
    grids.push_back(detail::dense_to_grid({"density", &density, 0.0f, true}));
  }
  openvdb::MetaMap meta;
  meta.insertMeta("generator", openvdb::StringMetadata("sinew"));
  meta.insertMeta("version", openvdb::StringMetadata(SINEW_VERSION));
  if (ex.ct) meta.insertMeta("source_ct", openvdb::StringMetadata(ex.ct->source));
  std::ostringstream regions, muscles, voxel;
  for (const auto& [id, name] : ex.region_names) regions << (regions.tellp() > 0 ? "," : "") << id << ":" << name;
  for (const auto& name : ex.muscle_names) muscles << (muscles.tellp() > 0 ? "," : "") << name;
  const Eigen::Vector3d vs = mv.space().index_to_world.topLeftCorner<3, 3>().colwise().norm();
  voxel << vs.x() << " " << vs.y() << " " << vs.z();
  meta.insertMeta("regions", openvdb::StringMetadata(regions.str()));
  meta.insertMeta("muscles", openvdb::StringMetadata(muscles.str()));
  meta.insertMeta("voxel_size", openvdb::StringMetadata(voxel.str()));
  for (const auto& [k, v] : metadata) meta.insertMeta(k, openvdb::StringMetadata(v));
  detail::write_grids(path, grids, meta);
}

}  // namespace sinew
