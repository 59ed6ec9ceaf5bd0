// The region adjacency graph and the random walk over it (region_graph.h): faces between
// regions are collected per z slice and reduced there (a region pair repeats along its whole
// boundary, so the slices' lists are short), the slices' lists are merged, and the random walk
// with priors is one block conjugate gradient solve (block_cg.h), all classes at once.
#include "block_cg.h"

#include <sinew/error.h>
#include <sinew/region_graph.h>
#include <sinew/region_merging.h>

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace sinew {

namespace {

struct Face {
  std::uint64_t key;  // lower region << 32 | higher region
  std::uint32_t faces;
  float contrast;     // sum of |value difference| over the faces
};

// Sorts faces by key and sums the runs of equal keys, in place.
void reduce_faces(std::vector<Face>& f) {
  std::sort(f.begin(), f.end(), [](const Face& a, const Face& b) { return a.key < b.key; });
  std::size_t out = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (out > 0 && f[out - 1].key == f[i].key) {
      f[out - 1].faces += f[i].faces;
      f[out - 1].contrast += f[i].contrast;
    } else {
      f[out++] = f[i];
    }
  }
  f.resize(out);
}

}  // namespace

RegionGraph region_graph(const Volume& v, VoxelVector<std::int32_t> region, std::size_t count) {
  const std::size_t n = v.voxel_count();
  if (region.size() != n) throw Error("region graph: one region index per voxel is needed");
  if (count > std::size_t(std::numeric_limits<std::int32_t>::max()))
    throw Error("region graph: too many regions (" + std::to_string(count) + ")");
  RegionGraph g;
  g.size.assign(count, 0);
  g.mean.assign(count, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t r = region[i];
    if (r < 0) continue;
    if (std::size_t(r) >= count) throw Error("region graph: region index " + std::to_string(r) + " out of range");
    ++g.size[r];
    g.mean[r] += v.values[i];
  }
  for (std::size_t r = 0; r < count; ++r)
    if (g.size[r]) g.mean[r] /= g.size[r];

  const std::int64_t nx = v.dims[0], ny = v.dims[1], nz = v.dims[2];
  std::vector<std::vector<Face>> per_slice(static_cast<std::size_t>(nz));
  tbb::parallel_for(std::int64_t(0), nz, [&](std::int64_t k) {
    std::vector<Face>& f = per_slice[std::size_t(k)];
    const std::int64_t stride[3] = {1, nx, nx * ny};
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < nx; ++i) {
        const std::size_t a = v.index(i, j, k);
        const std::int32_t ra = region[a];
        if (ra < 0) continue;
        const bool has[3] = {i + 1 < nx, j + 1 < ny, k + 1 < nz};
        for (int ax = 0; ax < 3; ++ax) {
          if (!has[ax]) continue;
          const std::size_t b = a + std::size_t(stride[ax]);
          const std::int32_t rb = region[b];
          if (rb < 0 || rb == ra) continue;
          const auto lo = std::uint64_t(std::min(ra, rb)), hi = std::uint64_t(std::max(ra, rb));
          f.push_back({lo << 32 | hi, 1, std::abs(v.values[a] - v.values[b])});
        }
      }
    reduce_faces(f);
  });
  std::vector<Face> all;
  for (auto& f : per_slice) {
    all.insert(all.end(), f.begin(), f.end());
    std::vector<Face>().swap(f);
  }
  reduce_faces(all);

  // Both directions in compressed rows.
  g.start.assign(count + 1, 0);
  for (const Face& f : all) ++g.start[(f.key >> 32) + 1], ++g.start[(f.key & 0xffffffffu) + 1];
  for (std::size_t r = 0; r < count; ++r) g.start[r + 1] += g.start[r];
  g.neighbour.resize(2 * all.size());
  g.faces.resize(2 * all.size());
  g.contrast.resize(2 * all.size());
  std::vector<std::int64_t> at(g.start.begin(), g.start.end() - 1);
  for (const Face& f : all) {
    const auto a = std::int32_t(f.key >> 32), b = std::int32_t(f.key & 0xffffffffu);
    const float c = f.contrast / float(f.faces);
    for (auto [from, to] : {std::pair{a, b}, std::pair{b, a}}) {
      const std::int64_t e = at[from]++;
      g.neighbour[e] = to, g.faces[e] = f.faces, g.contrast[e] = c;
    }
  }
  g.region = std::move(region);
  return g;
}

