#include <sinew/error.h>
#include <sinew/harmonic.h>

#include <Eigen/Cholesky>
#include <Eigen/SparseCore>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

namespace sinew {

namespace {

// A k-d tree over the rows of a point set, for k-nearest-neighbour queries.
class KdTree {
 public:
  explicit KdTree(const Eigen::MatrixXd& pts) : d_(int(pts.cols())), n_(int(pts.rows())) {
    data_.resize(std::size_t(n_) * d_);
    for (int i = 0; i < n_; ++i)
      for (int a = 0; a < d_; ++a) data_[std::size_t(i) * d_ + a] = pts(i, a);
    order_.resize(n_);
    std::iota(order_.begin(), order_.end(), 0);
    if (n_ > 0) build(0, n_);
  }

  // The k nearest points to point `self` other than itself, nearest first.
  std::vector<int> query(int self, int k) const {
    Best best(k);
    search(0, &data_[std::size_t(self) * d_], self, best);
    std::vector<int> out;
    for (const auto& e : best.items) out.push_back(e.second);
    return out;
  }

 private:
  static constexpr int kLeaf = 8;
  struct Node {
    int begin, end, left = -1, right = -1, dim = 0;
    double split = 0;
  };
  // The k best candidates so far, sorted by distance (k is small).
  struct Best {
    explicit Best(int k) : k(k) { items.reserve(std::size_t(k) + 1); }
    int k;
    std::vector<std::pair<double, int>> items;
    double worst() const {
      return int(items.size()) < k ? std::numeric_limits<double>::infinity() : items.back().first;
    }
    void offer(double d2, int i) {
      if (d2 >= worst()) return;
      auto it = std::upper_bound(items.begin(), items.end(), std::make_pair(d2, i));
      items.insert(it, {d2, i});
      if (int(items.size()) > k) items.pop_back();
    }
  };

  double coord(int i, int a) const { return data_[std::size_t(i) * d_ + a]; }

  int build(int begin, int end) {
    const int id = int(nodes_.size());
    nodes_.push_back({begin, end});
    if (end - begin <= kLeaf) return id;
    int dim = 0;
    double widest = -1;
    for (int a = 0; a < d_; ++a) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (int i = begin; i < end; ++i) {
        lo = std::min(lo, coord(order_[i], a));
        hi = std::max(hi, coord(order_[i], a));
      }
      if (hi - lo > widest) widest = hi - lo, dim = a;
    }
    const int mid = (begin + end) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](int x, int y) { return coord(x, dim) < coord(y, dim); });
    nodes_[id].dim = dim;
    nodes_[id].split = coord(order_[mid], dim);
    const int l = build(begin, mid);
    const int r = build(mid, end);
    nodes_[id].left = l;
    nodes_[id].right = r;
    return id;
  }

  void search(int node, const double* q, int self, Best& best) const {
    const Node& nd = nodes_[node];
    if (nd.left < 0) {
      for (int i = nd.begin; i < nd.end; ++i) {
        const int p = order_[i];
        if (p == self) continue;
        const double* x = &data_[std::size_t(p) * d_];
        double d2 = 0;
        for (int a = 0; a < d_; ++a) d2 += (q[a] - x[a]) * (q[a] - x[a]);
        best.offer(d2, p);
      }
      return;
    }
    const double diff = q[nd.dim] - nd.split;
    const int near = diff < 0 ? nd.left : nd.right, far = diff < 0 ? nd.right : nd.left;
    search(near, q, self, best);
    if (diff * diff < best.worst()) search(far, q, self, best);
  }

  int d_, n_;
  std::vector<double> data_;
  std::vector<int> order_;
  std::vector<Node> nodes_;
};

// Q = L P for a symmetric CSC matrix (its column j is its row j), rows in parallel; the
// column count as a template parameter lets the compiler unroll the inner loop.
template <int M>
void multiply_fixed(const Eigen::SparseMatrix<double>& L, const double* P, double* Q, Eigen::Index m) {
  const int* outer = L.outerIndexPtr();
  const int* inner = L.innerIndexPtr();
  const double* val = L.valuePtr();
  const Eigen::Index w = M > 0 ? M : m;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, L.cols(), 1024), [&](const auto& r) {
    for (Eigen::Index j = r.begin(); j < r.end(); ++j) {
      double acc[M > 0 ? M : 1] = {};
      double* q = Q + j * w;
      if (M == 0) std::fill(q, q + w, 0.0);
      for (int e = outer[j]; e < outer[j + 1]; ++e) {
        const double* pr = P + Eigen::Index(inner[e]) * w;
        if constexpr (M > 0) {
          for (int c = 0; c < M; ++c) acc[c] += val[e] * pr[c];
        } else {
          for (Eigen::Index c = 0; c < w; ++c) q[c] += val[e] * pr[c];
        }
      }
      if constexpr (M > 0)
        for (int c = 0; c < M; ++c) q[c] = acc[c];
    }
  });
}

