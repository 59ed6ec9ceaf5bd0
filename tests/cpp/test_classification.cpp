#include <sinew/classification.h>
#include <sinew/error.h>

#include <gtest/gtest.h>

#include <random>

using namespace sinew;

namespace {

// A ball of "bone" (600) in "tissue" (100), noisy, in a 24^3 volume.
std::shared_ptr<Volume> ball_volume() {
  auto v = std::make_shared<Volume>(std::array<std::int64_t, 3>{24, 24, 24});
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0, 10);
  for (std::int64_t k = 0; k < 24; ++k)
    for (std::int64_t j = 0; j < 24; ++j)
      for (std::int64_t i = 0; i < 24; ++i) {
        const double r2 = (i - 12) * (i - 12) + (j - 12) * (j - 12) + (k - 12) * (k - 12);
        v->values[v->index(i, j, k)] = (r2 < 36 ? 600.0f : 100.0f) + noise(rng);
      }
  return v;
}

TransferFunction tissue_bone_tf() {
  return TransferFunction(0, 1000, {{0.0f, {0.8f, 0.2f, 0.2f, 0.05f}}, {0.3f, {0.8f, 0.2f, 0.2f, 0.05f}},
                                    {0.5f, {0.9f, 0.9f, 0.8f, 0.8f}}, {1.0f, {0.9f, 0.9f, 0.8f, 0.8f}}});
}

std::vector<Ray> along_x(double y, double z) {
  std::vector<Ray> rays;
  for (double dy : {-0.5, 0.0, 0.5}) rays.push_back({{-5, y + dy, z}, {1, 0, 0}});
  return rays;
}

}  // namespace

TEST(Classification, MarksOfTwoRegionsClassifyTheBall) {
  ClassificationParams paper;  // the paper's method: one labeled point per ray
  paper.method = ClassificationMethod::SeededMerging;
  Classification c(ball_volume(), {1, 2}, paper);
  const int tf = c.add_transfer_function(tissue_bone_tf());
  // Region 2 (bone): rays through the centre. Region 1 (tissue): rays past the ball.
  const MarkSummary bone = c.add_mark(2, along_x(12, 12), tf);
  EXPECT_EQ(bone.rays_hit, 3u);
  EXPECT_GT(bone.unlabeled_points, 0u);
  c.add_mark(1, along_x(3, 3), tf);
  const ClassificationResult r = c.run();
  ASSERT_EQ(r.labels.size(), 24u * 24u * 24u);
  auto at = [&](int i, int j, int k) { return int(r.labels[(k * 24 + j) * 24 + i]); };
  EXPECT_EQ(at(12, 12, 12), 2);
  EXPECT_EQ(at(12, 12, 16), 2);
  EXPECT_EQ(at(2, 20, 5), 1);
  EXPECT_GT(r.seeds_per_region.at(1), 0u);
  EXPECT_GT(r.seeds_per_region.at(2), 0u);
  EXPECT_EQ(r.labeled_points, 6u);
  // Incremental: one more mark, a re-run uses all three.
  c.add_mark(1, along_x(20, 20), tf);
  const ClassificationResult r2 = c.run();
  EXPECT_EQ(r2.labeled_points, 9u);
  EXPECT_GE(r2.unlabeled_points, r.unlabeled_points);
}

TEST(Classification, BadInputGivesClearErrors) {
  Classification c(ball_volume(), {1, 2});
  EXPECT_THROW(c.run(), Error);  // no marks
  const int tf = c.add_transfer_function(tissue_bone_tf());
  EXPECT_THROW(c.add_mark(3, along_x(12, 12), tf), Error);  // unknown region
  EXPECT_THROW(c.add_mark(1, along_x(12, 12), 5), Error);   // unknown transfer function
  EXPECT_THROW(c.add_mark(1, {{{-5, 100, 100}, {1, 0, 0}}}, tf), Error);  // misses
  const int clear = c.add_transfer_function(TransferFunction(0, 1000, {{0.0f, {1, 1, 1, 0}}}));
  EXPECT_THROW(c.add_mark(1, along_x(12, 12), clear), Error);  // sees nothing
  EXPECT_EQ(c.mark_count(), 0u);
  c.add_mark(1, along_x(3, 3), tf);
  EXPECT_THROW(c.run(), Error);  // one region only
  EXPECT_THROW(Classification(ball_volume(), {1}), Error);
  EXPECT_THROW(Classification(ball_volume(), {1, 300}), Error);
}

TEST(Classification, CoarsePassJoinsSimilarUnseededRegionsOnly) {
  // Slabs along x: A (100) and C (600) are marked; B (140) is close to A, D (1000) is far
  // from everything. Neither B nor D has a seed.
  auto v = std::make_shared<Volume>(std::array<std::int64_t, 3>{24, 24, 24});
  const float slab[4] = {100, 140, 600, 1000};
  for (std::int64_t k = 0; k < 24; ++k)
    for (std::int64_t j = 0; j < 24; ++j)
      for (std::int64_t i = 0; i < 24; ++i) v->values[v->index(i, j, k)] = slab[i / 6];
  auto run = [&](double coarse_q, bool fill) {
    ClassificationParams p;
    p.method = ClassificationMethod::SeededMerging;
    p.coarse_q = coarse_q;
    p.merging.fill_unseeded = fill;
    Classification c(v, {1, 2}, p);
    const int tf = c.add_transfer_function(tissue_bone_tf());
    c.add_mark(1, {{{2, -5, 12}, {0, 1, 0}}}, tf);
    c.add_mark(2, {{{14, -5, 12}, {0, 1, 0}}}, tf);
    const ClassificationResult r = c.run();
    return std::array<int, 4>{r.labels[v->index(2, 12, 12)], r.labels[v->index(8, 12, 12)],
                              r.labels[v->index(14, 12, 12)], r.labels[v->index(20, 12, 12)]};
  };
  EXPECT_EQ(run(0, false), (std::array<int, 4>{1, 0, 2, 0}));   // the fine scale keeps B apart
  EXPECT_EQ(run(32, false), (std::array<int, 4>{1, 1, 2, 0}));  // coarser: B joins A, D stays out
  EXPECT_EQ(run(32, true), (std::array<int, 4>{1, 1, 2, 2}));   // the flood still fills D
  ClassificationParams bad;
  bad.method = ClassificationMethod::SeededMerging;
  bad.coarse_q = -1;
  Classification c(v, {1, 2}, bad);
  const int tf = c.add_transfer_function(tissue_bone_tf());
  c.add_mark(1, {{{2, -5, 12}, {0, 1, 0}}}, tf);
  c.add_mark(2, {{{14, -5, 12}, {0, 1, 0}}}, tf);
  EXPECT_THROW(c.run(), Error);
}
