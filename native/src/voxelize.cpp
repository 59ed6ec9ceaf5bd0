// Gaussian-weighted line voxelization of fiber bundles into OpenVDB grids (paper section 5.4).
//
// The steps of voxelize_fibers: the line's radius and sigma in world units (line_in), the
// fibers' segments with the index box each can reach (build_segments), the segments binned
// into bricks of 32^3 voxels (bin_segments), the bricks filled in parallel, each from its own
// segment list into dense scratch buffers that become VDB leaves (fill_bricks), and the
// leaves put into grids (assemble_grids). Each voxel keeps the nearest segment (a minimum,
// ties to the lower segment id), so the grids are exactly the same whatever the thread count
// and the order bricks or segments are visited in.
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
constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();  // no segment

using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using VecLeaf = openvdb::Vec3STree::LeafNodeType;

struct Segment {
  Eigen::Vector3d p0, d;  // world start and start-to-end vector
  double inv_len2;
  openvdb::Vec3s unit;  // world unit tangent
  std::array<int, 3> lo, hi;  // index-space box of the voxels it can reach, clipped
  std::uint32_t id;
  float tone;  // fiber_tone of the voxels it is nearest to
  bool tendon;
};

// A brick's nearest squared distances and segment ids, dense, one per thread.
struct Scratch {
  std::vector<float> d2, tendon_d2;
  std::vector<std::uint32_t> seg;
};

// The leaves one brick contributes to each grid.
struct BrickOut {
  std::vector<std::unique_ptr<FloatLeaf>> muscle, tendon, tone;
  std::vector<std::unique_ptr<VecLeaf>> dir;
};

// The line in the units the steps need. Voxel units are the smallest voxel edge, so the
// line is round in world space.
struct Line {
  Eigen::Matrix3d L;     // index to world: linear part
  Eigen::Vector3d t0;    // index to world: translation
  Eigen::Matrix3d Linv;
  double radius;         // world
  float r2;              // radius squared: voxels at or beyond it stay inactive
  double inv2s2;         // 1 / (2 s^2), s the Gaussian's sigma (world)
  Eigen::Vector3d reach;  // index-space half-extent of a world ball of the radius

  // Index-space half-extent of a world disk of the radius with unit normal u.
  Eigen::Vector3d disk_reach(const Eigen::Vector3d& u) const {
    Eigen::Vector3d r;
    for (int a = 0; a < 3; ++a) {
      const double ru = Linv.row(a).dot(u);
      r[a] = radius * std::sqrt(std::max(0.0, Linv.row(a).squaredNorm() - ru * ru));
    }
    return r;
  }
};

Line line_in(const VoxelSpace& space, const VoxelizeSettings& st) {
  for (int a = 0; a < 3; ++a)
    if (space.dims[a] < 1 || space.dims[a] > (std::int64_t(1) << 30))
      throw Error("voxelize: index space dimensions must be 1..2^30");
  if (!(st.line_width_voxels > 0.0) || !std::isfinite(st.line_width_voxels))
    throw Error("voxelize: line width must be a positive number of voxels");
  if (!(st.sigma_voxels >= 0.0) || !std::isfinite(st.sigma_voxels))
    throw Error("voxelize: sigma must be >= 0 voxels (0 picks line width / 5)");
  if (st.threads < 0) throw Error("voxelize: thread count must be >= 0");
  Line g;
  g.L = space.index_to_world.topLeftCorner<3, 3>();
  if (!(std::abs(g.L.determinant()) > 0.0)) throw Error("voxelize: the index-to-world affine is singular");
  g.t0 = space.index_to_world.block<3, 1>(0, 3);
  g.Linv = g.L.inverse();
  const double voxel = g.L.colwise().norm().minCoeff();
  g.radius = 0.5 * st.line_width_voxels * voxel;
  const double sigma = line_sigma_voxels(st) * voxel;
  g.r2 = float(g.radius * g.radius);
  g.inv2s2 = 1.0 / (2.0 * sigma * sigma);
  for (int a = 0; a < 3; ++a) g.reach[a] = g.radius * g.Linv.row(a).norm();
  return g;
}

