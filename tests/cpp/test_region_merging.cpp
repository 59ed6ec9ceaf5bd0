#include <sinew/error.h>
#include <sinew/region_merging.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

using namespace sinew;

namespace {
// Slabs along x with the given values (one slab per entry, `width` voxels each).
Volume slabs(const std::vector<float>& values, int width, int ny = 4, int nz = 4) {
  Volume v({std::int64_t(values.size()) * width, ny, nz});
  for (std::int64_t k = 0; k < nz; ++k)
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < v.dims[0]; ++i) v.values[v.index(i, j, k)] = values[i / width];
  return v;
}
}  // namespace

TEST(RegionMerging, BoundFollowsTheSrmFormula) {
  const double g = 256, q = 32, n = 50, N = 1000;
  const double expect = g * g / (2 * q * n) * (std::min(g, n) * std::log(1 + n) + 2 * std::log(6 * N));
  EXPECT_NEAR(srm_b2(n, q, N), expect, 1e-9 * expect);
  EXPECT_LT(srm_b2(1000, q, N), srm_b2(10, q, N));  // bigger regions, tighter bound
  EXPECT_LT(srm_b2(n, 64, N), srm_b2(n, 32, N));    // larger Q, tighter bound
}

TEST(RegionMerging, QuantisesValuesAndGradient) {
  Volume v({3, 1, 1});
  v.values = {0, 100, 200};
  const RegionMerging rm(v, 0, 255);
  EXPECT_EQ(rm.value_channel(), (VoxelVector<std::uint8_t>{0, 100, 200}));
  EXPECT_EQ(rm.gradient_channel(), (VoxelVector<std::uint8_t>{100, 100, 100}));
  const RegionMerging full(v);  // the value range by default
  EXPECT_EQ(full.value_channel(), (VoxelVector<std::uint8_t>{0, 128, 255}));
}

TEST(RegionMerging, PredicateDecidesTwoVoxels) {
  // Two voxels: equal gradients, values d apart. They merge iff d^2 <= 2 b^2(1).
  const double q = 32;
  const double limit = std::sqrt(2 * srm_b2(1, q, 2));
  for (int d : {int(std::floor(limit)), int(std::floor(limit)) + 1}) {
    Volume v({2, 1, 1});
    v.values = {0, float(d)};
    const RegionMerging rm(v, 0, 255);
    RegionMergingParams p;
    p.q = q;
    const auto r = rm.run({{0, 7}}, p);
    EXPECT_EQ(r.labels[1], d <= limit ? 7 : 0) << "d = " << d << ", limit " << limit;
    EXPECT_EQ(r.regions, d <= limit ? 1u : 2u);
  }
}

TEST(RegionMerging, SeedsOfDifferentRegionsNeverMerge) {
  const Volume v = slabs({50}, 10);  // uniform: SRM alone would make one region
  const RegionMerging rm(v);
  const auto unseeded = rm.run({});
  EXPECT_EQ(unseeded.regions, 1u);
  const auto r = rm.run({{std::int64_t(v.index(0, 0, 0)), 1}, {std::int64_t(v.index(9, 3, 3)), 2}});
  EXPECT_EQ(r.labels[v.index(0, 0, 0)], 1);
  EXPECT_EQ(r.labels[v.index(9, 3, 3)], 2);
  std::size_t ones = 0, twos = 0;
  for (auto l : r.labels) ones += l == 1, twos += l == 2;
  EXPECT_EQ(ones + twos, v.voxel_count());  // every voxel joined one of the seeds
  EXPECT_GT(ones, 0u);
  EXPECT_GT(twos, 0u);
  EXPECT_EQ(r.regions, 2u);
}

TEST(RegionMerging, UnseededRegionsStayZeroUnlessFilled) {
  const Volume v = slabs({0, 120, 240}, 6);
  const RegionMerging rm(v, 0, 255);
  const std::vector<Seed> seeds{{std::int64_t(v.index(1, 1, 1)), 3}, {std::int64_t(v.index(16, 2, 2)), 4}};
  RegionMergingParams coarse;  // small Q: each slab merges into one region
  coarse.q = 32;
  const auto r = rm.run(seeds, coarse);
  for (std::int64_t i = 0; i < 18; ++i) {
    const int expect = i < 6 ? 3 : i < 12 ? 0 : 4;
    EXPECT_EQ(r.labels[v.index(i, 2, 1)], expect) << "x = " << i;
  }
  RegionMergingParams fill = coarse;
  fill.fill_unseeded = true;
  const auto f = rm.run(seeds, fill);
  for (auto l : f.labels) EXPECT_TRUE(l == 3 || l == 4);
  for (std::int64_t i = 0; i < 6; ++i) EXPECT_EQ(f.labels[v.index(i, 0, 0)], 3);
  for (std::int64_t i = 12; i < 18; ++i) EXPECT_EQ(f.labels[v.index(i, 0, 0)], 4);
}