void merge_coarse(RegionGraph& g, double q, std::array<float, 2> range) {
  if (!(q > 0)) throw Error("region graph: the coarse Q must be positive");
  if (!(range[1] > range[0])) throw Error("region graph: the coarse value range must be increasing");
  const std::size_t R = g.regions();
  const double scale = 255.0 / (double(range[1]) - double(range[0]));
  std::vector<double> mean(R), size(R);
  double voxels = 0;
  for (std::size_t r = 0; r < R; ++r) {
    mean[r] = std::clamp((g.mean[r] - range[0]) * scale, 0.0, 255.0);
    voxels += size[r] = g.size[r];
  }
  struct Edge {
    double key;
    std::int32_t a, b;
  };
  std::vector<Edge> edges;
  for (std::size_t r = 0; r < R; ++r)
    for (std::int64_t e = g.start[r]; e < g.start[r + 1]; ++e)
      if (std::size_t(g.neighbour[e]) > r)
        edges.push_back({std::abs(mean[r] - mean[g.neighbour[e]]), std::int32_t(r), g.neighbour[e]});
  std::sort(edges.begin(), edges.end(), [](const Edge& x, const Edge& y) {
    return x.key != y.key ? x.key < y.key : (x.a != y.a ? x.a < y.a : x.b < y.b);
  });
  std::vector<std::int32_t> parent(R);
  for (std::size_t r = 0; r < R; ++r) parent[r] = std::int32_t(r);
  auto find = [&](std::int32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const Edge& e : edges) {
    std::int32_t a = find(e.a), b = find(e.b);
    if (a == b || size[a] == 0 || size[b] == 0) continue;
    const double d = mean[a] - mean[b];
    if (d * d > srm_b2(size[a], q, voxels) + srm_b2(size[b], q, voxels)) continue;
    if (size[a] < size[b]) std::swap(a, b);
    mean[a] = (mean[a] * size[a] + mean[b] * size[b]) / (size[a] + size[b]);
    size[a] += size[b];
    parent[b] = a;
  }
  g.coarse.assign(R, -1);
  std::vector<std::int32_t> index(R, -1);
  std::int32_t count = 0;
  for (std::size_t r = 0; r < R; ++r) {
    const std::int32_t root = find(std::int32_t(r));
    if (index[root] < 0) index[root] = count++;
    g.coarse[r] = index[root];
  }
  g.coarse_regions = std::size_t(count);
}

