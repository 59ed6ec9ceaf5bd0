#include <sinew/error.h>
#include <sinew/memory.h>
#include <sinew/region_merging.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace sinew {

double srm_b2(double n, double q, double voxels, double g) {
  return g * g / (2.0 * q * n) * (std::min(g, n) * std::log1p(n) + 2.0 * std::log(6.0 * voxels));
}

RegionMerging::RegionMerging(const Volume& v, float lo, float hi)
    : dims_(v.dims), n_(v.voxel_count()), low_(lo), high_(hi) {
  if (n_ == 0 || v.values.size() != n_) throw Error("region merging: the volume is empty");
  // Edges are numbered voxel * 3 + axis in 32 bits.
  if (n_ * 3 >= (std::size_t(1) << 32))
    throw Error("region merging: volumes above 1.4 billion voxels are not supported");
  check_allocation(2 * n_, "region merging's scalar and gradient levels of " + std::to_string(n_) + " voxels");
  bool any_nan = false;
  float vmin = std::numeric_limits<float>::infinity(), vmax = -vmin;
  for (float x : v.values) {
    if (!std::isfinite(x)) { any_nan = true; continue; }
    vmin = std::min(vmin, x);
    vmax = std::max(vmax, x);
  }
  if (!(vmax >= vmin)) throw Error("region merging: the volume has no finite value");
  if (!(high_ > low_)) low_ = vmin, high_ = vmax > vmin ? vmax : vmin + 1;
  if (any_nan) {
    nan_.assign(n_, false);
    for (std::size_t i = 0; i < n_; ++i) nan_[i] = !std::isfinite(v.values[i]);
  }
  value_.resize(n_);
  const float scale = 255.0f / (high_ - low_);
  tbb::parallel_for(std::size_t(0), n_, [&](std::size_t i) {
    const float x = v.values[i];
    value_[i] = std::isfinite(x) ? std::uint8_t(std::clamp((x - low_) * scale, 0.0f, 255.0f) + 0.5f) : 0;
  });
  gradient_.resize(n_);
  const std::int64_t nx = dims_[0], ny = dims_[1], nz = dims_[2];
  tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, nz), [&](const auto& r) {
    for (std::int64_t k = r.begin(); k < r.end(); ++k)
      for (std::int64_t j = 0; j < ny; ++j)
        for (std::int64_t i = 0; i < nx; ++i) {
          const std::int64_t c[3] = {i, j, k}, stride[3] = {1, nx, nx * ny};
          const std::size_t idx = v.index(i, j, k);
          double g2 = 0;
          for (int a = 0; a < 3; ++a) {
            // Central differences, one-sided at the border.
            const std::int64_t lo_c = std::max<std::int64_t>(c[a] - 1, 0), hi_c = std::min(c[a] + 1, dims_[a] - 1);
            if (hi_c == lo_c) continue;
            const double d = (double(value_[idx + (hi_c - c[a]) * stride[a]]) -
                              double(value_[idx - (c[a] - lo_c) * stride[a]])) / double(hi_c - lo_c);
            g2 += d * d;
          }
          gradient_[idx] = std::uint8_t(std::min(255.0, std::sqrt(g2) + 0.5));
        }
  });
  // Edge counts per slice and key, for the bucket sort.
  slice_counts_.assign(std::size_t(nz) * 256, 0);
  tbb::parallel_for(std::int64_t(0), nz, [&](std::int64_t k) {
    std::size_t* c = &slice_counts_[std::size_t(k) * 256];
    for_slice_edges(k, [&](std::size_t, int, int key) { ++c[key]; });
  });
  for (std::int64_t k = 0; k < nz; ++k)
    for (int b = 0; b < 256; ++b) counts_[b] += slice_counts_[std::size_t(k) * 256 + b];
}