TEST(RegionMerging, SmallEdgeBufferGivesTheSameLabels) {
  // Noisy two-tissue volume: the edge order must not depend on how edges are buffered.
  Volume v({20, 16, 12});
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0, 8);
  for (std::int64_t k = 0; k < 12; ++k)
    for (std::int64_t j = 0; j < 16; ++j)
      for (std::int64_t i = 0; i < 20; ++i) v.values[v.index(i, j, k)] = (i < 9 ? 60.0f : 160.0f) + noise(rng);
  const RegionMerging rm(v, 0, 255);
  const std::vector<Seed> seeds{{std::int64_t(v.index(2, 8, 6)), 1}, {std::int64_t(v.index(17, 8, 6)), 2}};
  RegionMergingParams big, small;
  big.q = small.q = 32;
  small.edge_buffer = 100;
  const auto a = rm.run(seeds, big), b = rm.run(seeds, small);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_GT(b.passes, a.passes);
  std::size_t right = 0;
  for (std::int64_t k = 0; k < 12; ++k)
    for (std::int64_t j = 0; j < 16; ++j)
      for (std::int64_t i = 0; i < 20; ++i) right += a.labels[v.index(i, j, k)] == (i < 9 ? 1 : 2);
  EXPECT_GT(double(right) / v.voxel_count(), 0.9);
}

TEST(RegionMerging, SeedLabelVolumeActsAsItsSeeds) {
  Volume v({20, 16, 12});
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0, 8);
  for (std::size_t i = 0; i < v.voxel_count(); ++i) v.values[i] = (i % 20 < 9 ? 60.0f : 160.0f) + noise(rng);
  v.values[v.index(5, 5, 5)] = std::numeric_limits<float>::quiet_NaN();
  const RegionMerging rm(v, 0, 255);
  const std::vector<Seed> seeds{{std::int64_t(v.index(2, 8, 6)), 1}, {std::int64_t(v.index(17, 8, 6)), 2},
                                {std::int64_t(v.index(5, 5, 5)), 1}};  // a seed on the NaN voxel is dropped
  VoxelVector<std::uint8_t> labels(v.voxel_count(), 0);
  for (const Seed& s : seeds) labels[s.voxel] = std::uint8_t(s.region);
  RegionMergingParams p;
  p.q = 32;
  const auto a = rm.run(seeds, p), b = rm.run_from_labels(labels, p);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(b.labels[v.index(5, 5, 5)], 0);
  // From two seed voxels the label volume run recovers the two tissues (x < 9: 1, else 2).
  std::size_t right = 0;
  for (std::size_t i = 0; i < v.voxel_count(); ++i) right += b.labels[i] == (i % 20 < 9 ? 1 : 2);
  EXPECT_GT(double(right) / double(v.voxel_count()), 0.9);
  EXPECT_THROW(rm.run_from_labels(VoxelVector<std::uint8_t>(7, 0), p), Error);  // not one label per voxel
}

TEST(RegionMerging, NaNVoxelsStayUnclassified) {
  Volume v = slabs({10}, 8);
  v.values[v.index(3, 1, 1)] = std::numeric_limits<float>::quiet_NaN();
  const RegionMerging rm(v);
  const auto r = rm.run({{0, 5}});
  EXPECT_EQ(r.labels[v.index(3, 1, 1)], 0);
  EXPECT_EQ(r.labels[v.index(7, 3, 3)], 5);
}

TEST(RegionMerging, BadSeedsGiveClearErrors) {
  const Volume v = slabs({10}, 4);
  const RegionMerging rm(v);
  EXPECT_THROW(rm.run({{-1, 1}}), Error);
  EXPECT_THROW(rm.run({{std::int64_t(v.voxel_count()), 1}}), Error);
  EXPECT_THROW(rm.run({{0, 0}}), Error);
  EXPECT_THROW(rm.run({{0, 256}}), Error);
  EXPECT_THROW(rm.run({{0, 1}, {0, 2}}), Error);
  Volume nan_only({2, 2, 2}, std::numeric_limits<float>::quiet_NaN());
  EXPECT_THROW(RegionMerging{nan_only}, Error);
}