RandomWalkResult random_walk(const RegionGraph& g, const std::vector<RegionVote>& votes,
                             const std::vector<ClassModel>& models, const std::vector<double>& context,
                             const RandomWalkParams& p) {
  const std::size_t R = g.regions();
  const int m = int(models.size());
  if (m < 1) throw Error("random walk: no classes");
  if (votes.empty()) throw Error("random walk: no votes (no click hit the volume)");
  if (!(p.beta > 0)) throw Error("random walk: beta must be positive");
  if (!(p.prior > 0)) throw Error("random walk: the prior weight must be positive");
  if (!(p.tolerance > 0)) throw Error("random walk: the tolerance must be positive");
  if (!context.empty() && context.size() != R * std::size_t(m))
    throw Error("random walk: the context needs one weight per region and class");
  for (const RegionVote& v : votes) {
    if (v.region < 0 || std::size_t(v.region) >= R) throw Error("random walk: a vote names no region");
    if (v.column < 0 || v.column >= m) throw Error("random walk: a vote names no class");
    if (!(v.weight >= 0) || !std::isfinite(v.weight)) throw Error("random walk: vote weights must be finite and >= 0");
  }

  // Boundary regions: their vote weight per class.
  std::vector<std::int32_t> row(R, -1);  // >= 0: unknown row; -2 - b: boundary b
  std::vector<double> fixed;             // boundary rows x m: class shares
  std::vector<std::int32_t> boundary;
  {
    std::vector<RegionVote> sorted(votes);
    std::sort(sorted.begin(), sorted.end(), [](const RegionVote& a, const RegionVote& b) { return a.region < b.region; });
    for (std::size_t i = 0; i < sorted.size();) {
      std::size_t j = i;
      std::vector<double> share(m, 0.0);
      double total = 0;
      for (; j < sorted.size() && sorted[j].region == sorted[i].region; ++j)
        share[sorted[j].column] += sorted[j].weight, total += sorted[j].weight;
      if (total > 0) {
        row[sorted[i].region] = -2 - std::int32_t(boundary.size());
        boundary.push_back(sorted[i].region);
        fixed.insert(fixed.end(), share.begin(), share.end());  // normalised with the class fit below
      }
      i = j;
    }
  }
  if (boundary.empty()) throw Error("random walk: all votes have zero weight");

  // The contrast scale: the median contrast over the faces.
  std::vector<std::pair<float, std::uint32_t>> c;
  c.reserve(g.neighbour.size() / 2);
  std::uint64_t total_faces = 0;
  for (std::size_t r = 0; r < R; ++r)
    for (std::int64_t e = g.start[r]; e < g.start[r + 1]; ++e)
      if (std::size_t(g.neighbour[e]) > r) c.push_back({g.contrast[e], g.faces[e]}), total_faces += g.faces[e];
  std::sort(c.begin(), c.end());
  double s = 0;
  std::uint64_t acc = 0;
  for (const auto& [ce, fe] : c)
    if ((acc += fe) * 2 >= total_faces) {
      s = ce;
      break;
    }
  s = std::max(s, 1e-6);
  const double scale = 1.0 / (p.beta * s);

  // Class likelihood of each region's mean times its context weight, normalised over the
  // classes (in log space). The likelihood is a Cauchy's, not a Gaussian's: a region far from
  // every model (partial-volume voxels between air and fat) then weighs the classes nearly
  // alike and takes its class from its neighbours, where a Gaussian hands it to the widest
  // model (bone) -- on the leg CT 49,000 voxels of the skin's surface were labeled bone.
  auto prior_of = [&](std::size_t r, double* out) {
    double best = -std::numeric_limits<double>::infinity();
    for (int k = 0; k < m; ++k) {
      const double var = models[k].sd * models[k].sd + s * s, d = g.mean[r] - models[k].mean;
      out[k] = -std::log1p(d * d / var) - 0.5 * std::log(var) + (context.empty() ? 0.0 : std::log(context[r * m + k]));
      best = std::max(best, out[k]);
    }
    double sum = 0;
    for (int k = 0; k < m; ++k) sum += out[k] = std::exp(out[k] - best);
    for (int k = 0; k < m; ++k) out[k] /= sum;
  };

  // A region voted by several classes goes to the one whose votes and model together fit it
  // best, not to the heaviest votes alone: a liver region of 29,370 voxels that had merged with
  // a corner of bowel took four `other` corrections' samples there, outweighed the liver's two
  // clicks and went to `other` whole (liver 0.88 -> 0.001). A region voted by one class keeps it.
  std::vector<double> pr(m);
  for (std::size_t b = 0; b < boundary.size(); ++b) {
    prior_of(boundary[b], pr.data());
    double* x = &fixed[b * m];
    double sum = 0;
    for (int k = 0; k < m; ++k) sum += x[k] *= pr[k];
    for (int k = 0; k < m; ++k) x[k] /= sum;
  }

  int unknowns = 0;
  for (std::size_t r = 0; r < R; ++r)
    if (row[r] == -1 && g.size[r] > 0) row[r] = unknowns++;
  detail::Laplacian L;
  L.diagonal.assign(unknowns, 0.0);
  L.start.assign(unknowns + 1, 0);
  std::vector<double> rhs(std::size_t(unknowns) * m, 0.0);
  for (std::size_t r = 0; r < R; ++r) {
    const int u = row[r];
    if (u < 0) continue;
    prior_of(r, pr.data());
    const double lam = p.prior * g.size[r];
    L.diagonal[u] = lam;
    for (int k = 0; k < m; ++k) rhs[std::size_t(u) * m + k] = lam * pr[k];
    for (std::int64_t e = g.start[r]; e < g.start[r + 1]; ++e) {
      const double ce = g.contrast[e] * scale, w = g.faces[e] * std::exp(-ce * ce);
      const std::int32_t other = row[g.neighbour[e]];
      L.diagonal[u] += w;
      if (other >= 0) {
        L.column.push_back(other), L.weight.push_back(w);
      } else if (other <= -2) {
        const double* x = &fixed[std::size_t(-2 - other) * m];
        for (int k = 0; k < m; ++k) rhs[std::size_t(u) * m + k] += w * x[k];
      }
    }
    L.start[u + 1] = int(L.column.size());
  }

  RandomWalkResult res;
  res.boundary_regions = boundary.size();
  res.winner.assign(R, -1);
  res.probability.assign(R, 0.0f);
  detail::BlockCgScratch scratch;
  if (unknowns > 0) {
    const detail::BlockCgResult cg = detail::block_cg(L, rhs, m, p.tolerance, scratch);
    if (!cg.converged) throw Error("random walk: the conjugate gradient solve did not converge");
  }
  for (std::size_t r = 0; r < R; ++r) {
    const double* x = row[r] >= 0 ? &scratch.x[std::size_t(row[r]) * m]
                                  : row[r] <= -2 ? &fixed[std::size_t(-2 - row[r]) * m] : nullptr;
    if (!x) continue;
    int best = 0;
    double sum = 0;
    for (int k = 0; k < m; ++k) {
      sum += std::max(x[k], 0.0);
      if (x[k] > x[best]) best = k;
    }
    res.winner[r] = best;
    res.probability[r] = sum > 0 ? float(std::max(x[best], 0.0) / sum) : 0.0f;
  }
  return res;
}

}  // namespace sinew
