#include <sinew/error.h>
#include <sinew/harmonic.h>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <random>
#include <set>

using namespace sinew;

namespace {

struct Problem {
  Eigen::MatrixXd XL, XU;
  std::vector<int> ids;
};

Problem random_problem(int l, int u, int classes, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  Problem p{Eigen::MatrixXd(l, 3), Eigen::MatrixXd(u, 3), {}};
  for (int i = 0; i < l; ++i) {
    p.ids.push_back(10 + 5 * (i % classes));  // ids 10, 15, 20 ...
    for (int a = 0; a < 3; ++a) p.XL(i, a) = U(rng);
  }
  for (int j = 0; j < u; ++j)
    for (int a = 0; a < 3; ++a) p.XU(j, a) = U(rng);
  return p;
}

// The harmonic solution by a direct dense solve, over a graph given by its edge set.
Eigen::MatrixXd direct_solve(const Problem& p, double sigma, const std::set<std::pair<int, int>>& edges,
                             const Eigen::MatrixXd& fl) {
  const int l = int(p.XL.rows()), n = l + int(p.XU.rows());
  Eigen::MatrixXd X(n, 3);
  X << p.XL, p.XU;
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(n, n);
  for (auto [i, j] : edges) W(i, j) = W(j, i) = std::exp(-(X.row(i) - X.row(j)).squaredNorm() / (sigma * sigma));
  const Eigen::VectorXd D = W.rowwise().sum();
  const int u = n - l;
  Eigen::MatrixXd Luu = -W.bottomRightCorner(u, u);
  Luu.diagonal() += D.tail(u);
  return Luu.fullPivLu().solve(W.bottomLeftCorner(u, l) * fl);
}

std::set<std::pair<int, int>> complete_graph(int n) {
  std::set<std::pair<int, int>> e;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) e.insert({i, j});
  return e;
}

Eigen::MatrixXd one_hot(const std::vector<int>& ids, const std::vector<int>& classes) {
  Eigen::MatrixXd f = Eigen::MatrixXd::Zero(ids.size(), classes.size());
  for (std::size_t i = 0; i < ids.size(); ++i)
    f(i, std::find(classes.begin(), classes.end(), ids[i]) - classes.begin()) = 1;
  return f;
}

}  // namespace

TEST(Harmonic, DenseMulticlassMatchesDirectSolve) {
  const Problem p = random_problem(9, 25, 3, 1);
  HarmonicParams hp;
  hp.sigma = 0.3;
  const HarmonicResult r = harmonic_classify(p.XL, p.ids, p.XU, hp);
  EXPECT_TRUE(r.dense);
  EXPECT_EQ(r.classes, (std::vector<int>{10, 15, 20}));
  const Eigen::MatrixXd ref = direct_solve(p, 0.3, complete_graph(34), one_hot(p.ids, r.classes));
  EXPECT_LT((r.harmonic - ref).cwiseAbs().maxCoeff(), 1e-9);
  // Harmonic class scores of a connected graph sum to one per point.
  for (int j = 0; j < 25; ++j) EXPECT_NEAR(r.harmonic.row(j).sum(), 1.0, 1e-9);
}

TEST(Harmonic, DuplicatePointsGiveTheSolutionOfTheFullGraph) {
  // Each unlabeled colour three times: merged into nodes with multiplicity, the harmonic
  // values must equal the direct solve over all copies.
  Problem p = random_problem(6, 10, 2, 6);
  Eigen::MatrixXd XU(30, 3);
  for (int j = 0; j < 30; ++j) XU.row(j) = p.XU.row(j % 10);
  p.XU = XU;
  HarmonicParams hp;
  hp.sigma = 0.3;
  const HarmonicResult r = harmonic_classify(p.XL, p.ids, p.XU, hp);
  const Eigen::MatrixXd ref = direct_solve(p, 0.3, complete_graph(36), one_hot(p.ids, r.classes));
  EXPECT_LT((r.harmonic - ref).cwiseAbs().maxCoeff(), 1e-9);
  // The kNN graph: copies do not form their own components.
  hp.dense_max = 0;
  hp.knn = 2;
  const HarmonicResult s = harmonic_classify(p.XL, p.ids, p.XU, hp);
  for (bool reached : s.reached) EXPECT_TRUE(reached);
}