template <typename F>
void RegionMerging::for_slice_edges(std::int64_t k, F&& fn) const {
  const std::int64_t nx = dims_[0], ny = dims_[1], nz = dims_[2];
  const std::size_t stride[3] = {1, std::size_t(nx), std::size_t(nx * ny)};
  const std::uint8_t* val = value_.data();
  const std::uint8_t* grad = gradient_.data();
  // A row's keys per axis first, in loops the compiler vectorises; kNone marks no edge
  // (the border, a NaN end). Then the edges in voxel, axis order.
  constexpr std::uint16_t kNone = 256;
  std::vector<std::uint16_t> keys(3 * std::size_t(nx));
  for (std::int64_t j = 0; j < ny; ++j) {
    const std::size_t row = stride[2] * std::size_t(k) + stride[1] * std::size_t(j);
    const bool has[3] = {true, j + 1 < ny, k + 1 < nz};
    for (int a = 0; a < 3; ++a) {
      std::uint16_t* out = &keys[std::size_t(a) * nx];
      if (!has[a]) {
        std::fill(out, out + nx, kNone);
        continue;
      }
      const std::uint8_t *v0 = val + row, *v1 = v0 + stride[a], *g0 = grad + row, *g1 = g0 + stride[a];
      const std::int64_t last = a == 0 ? nx - 1 : nx;
      for (std::int64_t i = 0; i < last; ++i)
        out[i] = std::uint16_t(std::max(std::abs(int(v0[i]) - int(v1[i])), std::abs(int(g0[i]) - int(g1[i]))));
      if (a == 0) out[nx - 1] = kNone;
      if (!nan_.empty())
        for (std::int64_t i = 0; i < last; ++i)
          if (nan_[row + i] || nan_[row + i + stride[a]]) out[i] = kNone;
    }
    for (std::int64_t i = 0; i < nx; ++i)
      for (int a = 0; a < 3; ++a)
        if (const std::uint16_t key = keys[std::size_t(a) * nx + i]; key != kNone) fn(row + i, a, int(key));
  }
}

// Calls visit(v, w) for every edge in increasing key order (within a key: slice, then voxel
// order). One scan bucket-sorts the edges of a group of keys into the buffer, slices in
// parallel, each writing from its own offsets; a key with more edges than the buffer holds
// is streamed over ranges of slices. Returns the number of scans.
template <typename F>
std::size_t RegionMerging::for_each_sorted_edge(std::uint32_t* buffer, std::size_t cap, F&& visit) const {
  const std::int64_t nz = dims_[2];
  const std::size_t stride[3] = {1, std::size_t(dims_[0]), std::size_t(dims_[0] * dims_[1])};
  auto process = [&](std::size_t count) {
    for (std::size_t e = 0; e < count; ++e) {
      const std::size_t v = buffer[e] / 3;
      visit(v, v + stride[buffer[e] % 3]);
    }
  };
  auto slice_count = [&](std::int64_t k, int key) { return slice_counts_[std::size_t(k) * 256 + key]; };
  std::size_t scans = 0;
  std::vector<std::size_t> offset;  // per (key in group, slice): where its edges go
  int kb = 0;
  while (kb < 256) {
    if (counts_[kb] > cap) {
      // Stream one large key over ranges of slices that fit the buffer.
      std::int64_t z0 = 0;
      while (z0 < nz) {
        std::int64_t z1 = z0;
        std::size_t total = 0;
        offset.assign(std::size_t(nz), 0);
        while (z1 < nz && total + slice_count(z1, kb) <= cap) offset[z1] = total, total += slice_count(z1++, kb);
        tbb::parallel_for(z0, z1, [&](std::int64_t k) {
          std::size_t o = offset[k];
          for_slice_edges(k, [&](std::size_t idx, int a, int key) {
            if (key == kb) buffer[o++] = std::uint32_t(idx * 3 + a);
          });
        });
        process(total);
        ++scans;
        z0 = z1;
      }
      ++kb;
      continue;
    }
    int ke = kb;
    std::size_t total = 0;
    while (ke < 256 && total + counts_[ke] <= cap) total += counts_[ke++];
    if (total > 0) {
      const int nk = ke - kb;
      offset.assign(std::size_t(nk) * std::size_t(nz), 0);
      std::size_t o = 0;
      for (int b = 0; b < nk; ++b)
        for (std::int64_t k = 0; k < nz; ++k) offset[std::size_t(b) * nz + k] = o, o += slice_count(k, kb + b);
      tbb::parallel_for(std::int64_t(0), nz, [&](std::int64_t k) {
        std::vector<std::size_t> cursor(nk);
        for (int b = 0; b < nk; ++b) cursor[b] = offset[std::size_t(b) * nz + k];
        for_slice_edges(k, [&](std::size_t idx, int a, int key) {
          if (key >= kb && key < ke) buffer[cursor[key - kb]++] = std::uint32_t(idx * 3 + a);
        });
      });
      process(total);
      ++scans;
    }
    kb = ke;
  }
  return scans;
}