// Runs parallel steps in an arena of the asked thread count (0: as many as TBB offers), so
// the count applies to every one of them.
class Parallel {
 public:
  explicit Parallel(int threads) {
    if (threads > 0) arena_ = std::make_unique<tbb::task_arena>(threads);
  }
  // fn(i) for i in [0, n), one index per task at the finest.
  template <typename F>
  void for_each(std::size_t n, F&& fn) {
    auto loop = [&] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) fn(i);
      });
    };
    if (arena_) arena_->execute(loop);
    else loop();
  }

 private:
  std::unique_ptr<tbb::task_arena> arena_;
};

struct FiberRef {
  const FiberBundle* bundle;
  std::uint64_t bundle_index;
  int fiber;
  std::size_t first_slot;  // of its first segment
};

// Every fiber with a segment, in bundle order, and the number of segment slots; throws for
// a bundle whose arrays disagree or hold a non-finite point.
std::vector<FiberRef> list_fibers(const std::vector<FiberBundle>& bundles, std::size_t& slots) {
  std::vector<FiberRef> fibers;
  slots = 0;
  for (const auto& b : bundles) {
    if (b.points.size() != std::size_t(b.fiber_count) * b.stations || b.tendon.size() != b.points.size())
      throw Error("voxelize: fiber bundle '" + b.name + "' has arrays that disagree with its counts");
    for (const auto& p : b.points)
      if (!p.allFinite()) throw Error("voxelize: fiber bundle '" + b.name + "' has a point that is not finite");
    for (int f = 0; f < b.fiber_count && b.stations > 1; ++f) {
      fibers.push_back({&b, std::uint64_t(&b - bundles.data()), f, slots});
      slots += std::size_t(b.stations - 1);
    }
  }
  if (slots >= std::numeric_limits<std::uint32_t>::max()) throw Error("voxelize: too many fiber segments");
  return fibers;
}

// A hash of integers to [0, 1) (splitmix64's finaliser): the same fiber gets the same tone
// whatever the thread count or platform.
double unit_hash(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return double((x ^ (x >> 31)) >> 11) * 0x1.0p-53;
}

// A fiber's tone at segment i: its own tone (so neighbouring fibers differ and the bundle
// reads as fibers), varied smoothly along it every kToneKnots segments (so a fiber is not one
// flat stripe), kept in 0..1.
constexpr int kToneKnots = 6;
float fiber_tone(std::uint64_t bundle, int fiber, int i) {
  const std::uint64_t f = bundle << 32 | std::uint64_t(fiber);
  const double t = double(i) / kToneKnots, k = std::floor(t), w = t - k;
  auto knot = [&](double n) { return unit_hash(f * 1315423911ull + std::uint64_t(n) + 1); };
  const double along = (1 - w) * knot(k) + w * knot(k + 1);
  return float(std::clamp(0.7 * unit_hash(f) + 0.3 * along, 0.0, 1.0));
}