TEST(Harmonic, PaperModeMatchesDirectSolveAndAppliesTheta) {
  const Problem p = random_problem(9, 25, 3, 2);
  HarmonicParams hp;
  hp.mode = HarmonicParams::Mode::Paper;
  hp.sigma = 0.3;
  hp.theta = 0.2;
  const HarmonicResult r = harmonic_classify(p.XL, p.ids, p.XU, hp);
  Eigen::MatrixXd fl(9, 1);
  for (int i = 0; i < 9; ++i) fl(i, 0) = 1 + i % 3;  // region index j in 1..m
  const Eigen::MatrixXd ref = direct_solve(p, 0.3, complete_graph(34), fl);
  ASSERT_EQ(r.harmonic.cols(), 1);
  EXPECT_LT((r.harmonic - ref).cwiseAbs().maxCoeff(), 1e-9);
  for (int j = 0; j < 25; ++j) {
    const double f = ref(j, 0);
    const long k = std::lround(f);
    const int expect = std::abs(f - k) < 0.2 && k >= 1 && k <= 3 ? r.classes[k - 1] : 0;
    EXPECT_EQ(r.labels[j], expect) << "f_u = " << f;
  }
}

TEST(Harmonic, SparseCompleteGraphMatchesDense) {
  const Problem p = random_problem(8, 30, 2, 3);
  HarmonicParams hp;
  hp.sigma = 0.4;
  hp.dense_max = 0;
  hp.knn = 37;  // every other point: the complete graph through the sparse path
  hp.tolerance = 1e-12;
  const HarmonicResult r = harmonic_classify(p.XL, p.ids, p.XU, hp);
  EXPECT_FALSE(r.dense);
  EXPECT_EQ(r.edges, 38u * 37u / 2u);
  const Eigen::MatrixXd ref = direct_solve(p, 0.4, complete_graph(38), one_hot(p.ids, r.classes));
  EXPECT_LT((r.harmonic - ref).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Harmonic, SparseKnnGraphMatchesDirectSolveOnTheSameGraph) {
  const Problem p = random_problem(12, 200, 3, 4);
  HarmonicParams hp;
  hp.sigma = 0.2;
  hp.dense_max = 0;
  hp.knn = 6;
  hp.tolerance = 1e-12;
  const HarmonicResult r = harmonic_classify(p.XL, p.ids, p.XU, hp);
  // The symmetrised k-nearest-neighbour graph by brute force.
  const int n = 212;
  Eigen::MatrixXd X(n, 3);
  X << p.XL, p.XU;
  std::set<std::pair<int, int>> edges;
  for (int i = 0; i < n; ++i) {
    std::vector<std::pair<double, int>> d;
    for (int j = 0; j < n; ++j)
      if (j != i) d.emplace_back((X.row(i) - X.row(j)).squaredNorm(), j);
    std::sort(d.begin(), d.end());
    for (int k = 0; k < 6; ++k) edges.insert({std::min(i, d[k].second), std::max(i, d[k].second)});
  }
  EXPECT_EQ(r.edges, edges.size());
  ASSERT_TRUE(std::all_of(r.reached.begin(), r.reached.end(), [](bool b) { return b; }));
  const Eigen::MatrixXd ref = direct_solve(p, 0.2, edges, one_hot(p.ids, r.classes));
  EXPECT_LT((r.harmonic - ref).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(Harmonic, KNearestMatchesBruteForce) {
  const Problem p = random_problem(1, 300, 1, 5);
  const auto nb = k_nearest(p.XU, 5);
  ASSERT_EQ(nb.size(), 300u * 5u);
  for (int i = 0; i < 300; ++i) {
    std::vector<std::pair<double, int>> d;
    for (int j = 0; j < 300; ++j)
      if (j != i) d.emplace_back((p.XU.row(i) - p.XU.row(j)).squaredNorm(), j);
    std::sort(d.begin(), d.end());
    for (int k = 0; k < 5; ++k) EXPECT_EQ(nb[std::size_t(i) * 5 + k], d[k].second);
  }
}

TEST(Harmonic, SeparatedClustersTakeTheirLabelInBothModes) {
  // Labeled: red-ish region 1, blue-ish region 2; unlabeled copies near each.
  Eigen::MatrixXd XL(4, 3), XU(4, 3);
  XL << 0.9, 0.1, 0.1, 0.85, 0.12, 0.1, 0.1, 0.1, 0.9, 0.12, 0.1, 0.85;
  XU << 0.88, 0.1, 0.1, 0.87, 0.11, 0.12, 0.1, 0.12, 0.88, 0.11, 0.1, 0.87;
  for (auto mode : {HarmonicParams::Mode::Paper, HarmonicParams::Mode::Multiclass}) {
    HarmonicParams hp;
    hp.mode = mode;
    const HarmonicResult r = harmonic_classify(XL, {1, 1, 2, 2}, XU, hp);
    EXPECT_EQ(r.labels, (std::vector<int>{1, 1, 2, 2}));
  }
}

TEST(Harmonic, MidwayPointIsLeftOutByMulticlassButTakesTheMiddleIndexInPaperMode) {
  // Three regions along a line; a point halfway between regions 1 and 3 (far from 2).
  Eigen::MatrixXd XL(3, 3), XU(1, 3);
  XL << 0, 0, 0, 0, 1, 0, 1, 0, 0;
  XU << 0.5, 0, 0;
  HarmonicParams hp;
  hp.sigma = 0.5;
  hp.class_mass_normalisation = false;
  const HarmonicResult multi = harmonic_classify(XL, {1, 2, 3}, XU, hp);
  EXPECT_EQ(multi.labels[0], 0);
  hp.mode = HarmonicParams::Mode::Paper;
  const HarmonicResult paper = harmonic_classify(XL, {1, 2, 3}, XU, hp);
  // The scalar labels average 1 and 3 to 2: the paper's conservative theta keeps it.
  EXPECT_NEAR(paper.harmonic(0, 0), 2.0, 0.2);
}

TEST(Harmonic, ComponentsWithoutLabeledPointsStayUnlabeled) {
  Eigen::MatrixXd XL(2, 3), XU(3, 3);
  XL << 0, 0, 0, 0.1, 0, 0;
  XU << 0.05, 0, 0, 50, 50, 50, 50.01, 50, 50;  // far away: weights underflow to zero
  for (int dense_max : {1000, 0}) {
    HarmonicParams hp;
    hp.dense_max = dense_max;
    hp.knn = 2;
    const HarmonicResult r = harmonic_classify(XL, {1, 2}, XU, hp);
    EXPECT_TRUE(r.reached[0]);
    EXPECT_FALSE(r.reached[1]);
    EXPECT_FALSE(r.reached[2]);
    EXPECT_EQ(r.labels[1], 0);
    EXPECT_EQ(r.labels[2], 0);
  }
}

TEST(Harmonic, NoReachedPointAfterAnOrdinarySolveOnTheSameThread) {
  // The solver keeps its scratch between calls: a call whose unlabeled points are all cut
  // off from the labeled ones must not see the previous call's sums.
  const Problem ordinary = random_problem(12, 200, 3, 4);
  HarmonicParams hp;
  hp.dense_max = 0;
  hp.knn = 6;
  harmonic_classify(ordinary.XL, ordinary.ids, ordinary.XU, hp);
  Eigen::MatrixXd XL(40, 3), XU(40, 3);
  std::vector<int> ids;
  for (int i = 0; i < 40; ++i) {
    XL.row(i) = Eigen::RowVector3d(0.001 * i, 0, 0), ids.push_back(1 + i % 2);
    XU.row(i) = Eigen::RowVector3d(1 + 0.001 * i, 1, 1);  // 1.7 apart: no kNN edge across
  }
  const HarmonicResult r = harmonic_classify(XL, ids, XU, hp);
  EXPECT_TRUE(std::none_of(r.reached.begin(), r.reached.end(), [](bool b) { return b; }));
  EXPECT_TRUE(std::all_of(r.labels.begin(), r.labels.end(), [](int l) { return l == 0; }));
}

TEST(Harmonic, BadInputGivesClearErrors) {
  Eigen::MatrixXd XL(2, 3), XU(1, 3), none(0, 3);
  XL << 0, 0, 0, 1, 1, 1;
  XU << 0.5, 0.5, 0.5;
  EXPECT_THROW(harmonic_classify(none, {}, XU), Error);
  for (int knn : {0, -3}) {  // the sparse graph needs at least one neighbour a node
    HarmonicParams hp;
    hp.dense_max = 0;
    hp.knn = knn;
    EXPECT_THROW(harmonic_classify(XL, {1, 2}, XU, hp), Error) << knn;
  }
  EXPECT_THROW(harmonic_classify(XL, {1, 1}, XU), Error);  // one region only
  EXPECT_THROW(harmonic_classify(XL, {1, 0}, XU), Error);
  XU(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(harmonic_classify(XL, {1, 2}, XU), Error);
}