RegionMergingResult RegionMerging::run(const std::vector<Seed>& seeds, const RegionMergingParams& p) const {
  VoxelVector<std::uint8_t> labels(n_);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_, std::size_t(1) << 16), [&](const auto& r) {
    std::fill(labels.begin() + r.begin(), labels.begin() + r.end(), std::uint8_t(0));
  });
  for (const Seed& s : seeds) {
    if (s.voxel < 0 || std::size_t(s.voxel) >= n_)
      throw Error("region merging: seed voxel " + std::to_string(s.voxel) + " lies outside the volume");
    if (s.region < 1 || s.region > 255)
      throw Error("region merging: seed region ids must lie in 1..255, got " + std::to_string(s.region));
    auto& l = labels[s.voxel];
    if (l != 0 && l != s.region)
      throw Error("region merging: voxel " + std::to_string(s.voxel) + " is seeded with regions " +
                  std::to_string(l) + " and " + std::to_string(s.region));
    l = std::uint8_t(s.region);
  }
  return run_from_labels(std::move(labels), p);
}

RegionMergingResult RegionMerging::run_from_labels(VoxelVector<std::uint8_t> seed_labels, const RegionMergingParams& p) const {
  VoxelVector<std::int32_t> parent;
  return merge(std::move(seed_labels), p, parent);
}

std::pair<VoxelVector<std::int32_t>, std::size_t> RegionMerging::partition(const RegionMergingParams& params) const {
  RegionMergingParams p = params;
  p.fill_unseeded = false;
  VoxelVector<std::uint8_t> none(n_);
  std::fill(none.begin(), none.end(), std::uint8_t(0));
  VoxelVector<std::int32_t> parent;
  merge(std::move(none), p, parent);
  // merge() ended with find() on every voxel: a voxel's parent is its root. Roots get codes
  // -2 - index (in voxel order), then every voxel its root's index.
  const auto is_nan = [&](std::size_t i) { return !nan_.empty() && nan_[i]; };
  std::int32_t count = 0;
  for (std::size_t i = 0; i < n_; ++i)
    if (!is_nan(i) && parent[i] < 0) parent[i] = -2 - count++;
  for (std::size_t i = 0; i < n_; ++i)
    if (is_nan(i)) parent[i] = -1;
    else if (parent[i] >= 0) parent[i] = -2 - parent[parent[i]];
  for (std::size_t i = 0; i < n_; ++i)
    if (parent[i] <= -2) parent[i] = -2 - parent[i];
  return {std::move(parent), std::size_t(count)};
}