// Fills the slots of one fiber's segments; keep[slot] = 1 where a segment has a length and
// reaches a voxel of the space.
void fiber_segments(const FiberRef& fr, const Line& g, const VoxelSpace& space, std::vector<Segment>& segs,
                    std::vector<std::uint8_t>& keep) {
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
    const Eigen::Vector3d dr = g.disk_reach(u);
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
    auto add_end = [&](const Eigen::Vector3d& vertex, const Eigen::Vector3d& neighbour, double outwards) {
      const double c = neighbour.dot(u);
      if (neighbour.isZero() || c <= 0.0) {
        const Eigen::Vector3d x = g.Linv * (vertex - g.t0);
        lo = lo.cwiseMin(x - g.reach), hi = hi.cwiseMax(x + g.reach);
      } else {
        const double ext = g.radius * std::sqrt(std::max(0.0, 1.0 - c * c)) + 1e-6 * g.radius;
        const Eigen::Vector3d x = g.Linv * (vertex + outwards * ext * u - g.t0);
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
    s.tone = fiber_tone(fr.bundle_index, f, i);
    keep[fr.first_slot + i] = inside;
  }
}

// The segments of all fibers that reach the space. Built in parallel into one slot each, in
// fiber order; the empty or outside ones are dropped afterwards, so ids (the tie-break) do
// not depend on the thread count.
std::vector<Segment> build_segments(const std::vector<FiberBundle>& bundles, const Line& g,
                                    const VoxelSpace& space, Parallel& parallel) {
  std::size_t slots = 0;
  const std::vector<FiberRef> fibers = list_fibers(bundles, slots);
  std::vector<Segment> segs(slots);
  std::vector<std::uint8_t> keep(slots, 0);
  parallel.for_each(fibers.size(), [&](std::size_t n) { fiber_segments(fibers[n], g, space, segs, keep); });
  std::size_t kept = 0;
  for (std::size_t k = 0; k < slots; ++k)
    if (keep[k]) {
      segs[kept] = segs[k];
      segs[kept].id = std::uint32_t(kept);
      ++kept;
    }
  segs.resize(kept);
  return segs;
}

// The segments binned by the bricks of 32^3 voxels their boxes touch: a counting sort of
// (brick, segment) pairs, so a brick's segments come in increasing id.
struct BrickBins {
  std::array<std::int64_t, 3> count;  // bricks per axis
  std::vector<std::uint32_t> start;   // brick b's segments: order[start[b] .. start[b + 1])
  std::vector<std::uint32_t> order;
  std::vector<std::int64_t> busy;     // the bricks with segments, ascending

  openvdb::Coord origin(std::int64_t b) const {  // of brick b, in voxels
    const int bx = int(b % count[0]), by = int((b / count[0]) % count[1]), bz = int(b / (count[0] * count[1]));
    return openvdb::Coord(bx * kBrick, by * kBrick, bz * kBrick);
  }
};

BrickBins bin_segments(const std::vector<Segment>& segs, const VoxelSpace& space) {
  BrickBins bins;
  auto& nb = bins.count;
  for (int a = 0; a < 3; ++a) nb[a] = (space.dims[a] + kBrick - 1) >> kBrickLog2;
  const std::int64_t bricks = nb[0] * nb[1] * nb[2];
  if (bricks > (std::int64_t(1) << 28)) throw Error("voxelize: index space too large");
  auto& start = bins.start;
  start.assign(std::size_t(bricks) + 1, 0);
  auto for_bricks = [&](const Segment& s, auto&& fn) {
    for (int bz = s.lo[2] >> kBrickLog2; bz <= s.hi[2] >> kBrickLog2; ++bz)
      for (int by = s.lo[1] >> kBrickLog2; by <= s.hi[1] >> kBrickLog2; ++by)
        for (int bx = s.lo[0] >> kBrickLog2; bx <= s.hi[0] >> kBrickLog2; ++bx)
          fn((std::int64_t(bz) * nb[1] + by) * nb[0] + bx);
  };
  for (const auto& s : segs) for_bricks(s, [&](std::int64_t b) { ++start[b + 1]; });
  for (std::int64_t b = 0; b < bricks; ++b) start[b + 1] += start[b];
  if (start.back() > std::numeric_limits<std::uint32_t>::max() / 2) throw Error("voxelize: too many segments");
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
  bins.order.resize(start.back());
  for (const auto& s : segs) for_bricks(s, [&](std::int64_t b) { bins.order[fill[b]++] = s.id; });
  for (std::int64_t b = 0; b < bricks; ++b)
    if (start[b + 1] > start[b]) bins.busy.push_back(b);
  return bins;
}

// Brick b's leaves, in two passes over its dense scratch buffers (sc). First the nearest
// segment of every voxel within the radius: d2 (squared distance, r2 where none), seg (its
// id, kNone where none) and tendon_d2 (the same over the tendon segments only). Then those
// as VDB leaves: muscle exp(-d^2 / (2 s^2)) and the segment's unit tangent where a segment
// is near, tendon where a tendon segment is. One function on purpose: split in two,
// voxelization ran about 5 % slower (GCC 12 -O3, measured).
void fill_brick(std::int64_t b, const BrickBins& bins, const std::vector<Segment>& segs, const Line& g,
                Scratch& sc, BrickOut& bo) {
  const openvdb::Coord o = bins.origin(b);
  const int ox = o.x(), oy = o.y(), oz = o.z();
  constexpr int V = kBrick * kBrick * kBrick;
  sc.d2.assign(V, g.r2);
  sc.tendon_d2.assign(V, g.r2);
  sc.seg.assign(V, kNone);
  float* __restrict d2 = sc.d2.data();
  float* __restrict td2 = sc.tendon_d2.data();
  std::uint32_t* __restrict seg = sc.seg.data();
  const Eigen::Matrix3d& L = g.L;
  const float cx = float(L(0, 0)), cy = float(L(1, 0)), cz = float(L(2, 0));
  // A brick's segments come in increasing id, so a strict minimum keeps the lowest id on ties.
  for (std::uint32_t k = bins.start[b]; k < bins.start[b + 1]; ++k) {
    const Segment& s = segs[bins.order[k]];
    const int x0 = std::max(s.lo[0], ox), x1 = std::min(s.hi[0], ox + kBrick - 1);
    const int y0 = std::max(s.lo[1], oy), y1 = std::min(s.hi[1], oy + kBrick - 1);
    const int z0 = std::max(s.lo[2], oz), z1 = std::min(s.hi[2], oz + kBrick - 1);
    const float dx = float(s.d.x()), dy = float(s.d.y()), dz = float(s.d.z()), il = float(s.inv_len2);
    const Eigen::Vector3d w00 = L * Eigen::Vector3d(x0, y0, z0) + g.t0 - s.p0;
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

  // The scratch buffers as leaves.
  constexpr int per = kBrick / kLeaf;
  for (int lz = 0; lz < per; ++lz)
    for (int ly = 0; ly < per; ++ly)
      for (int lx = 0; lx < per; ++lx) {
        const openvdb::Coord origin(ox + lx * kLeaf, oy + ly * kLeaf, oz + lz * kLeaf);
        std::unique_ptr<FloatLeaf> m, t, tone;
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
                  tone = std::make_unique<FloatLeaf>(origin, 0.0f, false);
                }
                m->setValueOn(off, float(std::exp(-double(d2[cell]) * g.inv2s2)));
                d->setValueOn(off, segs[seg[cell]].unit);
                tone->setValueOn(off, segs[seg[cell]].tone);
              }
              if (td2[cell] < g.r2) {
                if (!t) t = std::make_unique<FloatLeaf>(origin, 0.0f, false);
                t->setValueOn(off, float(std::exp(-double(td2[cell]) * g.inv2s2)));
              }
            }
        if (m) bo.muscle.push_back(std::move(m)), bo.dir.push_back(std::move(d)), bo.tone.push_back(std::move(tone));
        if (t) bo.tendon.push_back(std::move(t));
      }
}