template <typename Mat>
void multiply(const Eigen::SparseMatrix<double>& L, const Mat& P, Mat& Q) {
  switch (P.cols()) {
    case 1: return multiply_fixed<1>(L, P.data(), Q.data(), 1);
    case 2: return multiply_fixed<2>(L, P.data(), Q.data(), 2);
    case 3: return multiply_fixed<3>(L, P.data(), Q.data(), 3);
    case 4: return multiply_fixed<4>(L, P.data(), Q.data(), 4);
    case 5: return multiply_fixed<5>(L, P.data(), Q.data(), 5);
    case 6: return multiply_fixed<6>(L, P.data(), Q.data(), 6);
    case 7: return multiply_fixed<7>(L, P.data(), Q.data(), 7);
    case 8: return multiply_fixed<8>(L, P.data(), Q.data(), 8);
    default: return multiply_fixed<0>(L, P.data(), Q.data(), P.cols());
  }
}

// Jacobi-preconditioned conjugate gradients for all right-hand sides at once, so each
// iteration reads the matrix once (L is symmetric: its column j is its row j). A direct
// factorisation of a kNN graph in colour space fills in badly: 83 ms for 5,000 points.
Eigen::MatrixXd conjugate_gradients(const Eigen::SparseMatrix<double>& L, const Eigen::MatrixXd& B, double tol) {
  using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Index n = L.rows(), m = B.cols();
  const Eigen::VectorXd inv_diag = L.diagonal().cwiseInverse();
  RowMat X = RowMat::Zero(n, m), R = B, Z = inv_diag.asDiagonal() * R, P = Z, Q(n, m);
  Eigen::VectorXd rz = (R.cwiseProduct(Z)).colwise().sum().transpose();
  const Eigen::VectorXd bnorm = B.colwise().norm().transpose();
  const int max_iterations = std::max<int>(1000, int(2 * n));
  for (int it = 0; it < max_iterations; ++it) {
    const Eigen::VectorXd rnorm = R.colwise().norm().transpose();
    if ((rnorm.array() <= tol * bnorm.array()).all()) return X;
    multiply(L, P, Q);
    const Eigen::VectorXd pq = (P.cwiseProduct(Q)).colwise().sum().transpose();
    Eigen::VectorXd alpha(m);
    for (Eigen::Index c = 0; c < m; ++c) alpha[c] = pq[c] > 0 ? rz[c] / pq[c] : 0.0;
    X += P * alpha.asDiagonal();
    R -= Q * alpha.asDiagonal();
    Z = inv_diag.asDiagonal() * R;
    const Eigen::VectorXd rz_new = (R.cwiseProduct(Z)).colwise().sum().transpose();
    Eigen::VectorXd beta(m);
    for (Eigen::Index c = 0; c < m; ++c) beta[c] = rz[c] > 0 ? rz_new[c] / rz[c] : 0.0;
    P = Z + P * beta.asDiagonal();
    rz = rz_new;
  }
  throw Error("harmonic classifier: conjugate gradients did not converge in " + std::to_string(max_iterations) +
              " iterations");
}

int find_root(std::vector<int>& parent, int x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

}  // namespace

std::vector<std::vector<int>> k_nearest(const Eigen::MatrixXd& points, int k) {
  if (k < 1) throw Error("k nearest neighbours: k must be at least 1");
  const KdTree tree(points);
  std::vector<std::vector<int>> out(points.rows());
  tbb::parallel_for(tbb::blocked_range<int>(0, int(points.rows()), 256), [&](const auto& r) {
    for (int i = r.begin(); i < r.end(); ++i) out[i] = tree.query(i, k);
  });
  return out;
}

