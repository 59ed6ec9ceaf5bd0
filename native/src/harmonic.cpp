// The harmonic classifier (harmonic.h) in named steps: identical unlabeled points become one
// weighted node, the graph (complete or symmetrised kNN) gets its weights, the nodes that
// share a component with a labeled one form the reduced system L_uu f_u = W_ul f_l, a dense
// Cholesky or the block conjugate gradients (block_cg.h) solves it, and each point's class
// is decided from f_u (the paper's threshold, or a clear multiclass winner).
#include "block_cg.h"
#include "kd_tree.h"

#include <sinew/error.h>
#include <sinew/harmonic.h>
#include <sinew/memory.h>

#include <Eigen/Cholesky>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

namespace sinew {

namespace {

using detail::KdTree;
using detail::Laplacian;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Scratch arrays kept between calls on one thread: a fresh megabyte costs about 0.5 ms of
// page faults here, and a 5,000-point classification touches several.
struct Workspace {
  KdTree tree;
  std::vector<int> order, uniq, first, knn, start, at, nb, parent, qrow;
  std::vector<double> points, coords, mult, w, rhs;
  Laplacian L;
  detail::BlockCgScratch cg;
};

Workspace& workspace() {
  thread_local Workspace ws;
  return ws;
}

int find_root(std::vector<int>& parent, int x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

void check_inputs(const Eigen::MatrixXd& XL, const std::vector<int>& ids, const Eigen::MatrixXd& XU,
                  const HarmonicParams& p) {
  const int l = int(XL.rows()), u = int(XU.rows());
  if (l == 0) throw Error("harmonic classifier: no labeled points (add marks first)");
  if (int(ids.size()) != l) throw Error("harmonic classifier: one region id per labeled point is needed");
  if (u > 0 && XU.cols() != XL.cols())
    throw Error("harmonic classifier: labeled and unlabeled points differ in dimension");
  if (!XL.allFinite() || !XU.allFinite()) throw Error("harmonic classifier: features must be finite");
  if (!(p.sigma > 0)) throw Error("harmonic classifier: sigma must be positive");
  if (p.knn < 1) throw Error("harmonic classifier: knn must be at least 1, got " + std::to_string(p.knn));
  for (int id : ids)
    if (id <= 0) throw Error("harmonic classifier: region ids must be positive, got " + std::to_string(id));
}

// The distinct region ids, ascending, into `classes`; returns each labeled point's column
// among them. Throws when fewer than two regions are labeled.
std::vector<int> class_columns(const std::vector<int>& ids, std::vector<int>& classes) {
  classes = ids;
  std::sort(classes.begin(), classes.end());
  classes.erase(std::unique(classes.begin(), classes.end()), classes.end());
  if (classes.size() < 2)
    throw Error("harmonic classifier: labeled points of at least two regions are needed (all are region " +
                std::to_string(classes[0]) + ")");
  std::vector<int> cls(ids.size());
  for (std::size_t i = 0; i < ids.size(); ++i)
    cls[i] = int(std::lower_bound(classes.begin(), classes.end(), ids[i]) - classes.begin());
  return cls;
}

// Identical unlabeled points (a transfer function maps many voxels to one colour) become
// one node of multiplicity c; weights c_i c_j w_ij give the same harmonic solution, and a
// kNN graph no longer falls apart into cliques of copies. Nodes: labeled, then unique.
// Fills ws.coords (the nodes, row-major), ws.mult (their multiplicities) and ws.uniq (each
// unlabeled point's unique index); returns the number of unique unlabeled points.
int merge_identical_points(const Eigen::MatrixXd& XL, const Eigen::MatrixXd& XU, Workspace& ws) {
  const int l = int(XL.rows()), u = int(XU.rows()), d = int(XL.cols());
  std::vector<double>& Y = ws.points;  // the unlabeled points, row-major
  Y.resize(std::size_t(u) * d);
  for (int j = 0; j < u; ++j)
    for (int a = 0; a < d; ++a) Y[std::size_t(j) * d + a] = XU(j, a);
  auto& order = ws.order;
  order.resize(u);
  std::iota(order.begin(), order.end(), 0);
  auto row_less = [&](int a, int b) {
    const double *x = &Y[std::size_t(a) * d], *y = &Y[std::size_t(b) * d];
    return std::lexicographical_compare(x, x + d, y, y + d);
  };
  std::sort(order.begin(), order.end(), row_less);
  auto &first = ws.first, &uniq = ws.uniq;
  auto& mult = ws.mult;
  first.clear();
  uniq.resize(u);
  mult.assign(l, 1.0);
  for (int i = 0; i < u; ++i) {
    if (i == 0 || row_less(order[i - 1], order[i])) first.push_back(order[i]), mult.push_back(0.0);
    uniq[order[i]] = int(first.size()) - 1;
    mult.back() += 1.0;
  }
  const int nu = int(first.size()), n = l + nu;
  std::vector<double>& X = ws.coords;
  X.resize(std::size_t(n) * d);
  for (int i = 0; i < l; ++i)
    for (int a = 0; a < d; ++a) X[std::size_t(i) * d + a] = XL(i, a);
  for (int q = 0; q < nu; ++q) std::copy_n(&Y[std::size_t(first[q]) * d], d, &X[std::size_t(l + q) * d]);
  return nu;
}

// The graph as each node's neighbour list (ws.start, ws.nb): row i is
// nb[start[i] .. start[i + 1]). The complete graph of n nodes:
void complete_graph(int n, Workspace& ws) {
  auto &start = ws.start, &nb = ws.nb;
  start.assign(n + 1, 0);
  nb.clear();
  nb.reserve(std::size_t(n) * (n - 1));
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j)
      if (j != i) nb.push_back(j);
    start[i + 1] = int(nb.size());
  }
}

// ... or the symmetrised kNN graph of the nodes ws.coords ({i, j} when either is among the
// other's k nearest), each pair once per row.
void knn_graph(int n, int d, int k, Workspace& ws) {
  auto &start = ws.start, &nb = ws.nb;
  start.assign(n + 1, 0);
  nb.clear();
  ws.tree.build(ws.coords.data(), n, d);
  ws.tree.k_nearest(k, ws.knn);
  auto& at = ws.at;
  at.assign(n, k);  // row lengths: its own neighbours and those that have it as one
  for (int j : ws.knn) ++at[j];
  for (int i = 0; i < n; ++i) start[i + 1] = start[i] + at[i];
  nb.resize(start[n]);
  std::copy(start.begin(), start.end() - 1, at.begin());
  for (int i = 0; i < n; ++i)
    for (int t = 0; t < k; ++t) {
      const int j = ws.knn[std::size_t(i) * k + t];
      nb[at[i]++] = j, nb[at[j]++] = i;
    }
  // A mutual pair once: compacted in place, a neighbour seen in row i carries the mark i.
  auto& seen = ws.parent;
  seen.assign(n, -1);
  int kept = 0;
  for (int i = 0; i < n; ++i) {
    const int b = start[i], e = start[i + 1];
    start[i] = kept;  // start[i + 1] is still the old one, read next
    for (int t = b; t < e; ++t)
      if (const int j = nb[t]; seen[j] != i) seen[j] = i, nb[kept++] = j;
  }
  start[n] = kept;
  nb.resize(kept);
}

// ws.w: the weight c_i c_j exp(-|x_i - x_j|^2 / sigma^2) of every neighbour-list entry.
void edge_weights(int n, int d, double sigma, Workspace& ws) {
  const auto &start = ws.start, &nb = ws.nb;
  const std::vector<double>&X = ws.coords, &mult = ws.mult;
  const double inv_s2 = 1.0 / (sigma * sigma);
  auto weight = [&](int i, int j) {
    const double *x = &X[std::size_t(i) * d], *y = &X[std::size_t(j) * d];
    double d2 = 0;
    for (int a = 0; a < d; ++a) d2 += (x[a] - y[a]) * (x[a] - y[a]);
    return mult[i] * mult[j] * std::exp(-d2 * inv_s2);
  };
  auto& w = ws.w;
  w.resize(nb.size());
  tbb::parallel_for(tbb::blocked_range<int>(0, n, 512), [&](const auto& r) {
    for (int i = r.begin(); i < r.end(); ++i)
      for (int e = start[i]; e < start[i + 1]; ++e) w[e] = weight(i, nb[e]);
  });
}

// Unlabeled points whose component has no labeled point get no harmonic value. Numbers the
// unique unlabeled points that share a component with a labeled one (ws.qrow, -1 for the
// others), sets row[j] and res.reached[j] per unlabeled point and counts res.edges;
// returns the number of rows of the reduced system.
int reached_rows(int l, int nu, Workspace& ws, std::vector<int>& row, HarmonicResult& res) {
  const int n = l + nu;
  const auto &start = ws.start, &nb = ws.nb;
  const auto& w = ws.w;
  auto& parent = ws.parent;
  parent.resize(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (int i = 0; i < n; ++i)
    for (int e = start[i]; e < start[i + 1]; ++e)
      if (w[e] > 0 && nb[e] > i) ++res.edges, parent[find_root(parent, i)] = find_root(parent, nb[e]);
  std::vector<bool> labeled_root(n, false);
  for (int i = 0; i < l; ++i) labeled_root[find_root(parent, i)] = true;
  auto& qrow = ws.qrow;
  qrow.assign(nu, -1);
  int nr = 0;
  for (int q = 0; q < nu; ++q)
    if (labeled_root[find_root(parent, l + q)]) qrow[q] = nr++;
  for (int j = 0; j < int(row.size()); ++j) row[j] = qrow[ws.uniq[j]], res.reached[j] = row[j] >= 0;
  return nr;
}

// L_uu = D_uu - W_uu over the nr reached points (ws.L); right-hand side W_ul f_l (ws.rhs,
// row-major nr x solved): the region index 1..m in paper mode, else one-hot columns, of
// which only the first `solved` are kept.
void assemble_system(int l, int nu, int nr, int solved, bool paper, const std::vector<int>& cls,
                     Workspace& ws) {
  const auto &start = ws.start, &nb = ws.nb, &qrow = ws.qrow;
  const auto& w = ws.w;
  Laplacian& L = ws.L;
  L.diagonal.assign(nr, 0.0);
  L.start.assign(nr + 1, 0);
  L.column.clear();
  L.weight.clear();
  auto& rhs = ws.rhs;
  rhs.assign(std::size_t(nr) * solved, 0.0);
  for (int q = 0; q < nu; ++q) {
    const int r = qrow[q];
    if (r < 0) continue;  // a component without labeled points
    for (int e = start[l + q]; e < start[l + q + 1]; ++e) {
      if (!(w[e] > 0)) continue;
      const int j = nb[e];
      L.diagonal[r] += w[e];
      if (j >= l) L.column.push_back(qrow[j - l]), L.weight.push_back(w[e]);
      else if (paper) rhs[r] += w[e] * (cls[j] + 1);
      else if (cls[j] < solved) rhs[std::size_t(r) * solved + cls[j]] += w[e];
    }
    L.start[r + 1] = int(L.column.size());
  }
}

// The complete graph's system by dense Cholesky: f (nr x cols).
RowMatrix solve_dense(const Laplacian& L, const std::vector<double>& rhs, int cols) {
  const int nr = L.rows();
  RowMatrix f(nr, cols);
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(nr, nr);
  for (int r = 0; r < nr; ++r) {
    D(r, r) = L.diagonal[r];
    for (int e = L.start[r]; e < L.start[r + 1]; ++e) D(r, L.column[e]) = -L.weight[e];
  }
  Eigen::LLT<Eigen::MatrixXd> llt(D);
  if (llt.info() != Eigen::Success) throw Error("harmonic classifier: the graph Laplacian is singular");
  f = llt.solve(Eigen::Map<const RowMatrix>(rhs.data(), nr, cols));
  return f;
}

// The kNN graph's system by block conjugate gradients: f (nr x cols). In multiclass mode
// the class scores of a reached point sum to one (L_uu 1 = W_ul 1), so the solve leaves out
// the last column (solved = cols - 1) and takes it from the others.
RowMatrix solve_sparse(Workspace& ws, int cols, int solved, double tol) {
  const int nr = ws.L.rows();
  RowMatrix f(nr, cols);
  const detail::BlockCgResult cg = detail::block_cg(ws.L, ws.rhs, solved, tol, ws.cg);
  if (!cg.converged)
    throw Error("harmonic classifier: conjugate gradients did not converge in " +
                std::to_string(cg.max_iterations) + " iterations");
  f.leftCols(solved) = Eigen::Map<const RowMatrix>(ws.cg.x.data(), nr, solved);
  if (solved < cols) f.col(cols - 1) = Eigen::VectorXd::Ones(nr) - f.leftCols(cols - 1).rowwise().sum();
  return f;
}

// Paper mode: a point joins region j when |f_u - j| < theta, else it is left out.
void decide_paper(const RowMatrix& f, const std::vector<int>& row, double theta, HarmonicResult& res) {
  const int m = int(res.classes.size());
  for (int j = 0; j < int(row.size()); ++j) {
    if (row[j] < 0) continue;
    const double fu = f(row[j], 0);
    res.harmonic(j, 0) = fu;
    const long k = std::lround(fu);
    const double dev = std::abs(fu - double(k));
    if (k >= 1 && k <= m && dev < theta) {
      res.labels[j] = res.classes[k - 1];
      res.confidence[j] = float(1.0 - dev / theta);
    }
  }
}

// Class mass normalisation: the scale of each column that makes its mass follow the
// labeled proportions (ones when switched off).
Eigen::VectorXd class_mass_scale(const RowMatrix& f, const std::vector<int>& cls, int nu, bool normalise,
                                 const Workspace& ws) {
  const int l = int(cls.size()), m = int(f.cols());
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(m);
  if (!normalise) return scale;
  Eigen::VectorXd q = Eigen::VectorXd::Zero(m);
  for (int c : cls) q[c] += 1.0 / l;
  Eigen::VectorXd mass = Eigen::VectorXd::Zero(m);
  for (int k = 0; k < nu; ++k)
    if (ws.qrow[k] >= 0) mass += ws.mult[l + k] * f.row(ws.qrow[k]).transpose();
  for (int c = 0; c < m; ++c) scale[c] = mass[c] > 0 ? q[c] / mass[c] : 0.0;
  return scale;
}

// Multiclass mode: a point takes the best scaled, normalised class score when it beats the
// second by at least `margin`.
void decide_multiclass(const RowMatrix& f, const std::vector<int>& row, const Eigen::VectorXd& scale,
                       double margin, HarmonicResult& res) {
  const int m = int(res.classes.size());
  for (int j = 0; j < int(row.size()); ++j) {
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
    if (win >= margin) {
      res.labels[j] = res.classes[best];
      res.confidence[j] = float(win);
    }
  }
}

}  // namespace

std::vector<int> k_nearest(const Eigen::MatrixXd& points, int k) {
  if (k < 1) throw Error("k nearest neighbours: k must be at least 1");
  const int n = int(points.rows()), d = int(points.cols());
  if (k >= n)
    throw Error("k nearest neighbours: " + std::to_string(k) + " neighbours of " + std::to_string(n) + " points asked");
  const RowMatrix rows = points;
  KdTree tree;
  tree.build(rows.data(), n, d);
  std::vector<int> out;
  tree.k_nearest(k, out);
  return out;
}

HarmonicResult harmonic_classify(const Eigen::MatrixXd& XL, const std::vector<int>& ids,
                                 const Eigen::MatrixXd& XU, const HarmonicParams& p) {
  check_inputs(XL, ids, XU, p);
  const int l = int(XL.rows()), u = int(XU.rows()), d = int(XL.cols());
  HarmonicResult res;
  const std::vector<int> cls = class_columns(ids, res.classes);  // column of each labeled point
  const int m = int(res.classes.size());
  res.labels.assign(u, 0);
  res.confidence.assign(u, 0.0f);
  res.reached.assign(u, false);
  const bool paper = p.mode == HarmonicParams::Mode::Paper;
  res.harmonic = Eigen::MatrixXd::Zero(u, paper ? 1 : m);
  if (u == 0) return res;
  Workspace& ws = workspace();

  const int nu = merge_identical_points(XL, XU, ws), n = l + nu;
  res.dense = n <= p.dense_max;
  // Before the graph is built: the complete graph's neighbour lists, weights and dense
  // factorisation take about 28 B per pair of samples, the kNN graph about 40 B per neighbour.
  const double graph_bytes = res.dense ? 28.0 * n * n : 40.0 * n * (std::min(p.knn, n - 1) + 1);
  check_allocation(graph_bytes < 1e19 ? std::size_t(graph_bytes) : SIZE_MAX,
                   "the harmonic classifier's graph of " + std::to_string(n) + " samples");
  if (res.dense) complete_graph(n, ws);
  else knn_graph(n, d, std::min(p.knn, n - 1), ws);
  edge_weights(n, d, p.sigma, ws);

  std::vector<int> row(u, -1);  // unlabeled point -> row of the reduced system
  const int nr = reached_rows(l, nu, ws, row, res);
  if (nr == 0) return res;  // no unlabeled point shares a component with a labeled one

  const int cols = paper ? 1 : m;
  const int solved = paper || res.dense ? cols : m - 1;
  assemble_system(l, nu, nr, solved, paper, cls, ws);
  const RowMatrix f = res.dense ? solve_dense(ws.L, ws.rhs, cols) : solve_sparse(ws, cols, solved, p.tolerance);

  if (paper) decide_paper(f, row, p.theta, res);
  else decide_multiclass(f, row, class_mass_scale(f, cls, nu, p.class_mass_normalisation, ws), p.margin, res);
  return res;
}

}  // namespace sinew