// Every busy brick filled in parallel, each from its own segment list into the scratch
// buffers of its thread; one BrickOut per busy brick.
std::vector<BrickOut> fill_bricks(const BrickBins& bins, const std::vector<Segment>& segs, const Line& g,
                                  Parallel& parallel) {
  std::vector<BrickOut> out(bins.busy.size());
  tbb::enumerable_thread_specific<Scratch> scratch;
  parallel.for_each(bins.busy.size(), [&](std::size_t n) {
    fill_brick(bins.busy[n], bins, segs, g, scratch.local(), out[n]);
  });
  return out;
}

// The bricks' leaves in the three grids, named, classed and placed in world space.
std::shared_ptr<MuscleVolume::Grids> assemble_grids(std::vector<BrickOut>& out, const VoxelSpace& space) {
  auto g = std::make_shared<MuscleVolume::Grids>();
  g->muscle = openvdb::FloatGrid::create(0.0f);
  g->tendon = openvdb::FloatGrid::create(0.0f);
  g->fiber_direction = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
  g->fiber_tone = openvdb::FloatGrid::create(0.0f);
  for (auto& bo : out) {  // bricks are disjoint, so leaves go in without conflicts
    for (auto& l : bo.muscle) g->muscle->tree().addLeaf(l.release());
    for (auto& l : bo.tone) g->fiber_tone->tree().addLeaf(l.release());
    for (auto& l : bo.tendon) g->tendon->tree().addLeaf(l.release());
    for (auto& l : bo.dir) g->fiber_direction->tree().addLeaf(l.release());
  }
  const auto xf = detail::to_transform(space.index_to_world);
  g->muscle->setTransform(xf);
  g->tendon->setTransform(xf->copy());
  g->fiber_direction->setTransform(xf->copy());
  g->fiber_tone->setTransform(xf->copy());
  g->muscle->setName("muscle");
  g->fiber_tone->setName("fiber_tone");
  g->tendon->setName("tendon");
  g->fiber_direction->setName("fiber_direction");
  g->muscle->setGridClass(openvdb::GRID_FOG_VOLUME);
  g->tendon->setGridClass(openvdb::GRID_FOG_VOLUME);
  g->fiber_tone->setGridClass(openvdb::GRID_UNKNOWN);  // a shade per fiber, not a density
  // Unit tangents in world axes: they turn with the grid's linear map, not its inverse transpose.
  // No grid class fits a voxel-centred direction field (staggered is for face velocities).
  g->fiber_direction->setGridClass(openvdb::GRID_UNKNOWN);
  g->fiber_direction->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
  g->fiber_direction->setIsInWorldSpace(true);
  return g;
}

}  // namespace

