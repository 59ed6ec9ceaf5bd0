#pragma once
// The harmonic classifier (Zhu, Ghahramani, Lafferty 2003) as the paper uses it (Eq. 1-5):
// labeled points carry region ids, unlabeled points get the harmonic function
// f_u = (D_uu - W_uu)^-1 W_ul f_l over a graph with weights exp(-|x_i - x_j|^2 / sigma^2).
#include <Eigen/Core>
#include <vector>

namespace sinew {

struct HarmonicParams {
  enum class Mode {
    Paper,       // scalar f_l = region index 1..m; keep a point if |f_u - j| < theta
    Multiclass,  // one-hot columns solved together, class mass normalisation, clear winner
  };
  Mode mode = Mode::Multiclass;
  double sigma = 0.1;       // in feature units (RGB in [0,1]); chosen by measured accuracy
  double theta = 0.2;       // paper mode acceptance
  double margin = 0.1;      // multiclass: best minus second normalised class score
  bool class_mass_normalisation = true;
  int knn = 10;             // neighbours per node in the sparse graph
  int dense_max = 1000;     // total nodes up to which the complete graph is used
  double tolerance = 1e-4;  // relative residual of the sparse (conjugate gradient) solve
};

struct HarmonicResult {
  std::vector<int> classes;       // region id of each column / scalar index (1-based) - 1
  std::vector<int> labels;        // per unlabeled point: region id, or 0 when left out
  Eigen::MatrixXd harmonic;       // per unlabeled point: f_u (paper: 1 column; multiclass: m,
                                  // before normalisation); rows of unreached points are 0
  std::vector<float> confidence;  // multiclass: winning margin; paper: 1 - |f_u - j| / theta
  std::vector<bool> reached;      // the point's graph component holds a labeled point
  bool dense = false;
  std::size_t edges = 0;
};

// features: one row per point (RGB in [0,1] for the paper). labeled_ids: region ids > 0.
// Throws sinew::Error without labeled points, with fewer than two regions, or on non-finite
// features.
HarmonicResult harmonic_classify(const Eigen::MatrixXd& labeled_features,
                                 const std::vector<int>& labeled_ids,
                                 const Eigen::MatrixXd& unlabeled_features,
                                 const HarmonicParams& params = {});

// The k nearest other points of each row (Euclidean), by a k-d tree, nearest first: row i's
// neighbours are out[i * k .. i * k + k). Used for the sparse graph; k < rows.
std::vector<int> k_nearest(const Eigen::MatrixXd& points, int k);

}  // namespace sinew