RegionMergingResult RegionMerging::merge(VoxelVector<std::uint8_t> seed_labels, const RegionMergingParams& p,
                                         VoxelVector<std::int32_t>& parent) const {
  if (!(p.q > 0)) throw Error("region merging: Q must be positive");
  if (seed_labels.size() != n_)
    throw Error("region merging: " + std::to_string(seed_labels.size()) + " seed labels for " + std::to_string(n_) +
                " voxels");
  RegionMergingResult res;
  const std::size_t cap = std::max<std::size_t>(p.edge_buffer ? p.edge_buffer : n_, std::size_t(3 * dims_[0] * dims_[1]));
  // Before any of it is allocated: union-find (4 B), means (4 B) and the edge buffer (4 B each).
  check_allocation(8 * n_ + 4 * cap, "region merging of " + std::to_string(n_) + " voxels");
  res.labels = std::move(seed_labels);
  // Union-find: a root holds -size, others their parent. Means in 1/256 level fixed point.
  // Filled in parallel: the first touch of this memory is a large part of the cost.
  parent.resize(n_);
  VoxelVector<std::uint16_t> mean(2 * n_);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_, std::size_t(1) << 16), [&](const auto& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      if (!nan_.empty() && nan_[i]) res.labels[i] = 0;  // NaN voxels are never seeds
      parent[i] = -1;
      mean[2 * i] = std::uint16_t(value_[i] << 8);
      mean[2 * i + 1] = std::uint16_t(gradient_[i] << 8);
    }
  });
  // The buffer holds at least one slice's edges (the unit of the parallel bucket sort).
  VoxelVector<std::uint32_t> buffer(cap);  // uninitialised: written before read
  res.bytes = n_ * 2 + nan_.size() / 8 + slice_counts_.size() * sizeof(std::size_t) + parent.size() * 4 + mean.size() * 2 + res.labels.size() + cap * 4;

  auto find = [&](std::size_t x) {
    std::size_t r = x;
    while (parent[r] >= 0) r = std::size_t(parent[r]);
    while (parent[x] >= 0) {  // path compression
      const std::size_t next = std::size_t(parent[x]);
      parent[x] = std::int32_t(r);
      x = next;
    }
    return r;
  };
  auto unite = [&](std::size_t a, std::size_t b) {  // a, b roots
    std::int32_t na = -parent[a], nb = -parent[b];
    if (na < nb) std::swap(a, b), std::swap(na, nb);  // union by size
    const double inv = 1.0 / double(na + nb);  // one division per merge, not one per channel
    for (int c = 0; c < 2; ++c)
      mean[2 * a + c] = std::uint16_t((double(mean[2 * a + c]) * na + double(mean[2 * b + c]) * nb) * inv + 0.5);
    parent[a] = -(na + nb);
    parent[b] = std::int32_t(a);
    if (res.labels[a] == 0) res.labels[a] = res.labels[b];
    ++res.merges;
  };

  // b^2 by region size from a table; above it, ln(1 + n) ~ ln(n) is taken from the table of
  // n shifted into range (relative error of n below 2^-16), saving a log per merge test.
  const double N = double(n_), g = 256, ln6N2 = 2.0 * std::log(6.0 * N);
  constexpr std::size_t kTable = std::size_t(1) << 16;
  std::vector<double> b2_table(kTable), ln_table(kTable);
  for (std::size_t s = 1; s < kTable; ++s) b2_table[s] = srm_b2(double(s), p.q, N), ln_table[s] = std::log(double(s));
  auto b2 = [&](std::int32_t size) {
    std::uint32_t n = std::uint32_t(size);
    if (n < kTable) return b2_table[n];
    int shift = 0;
    while ((n >> shift) >= kTable) ++shift;
    const double ln_n = ln_table[n >> shift] + shift * M_LN2;
    return g * g / (2.0 * p.q * size) * (g * ln_n + ln6N2);
  };

  res.passes = for_each_sorted_edge(buffer.data(), cap, [&](std::size_t v, std::size_t w) {
    if (parent[v] >= 0 && parent[v] == parent[w]) return;  // same parent: one region already
    std::size_t a = find(v), b = find(w);
    if (a == b) return;
    const std::uint8_t la = res.labels[a], lb = res.labels[b];
    if (la && lb && la != lb) return;
    const double bound = b2(-parent[a]) + b2(-parent[b]);
    for (int c = 0; c < 2; ++c) {
      const double d = (double(mean[2 * a + c]) - double(mean[2 * b + c])) / 256.0;
      if (d * d > bound) return;
    }
    unite(a, b);
  });
  if (p.fill_unseeded)
    // Visiting edges again in order grows seeded regions into unseeded neighbours through
    // their most similar boundaries first (a Kruskal-style flood).
    res.passes += for_each_sorted_edge(buffer.data(), cap, [&](std::size_t v, std::size_t w) {
      if (parent[v] >= 0 && parent[v] == parent[w]) return;
      std::size_t a = find(v), b = find(w);
      if (a != b && (res.labels[a] == 0 || res.labels[b] == 0)) unite(a, b);
    });
  for (std::size_t i = 0; i < n_; ++i) {
    if (!nan_.empty() && nan_[i]) continue;
    if (parent[i] < 0) ++res.regions;
    res.labels[i] = res.labels[find(i)];
  }
  return res;
}

}  // namespace sinew