double line_sigma_voxels(const VoxelizeSettings& st) {
  return st.sigma_voxels > 0 ? st.sigma_voxels : st.line_width_voxels / 5.0;
}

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
  return grids_->muscle->memUsage() + grids_->tendon->memUsage() + grids_->fiber_direction->memUsage() +
         grids_->fiber_tone->memUsage();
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
  const Line g = line_in(space, st);
  Parallel parallel(st.threads);
  const std::vector<Segment> segs = build_segments(bundles, g, space, parallel);
  const BrickBins bins = bin_segments(segs, space);
  std::vector<BrickOut> out = fill_bricks(bins, segs, g, parallel);
  return MuscleVolume(space, assemble_grids(out, space));
}

void write_muscle_vdb(const std::string& path, const MuscleVolume& mv, const MuscleVdbExtras& ex,
                      const std::map<std::string, std::string>& metadata) {
  detail::init_openvdb();
  if (!(ex.world_scale > 0.0) || !std::isfinite(ex.world_scale))
    throw Error("write_muscle_vdb: the world scale must be positive");
  const auto& g = mv.grids();
  openvdb::GridPtrVec grids{g.muscle->deepCopy(), g.tendon->deepCopy(), g.fiber_direction->deepCopy(),
                            g.fiber_tone->deepCopy()};
  for (auto& grid : grids) grid->setTransform(detail::to_transform(mv.space().index_to_world, ex.world_scale));
  const double scale = ex.world_scale;
  if (ex.labels) grids.push_back(detail::dense_to_grid({"label", ex.labels, 0.0f, GridKind::Label}, scale));
  if (ex.ct) {
    const Volume& ct = *ex.ct;
    const float bg = ct.values.empty() ? 0.0f : *std::min_element(ct.values.begin(), ct.values.end());
    grids.push_back(detail::dense_to_grid({"ct", &ct, bg}, scale));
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
    grids.push_back(detail::dense_to_grid({"density", &density, 0.0f, GridKind::Fog}, scale));
  }
  openvdb::MetaMap meta;
  meta.insertMeta("generator", openvdb::StringMetadata("sinew"));
  meta.insertMeta("version", openvdb::StringMetadata(SINEW_VERSION));
  if (!ex.source.empty()) meta.insertMeta("source_ct", openvdb::StringMetadata(ex.source));
  std::ostringstream regions, muscles, voxel;
  for (const auto& [id, name] : ex.region_names) regions << (regions.tellp() > 0 ? "," : "") << id << ":" << name;
  for (const auto& name : ex.muscle_names) muscles << (muscles.tellp() > 0 ? "," : "") << name;
  const Eigen::Vector3d vs = mv.space().index_to_world.topLeftCorner<3, 3>().colwise().norm() * scale;
  voxel << vs.x() << " " << vs.y() << " " << vs.z();
  meta.insertMeta("regions", openvdb::StringMetadata(regions.str()));
  meta.insertMeta("muscles", openvdb::StringMetadata(muscles.str()));
  meta.insertMeta("voxel_size", openvdb::StringMetadata(voxel.str()));
  for (const auto& [k, v] : metadata) meta.insertMeta(k, openvdb::StringMetadata(v));
  detail::write_grids(path, grids, meta);
}

}  // namespace sinew
