#pragma once
// Seeded statistical region merging (Nock, Nielsen 2004) in 3D: every voxel starts as a
// region; 6-neighbour edges are visited in increasing order of their larger channel
// difference (scalar value, gradient magnitude; both quantised to g = 256 levels) and two
// regions merge when the SRM predicate holds on both channels. Seeds carry region ids:
// regions with different ids never merge, a merge with one seeded region takes its id.
#include <sinew/memory.h>
#include <sinew/volume.h>

#include <array>
#include <cstdint>
#include <utility>
#include <vector>

namespace sinew {

struct Seed {
  std::int64_t voxel;  // linear index, x fastest
  int region;          // 1..255
};

struct RegionMergingParams {
  // SRM complexity: larger Q, more and smaller regions. With g = 256 CT levels, Q = 32 lets
  // 1,000-voxel regions 60 levels apart merge (fat into skin); 1,024 measured best on the
  // limb phantom (tests/python/test_classification.py).
  double q = 1024;
  bool fill_unseeded = false;   // give unseeded regions the id of their most similar neighbour
  std::size_t edge_buffer = 0;  // edges held at once (0: one per voxel); fewer means more passes
};

struct RegionMergingResult {
  VoxelVector<std::uint8_t> labels;  // per voxel: region id or 0 (unclassified)
  std::size_t merges = 0;
  std::size_t regions = 0;           // regions left (NaN voxels excluded)
  std::size_t passes = 0;            // scans over the voxels to enumerate sorted edges
  std::size_t bytes = 0;             // peak working memory, channels included
};

// The SRM merge predicate for one channel: (m1 - m2)^2 <= b^2(n1) + b^2(n2), with
// b^2(n) = g^2 / (2 Q n) (min(g, n) ln(1 + n) + 2 ln(6 N)) and N the voxel count.
double srm_b2(double n, double q, double voxels, double g = 256);

class RegionMerging {
 public:
  // Quantises the volume once (values linearly from [value_low, value_high], gradient
  // magnitude by central differences of the quantised values); value_low >= value_high
  // takes the finite value range. NaN voxels never merge and stay 0.
  RegionMerging(const Volume& volume, float value_low = 0, float value_high = 0);

  // Throws on a seed outside the volume, an id outside 1..255, or a voxel seeded with two
  // ids (a NaN voxel too); a seed on a NaN voxel is then dropped.
  RegionMergingResult run(const std::vector<Seed>& seeds, const RegionMergingParams& params = {}) const;
  // Seeds as a label volume (one id per voxel, 0: no seed), e.g. a previous run's labels.
  RegionMergingResult run_from_labels(VoxelVector<std::uint8_t> seed_labels, const RegionMergingParams& params = {}) const;
  // Unseeded merging at params.q (fill_unseeded ignored): the partition as a region index per
  // voxel (0..count-1, -1 on NaN voxels) and the count. The union-find array becomes the
  // result, so the peak memory is run()'s.
  std::pair<VoxelVector<std::int32_t>, std::size_t> partition(const RegionMergingParams& params = {}) const;

  const VoxelVector<std::uint8_t>& value_channel() const { return value_; }
  const VoxelVector<std::uint8_t>& gradient_channel() const { return gradient_; }
  std::array<float, 2> value_range() const { return {low_, high_}; }

 private:
  // The merging itself: labels seeded in, final labels out; `parent` receives the union-find
  // forest (a root holds -size, others a parent).
  RegionMergingResult merge(VoxelVector<std::uint8_t> labels, const RegionMergingParams& params,
                            VoxelVector<std::int32_t>& parent) const;
  template <typename F>
  std::size_t for_each_sorted_edge(std::uint32_t* buffer, std::size_t cap, F&& visit) const;
  template <typename F>
  void for_slice_edges(std::int64_t k, F&& fn) const;  // fn(voxel, axis, key) per edge of slice k

  std::array<std::int64_t, 3> dims_;
  std::size_t n_;
  float low_, high_;
  VoxelVector<std::uint8_t> value_, gradient_;
  std::vector<bool> nan_;  // empty when the volume has no NaN
  std::array<std::size_t, 256> counts_{};  // edges per key
  std::vector<std::size_t> slice_counts_;    // edges per (z slice, key)
};

}  // namespace sinew
