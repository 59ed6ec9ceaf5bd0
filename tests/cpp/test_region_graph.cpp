#include <sinew/classification.h>
#include <sinew/error.h>
#include <sinew/region_graph.h>
#include <sinew/region_merging.h>

#include <gtest/gtest.h>

#include <random>
#include <set>

using namespace sinew;

namespace {
// Slabs along x with the given values (`width` voxels each) plus Gaussian noise.
Volume noisy_slabs(const std::vector<float>& values, int width, float noise, unsigned seed, int ny = 6, int nz = 6) {
  Volume v({std::int64_t(values.size()) * width, ny, nz});
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0, noise);
  for (std::int64_t k = 0; k < nz; ++k)
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < v.dims[0]; ++i) v.values[v.index(i, j, k)] = values[i / width] + n(rng);
  return v;
}
}  // namespace

TEST(RegionGraph, PartitionFollowsTheSlabsAndTheGraphTheirAdjacency) {
  const Volume v = noisy_slabs({0, 100, 200}, 6, 0, 1);
  const RegionMerging rm(v, 0, 255);
  auto [map, count] = rm.partition();
  // The voxels beside a boundary have a gradient of their own (one more region each side);
  // each slab's interior is one region, and the slabs differ.
  std::set<std::int32_t> all(map.begin(), map.end());
  EXPECT_EQ(all.size(), count);
  EXPECT_EQ(*all.begin(), 0);
  std::set<std::int32_t> interiors;
  for (int slab = 0; slab < 3; ++slab) {
    const std::int32_t id = map[v.index(slab * 6 + 2, 0, 0)];
    for (std::int64_t i = slab * 6 + 1; i < slab * 6 + 4; ++i)
      for (std::int64_t k = 0; k < 6; ++k) EXPECT_EQ(map[v.index(i, 5, k)], id);
    interiors.insert(id);
  }
  EXPECT_EQ(interiors.size(), 3u);
  const std::int32_t middle = map[v.index(8, 0, 0)];
  const RegionGraph g = region_graph(v, std::move(map), count);
  ASSERT_EQ(g.regions(), count);
  std::size_t voxels = 0;
  for (auto n : g.size) voxels += n;
  EXPECT_EQ(voxels, v.voxel_count());
  EXPECT_NEAR(g.mean[middle], 100.0, 1e-9);
  // Symmetric adjacency: every edge both ways with the same faces and contrast.
  for (std::size_t r = 0; r < g.regions(); ++r)
    for (std::int64_t e = g.start[r]; e < g.start[r + 1]; ++e) {
      const std::int32_t o = g.neighbour[e];
      bool back = false;
      for (std::int64_t f = g.start[o]; f < g.start[o + 1]; ++f)
        back = back || (g.neighbour[f] == std::int32_t(r) && g.faces[f] == g.faces[e] && g.contrast[f] == g.contrast[e]);
      EXPECT_TRUE(back) << r << " - " << o;
      EXPECT_GT(g.faces[e], 0u);
    }
}

TEST(RegionGraph, RandomWalkGivesEveryRegionAClassAndFollowsTheContrast) {
  // Four slabs, two tissues (0, 0, 200, 200) with noise; one vote in the first and in the last
  // slab. The unvoted slabs take the class across the weak boundary, not across the strong one.
  const Volume v = noisy_slabs({0, 0, 200, 200}, 5, 4, 3);
  const RegionMerging rm(v, -50, 250);
  auto [map, count] = rm.partition();
  const RegionGraph g = region_graph(v, std::move(map), count);
  const std::int32_t first = g.region[v.index(0, 3, 3)], last = g.region[v.index(19, 3, 3)];
  const RandomWalkResult w = random_walk(g, {{first, 0, 1.0}, {last, 1, 1.0}}, {{0, 4}, {200, 4}});
  for (std::int64_t i = 0; i < v.dims[0]; ++i)
    for (std::int64_t j = 0; j < v.dims[1]; ++j) {
      const std::int32_t r = g.region[v.index(i, j, 2)];
      ASSERT_GE(w.winner[r], 0);
      EXPECT_EQ(w.winner[r], i < 10 ? 0 : 1) << "x " << i;
      EXPECT_GT(w.probability[r], 0.5f);
    }
  EXPECT_EQ(w.boundary_regions, 2u);
  EXPECT_THROW(random_walk(g, {}, {{0, 4}}), Error);
  EXPECT_THROW(random_walk(g, {{first, 3, 1.0}}, {{0, 4}}), Error);
  RandomWalkParams bad;
  bad.prior = 0;
  EXPECT_THROW(random_walk(g, {{first, 0, 1.0}}, {{0, 4}}, {}, bad), Error);
  EXPECT_THROW(random_walk(g, {{first, 0, 1.0}}, {{0, 4}}, {1.0, 2.0}), Error);  // context of the wrong size
}

TEST(RegionGraph, ClassificationLabelsEveryVoxelFromRaysOfTwoRegions) {
  auto v = std::make_shared<Volume>(noisy_slabs({0, 0, 200, 200}, 5, 4, 5));
  TransferFunction tf(-50, 250, {{0.0f, {1, 0, 0, 0.5f}}, {1.0f, {0, 0, 1, 0.5f}}});
  Classification c(v, {1, 2});
  const int t = c.add_transfer_function(tf);
  c.add_mark(1, {{{-2, 3, 3}, {1, 0, 0}}}, t);   // enters the low slabs from -x
  c.add_mark(2, {{{22, 3, 3}, {-1, 0, 0}}}, t);  // enters the high slabs from +x
  const ClassificationResult r = c.run();
  EXPECT_EQ(r.unclassified_voxels, 0u);
  for (std::int64_t i = 0; i < v->dims[0]; ++i) {
    EXPECT_EQ(r.labels[v->index(i, 1, 4)], i < 10 ? 1 : 2) << "x " << i;
    EXPECT_GT(r.confidence[v->index(i, 1, 4)], 128);
  }
}