HarmonicResult harmonic_classify(const Eigen::MatrixXd& XL, const std::vector<int>& ids,
                                 const Eigen::MatrixXd& XU, const HarmonicParams& p) {
  const int l = int(XL.rows()), u = int(XU.rows());
  if (l == 0) throw Error("harmonic classifier: no labeled points (add marks first)");
  if (int(ids.size()) != l) throw Error("harmonic classifier: one region id per labeled point is needed");
  if (u > 0 && XU.cols() != XL.cols())
    throw Error("harmonic classifier: labeled and unlabeled points differ in dimension");
  if (!XL.allFinite() || !XU.allFinite()) throw Error("harmonic classifier: features must be finite");
  if (!(p.sigma > 0)) throw Error("harmonic classifier: sigma must be positive");
  for (int id : ids)
    if (id <= 0) throw Error("harmonic classifier: region ids must be positive, got " + std::to_string(id));

  HarmonicResult res;
  res.classes = ids;
  std::sort(res.classes.begin(), res.classes.end());
  res.classes.erase(std::unique(res.classes.begin(), res.classes.end()), res.classes.end());
  const int m = int(res.classes.size());
  if (m < 2)
    throw Error("harmonic classifier: labeled points of at least two regions are needed (all are region " +
                std::to_string(res.classes[0]) + ")");
  std::vector<int> cls(l);  // column of each labeled point
  for (int i = 0; i < l; ++i)
    cls[i] = int(std::lower_bound(res.classes.begin(), res.classes.end(), ids[i]) - res.classes.begin());

  res.labels.assign(u, 0);
  res.confidence.assign(u, 0.0f);
  res.reached.assign(u, false);
  const bool paper = p.mode == HarmonicParams::Mode::Paper;
  res.harmonic = Eigen::MatrixXd::Zero(u, paper ? 1 : m);
  if (u == 0) return res;

  // Identical unlabeled points (a transfer function maps many voxels to one colour) become
  // one node of multiplicity c; weights c_i c_j w_ij give the same harmonic solution, and a
  // kNN graph no longer falls apart into cliques of copies.
  std::vector<int> order(u), uniq(u);
  std::iota(order.begin(), order.end(), 0);
  auto row_less = [&](int a, int b) {
    for (Eigen::Index c = 0; c < XU.cols(); ++c)
      if (XU(a, c) != XU(b, c)) return XU(a, c) < XU(b, c);
    return false;
  };
  std::sort(order.begin(), order.end(), row_less);
  std::vector<int> first;  // a representative point of each unique node
  std::vector<double> mult(l, 1.0);
  for (int i = 0; i < u; ++i) {
    if (i == 0 || row_less(order[i - 1], order[i])) first.push_back(order[i]), mult.push_back(0.0);
    uniq[order[i]] = int(first.size()) - 1;
    mult.back() += 1.0;
  }
  const int nu = int(first.size()), n = l + nu;
  Eigen::MatrixXd X(n, XL.cols());
  X.topRows(l) = XL;
  for (int q = 0; q < nu; ++q) X.row(l + q) = XU.row(first[q]);
  const double inv_s2 = 1.0 / (p.sigma * p.sigma);
  auto weight = [&](int i, int j) {
    return mult[i] * mult[j] * std::exp(-(X.row(i) - X.row(j)).squaredNorm() * inv_s2);
  };

  // Graph edges (i < j): the complete graph for small n, else the symmetrised kNN graph.
  std::vector<std::pair<int, int>> pairs;
  res.dense = n <= p.dense_max;
  if (res.dense) {
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) pairs.emplace_back(i, j);
  } else {
    const auto nb = k_nearest(X, std::min(p.knn, n - 1));
    // Edge {i, j} when either is among the other's neighbours, emitted once.
    for (int i = 0; i < n; ++i)
      for (int j : nb[i])
        if (j > i || std::find(nb[j].begin(), nb[j].end(), i) == nb[j].end())
          pairs.emplace_back(std::min(i, j), std::max(i, j));
  }
  std::vector<double> w(pairs.size());
  tbb::parallel_for(std::size_t(0), pairs.size(), [&](std::size_t e) { w[e] = weight(pairs[e].first, pairs[e].second); });

  // Unlabeled points whose component has no labeled point get no harmonic value.
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (std::size_t e = 0; e < pairs.size(); ++e)
    if (w[e] > 0) parent[find_root(parent, pairs[e].first)] = find_root(parent, pairs[e].second);
  std::vector<bool> labeled_root(n, false);
  for (int i = 0; i < l; ++i) labeled_root[find_root(parent, i)] = true;
  std::vector<int> row(u, -1);  // unlabeled point -> row of the reduced system
  std::vector<int> qrow(nu, -1);
  int nr = 0;
  for (int q = 0; q < nu; ++q)
    if (labeled_root[find_root(parent, l + q)]) qrow[q] = nr++;
  for (int j = 0; j < u; ++j) row[j] = qrow[uniq[j]], res.reached[j] = row[j] >= 0;

  // L_uu = D_uu - W_uu over the reached points; right-hand side W_ul f_l.
  const int cols = paper ? 1 : m;
  Eigen::VectorXd degree = Eigen::VectorXd::Zero(nr);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nr, cols);
  std::vector<Eigen::Triplet<double>> off;
  off.reserve(2 * pairs.size() + std::size_t(nr));
  for (std::size_t e = 0; e < pairs.size(); ++e) {
    if (!(w[e] > 0)) continue;
    ++res.edges;
    auto [a, b] = pairs[e];  // a < b, so only a may be labeled when one is
    if (b < l) continue;     // labeled-labeled edges do not enter f_u
    const int rb = qrow[b - l];
    if (rb < 0) continue;    // a component without labeled points
    if (a < l) {
      degree[rb] += w[e];
      if (paper) rhs(rb, 0) += w[e] * (cls[a] + 1);
      else rhs(rb, cls[a]) += w[e];
    } else {
      const int ra = qrow[a - l];
      degree[ra] += w[e];
      degree[rb] += w[e];
      off.emplace_back(ra, rb, -w[e]);
      off.emplace_back(rb, ra, -w[e]);
    }
  }
  Eigen::MatrixXd f;
  if (res.dense) {
    Eigen::MatrixXd L = degree.asDiagonal();
    for (const auto& t : off) L(t.row(), t.col()) += t.value();
    Eigen::LLT<Eigen::MatrixXd> llt(L);
    if (llt.info() != Eigen::Success) throw Error("harmonic classifier: the graph Laplacian is singular");
    f = llt.solve(rhs);
  } else {
    for (int r = 0; r < nr; ++r) off.emplace_back(r, r, degree[r]);
    Eigen::SparseMatrix<double> L(nr, nr);
    L.setFromTriplets(off.begin(), off.end());
    L.makeCompressed();
    if (paper) {
      f = conjugate_gradients(L, rhs, p.tolerance);
    } else {
      // Harmonic class scores of a reached point sum to one (L_uu 1 = W_ul 1): the last
      // column follows from the others.
      f.resize(nr, m);
      f.leftCols(m - 1) = conjugate_gradients(L, rhs.leftCols(m - 1), p.tolerance);
      f.col(m - 1) = Eigen::VectorXd::Ones(nr) - f.leftCols(m - 1).rowwise().sum();
    }
  }

  if (paper) {
    for (int j = 0; j < u; ++j) {
      if (row[j] < 0) continue;
      const double fu = f(row[j], 0);
      res.harmonic(j, 0) = fu;
      const long k = std::lround(fu);
      const double dev = std::abs(fu - double(k));
      if (k >= 1 && k <= m && dev < p.theta) {
        res.labels[j] = res.classes[k - 1];
        res.confidence[j] = float(1.0 - dev / p.theta);
      }
    }
    return res;
  }
  // Class mass normalisation: scale each column so its mass follows the labeled proportions.
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(m);
  if (p.class_mass_normalisation) {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(m);
    for (int c : cls) q[c] += 1.0 / l;
    Eigen::VectorXd mass = Eigen::VectorXd::Zero(m);
    for (int q = 0; q < nu; ++q)
      if (qrow[q] >= 0) mass += mult[l + q] * f.row(qrow[q]).transpose();
    for (int c = 0; c < m; ++c) scale[c] = mass[c] > 0 ? q[c] / mass[c] : 0.0;
  }
  for (int j = 0; j < u; ++j) {
    if (row[j] < 0) continue;
    res.harmonic.row(j) = f.row(row[j]);
    Eigen::VectorXd s = f.row(row[j]).transpose().cwiseProduct(scale);
    const double total = s.sum();
    if (!(total > 0)) continue;
    s /= total;
    int best = 0;
    s.maxCoeff(&best);
    double second = 0;
    for (int c = 0; c < m; ++c)
      if (c != best) second = std::max(second, s[c]);
    const double win = s[best] - second;
    if (win >= p.margin) {
      res.labels[j] = res.classes[best];
      res.confidence[j] = float(win);
    }
  }
  return res;
}

}  // namespace sinew