TEST(RaySampling, VisibleSamplesAreTheOnesCarryingTheComposite) {
  // A faint slab (alpha 0.01 per voxel) in front of an opaque one (0.9): the ray samples both,
  // the visible samples (half of the composite) all lie in the opaque slab.
  Volume v({40, 3, 3});
  for (std::int64_t k = 0; k < 3; ++k)
    for (std::int64_t j = 0; j < 3; ++j)
      for (std::int64_t i = 0; i < 40; ++i) v.values[v.index(i, j, k)] = i < 20 ? 0.0f : 1.0f;
  TransferFunction tf(0, 1, {{0.0f, {1, 1, 0, 0.01f}}, {0.5f, {1, 1, 0, 0.01f}}, {0.51f, {1, 1, 1, 0.9f}},
                             {1.0f, {1, 1, 1, 0.9f}}});
  const RayResult r = sample_ray(v, tf, {{-1, 1, 1}, {1, 0, 0}});
  const std::vector<int> seen = visible_samples(r, 0.5f);
  ASSERT_FALSE(seen.empty());
  double carried = 0;
  for (int i : seen) {
    EXPECT_GE(r.samples[i].voxel % 40, 20) << "sample " << i;
    carried += r.samples[i].weight;
  }
  EXPECT_GE(carried, 0.5 * r.observed[3] - 1e-6);
  EXPECT_LT(r.samples.front().voxel % 40, 20);  // the faint slab was sampled
}

TEST(RegionGraph, CoarseMergingJoinsRegionsOfOneTissueOnly) {
  // Two tissues (0 and 200) in noisy slabs, cut finely: the coarse merging of the graph gives
  // each tissue's regions one coarse region, and the two tissues two.
  const Volume v = noisy_slabs({0, 0, 200, 200}, 5, 6, 9, 12, 12);
  const RegionMerging rm(v, -50, 250);
  RegionMergingParams fine;
  fine.q = 65536;
  auto [map, count] = rm.partition(fine);
  RegionGraph g = region_graph(v, std::move(map), count);
  ASSERT_GT(g.regions(), 4u);
  merge_coarse(g, 64, {-50, 250});
  EXPECT_EQ(g.coarse_regions, 2u);
  for (std::int64_t i = 0; i < v.dims[0]; ++i)
    EXPECT_EQ(g.coarse[g.region[v.index(i, 5, 5)]], g.coarse[g.region[v.index(i < 10 ? 0 : 19, 0, 0)]]) << i;
  EXPECT_NE(g.coarse[g.region[v.index(0, 0, 0)]], g.coarse[g.region[v.index(19, 0, 0)]]);
  EXPECT_THROW(merge_coarse(g, 0, {-50, 250}), Error);
}

TEST(RegionGraph, ARegionFarFromEveryModelTakesItsNeighboursClassNotTheWidestModels) {
  // Air - surface - fat - bone: the surface region holds partial-volume voxels between air and
  // fat, far from every class model; bone's model is wide (cortex and marrow). The surface must
  // take the class of a neighbour, not bone's (a Gaussian likelihood gives it bone).
  RegionGraph g;
  g.size = {1000, 200, 1000, 1000};
  g.mean = {-1000, -500, -100, 700};
  g.start = {0, 1, 3, 5, 6};
  g.neighbour = {1, 0, 2, 1, 3, 2};
  g.faces = {10, 10, 10, 10, 100, 100};
  g.contrast.assign(6, 100.0f);
  const RandomWalkResult w = random_walk(g, {{0, 0, 1.0}, {2, 1, 1.0}, {3, 2, 1.0}}, {{-1000, 10}, {-100, 15}, {700, 400}});
  EXPECT_NE(w.winner[1], 2);
  EXPECT_GE(w.winner[1], 0);
}

TEST(RegionGraph, ARegionVotedByTwoClassesGoesToTheOneItsValueFitsNotTheHeavierVotes) {
  // A liver region (mean 48) that also holds a corner of bowel: the liver's click puts 1 of
  // vote weight in it, bowel corrections 3. It goes to the liver, whose model fits its value; a
  // region that only bowel clicks vote in stays bowel, whatever its value.
  RegionGraph g;
  g.size = {1000, 1000, 500};
  g.mean = {48, 0, 48};
  g.start = {0, 1, 3, 4};
  g.neighbour = {1, 0, 2, 1};
  g.faces = {10, 10, 10, 10};
  g.contrast.assign(4, 2.0f);
  const std::vector<ClassModel> models = {{50, 5}, {0, 10}};  // liver, bowel
  const RandomWalkResult w = random_walk(g, {{0, 0, 1.0}, {0, 1, 3.0}, {1, 1, 1.0}, {2, 1, 1.0}}, models);
  EXPECT_EQ(w.winner[0], 0);
  EXPECT_EQ(w.winner[1], 1);
  EXPECT_EQ(w.winner[2], 1);
  EXPECT_FLOAT_EQ(w.probability[2], 1.0f);
}
