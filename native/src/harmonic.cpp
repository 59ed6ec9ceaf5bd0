#include <sinew/error.h>
#include <sinew/harmonic.h>

#include <Eigen/Cholesky>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

namespace sinew {

namespace {

// A k-d tree for k-nearest-neighbour queries among n points of dimension d (row-major
// coordinates). The points are stored in tree order, so that a leaf's points are contiguous;
// the search prunes a subtree by its box's distance to the query (Arya and Mount's
// incremental distance). build() reuses the arrays of the previous build.
class KdTree {
 public:
  void build(const double* pts, int n, int d) {
    source_ = pts, n_ = n, d_ = d;
    order_.resize(n_);
    std::iota(order_.begin(), order_.end(), 0);
    nodes_.clear();
    if (n_ > 0) split(0, n_);
    data_.resize(std::size_t(n_) * d_);
    for (int i = 0; i < n_; ++i)
      for (int a = 0; a < d_; ++a) data_[std::size_t(i) * d_ + a] = coord(order_[i], a);
    source_ = nullptr;
  }

  // The k nearest other points of each point, nearest first: row i of out (n x k).
  void k_nearest(int k, std::vector<int>& out) const {
    out.resize(std::size_t(n_) * k);
    // Queries in tree order: consecutive ones search the same leaves, in cache.
    tbb::parallel_for(tbb::blocked_range<int>(0, n_, 256), [&](const auto& r) {
      Best best(k, d_);
      for (int t = r.begin(); t < r.end(); ++t) {
        best.count = 0;
        std::fill(best.offset.begin(), best.offset.end(), 0.0);
        if (d_ == 3) search<3>(0, &data_[std::size_t(t) * 3], t, best, 0.0);
        else search<0>(0, &data_[std::size_t(t) * d_], t, best, 0.0);
        int* o = &out[std::size_t(order_[t]) * k];
        for (int i = 0; i < best.count; ++i) o[i] = order_[best.index[i]];
      }
    });
  }

 private:
  static constexpr int kLeaf = 12;
  struct Node {
    int begin, end, left = -1, right = -1, dim = 0;
    double split = 0;
  };

  double coord(int i, int a) const { return source_[std::size_t(i) * d_ + a]; }

  int split(int begin, int end) {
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
    const int l = split(begin, mid);
    const int r = split(mid, end);
    nodes_[id].left = l;
    nodes_[id].right = r;
    return id;
  }

  // A query's nearest so far, sorted by distance (the first found wins a tie), and the
  // per-axis parts of the squared distance from the query to the current node's box.
  struct Best {
    Best(int k, int d) : k(k), dist(k), index(k), offset(d) {}
    int k, count = 0;
    std::vector<double> dist;
    std::vector<int> index;
    std::vector<double> offset;
  };

  // D: the dimension when known at compile time (3 for colours), else 0.
  template <int D>
  void search(int node, const double* q, int self, Best& best, double box2) const {
    const int d = D > 0 ? D : d_;
    const Node& nd = nodes_[node];
    if (nd.left < 0) {
      double dist[kLeaf];  // the leaf's distances first, in a loop the compiler vectorises
      for (int i = nd.begin; i < nd.end; ++i) {
        const double* x = &data_[std::size_t(i) * d];
        double d2 = 0;
        for (int a = 0; a < d; ++a) d2 += (q[a] - x[a]) * (q[a] - x[a]);
        dist[i - nd.begin] = d2;
      }
      for (int i = nd.begin; i < nd.end; ++i) {
        const double d2 = dist[i - nd.begin];
        if ((best.count == best.k && !(d2 < best.dist[best.k - 1])) || i == self) continue;
        int at = best.count < best.k ? best.count++ : best.k - 1;
        for (; at > 0 && d2 < best.dist[at - 1]; --at) best.dist[at] = best.dist[at - 1], best.index[at] = best.index[at - 1];
        best.dist[at] = d2, best.index[at] = i;
      }
      return;
    }
    const double diff = q[nd.dim] - nd.split;
    const int near = diff < 0 ? nd.left : nd.right, far = diff < 0 ? nd.right : nd.left;
    search<D>(near, q, self, best, box2);
    const double old = best.offset[nd.dim];
    const double far2 = box2 - old * old + diff * diff;
    if (best.count < best.k || far2 < best.dist[best.k - 1]) {
      best.offset[nd.dim] = diff;
      search<D>(far, q, self, best, far2);
      best.offset[nd.dim] = old;
    }
  }

  int n_ = 0, d_ = 0;
  const double* source_ = nullptr;  // only while building
  std::vector<double> data_;        // coordinates in tree order
  std::vector<int> order_;
  std::vector<Node> nodes_;
};

// The reduced system L_uu = D_uu - W_uu in compressed rows: the diagonal apart, the
// off-diagonal weights positive (the matrix's entries are their negatives).
struct Laplacian {
  std::vector<double> diagonal;
  std::vector<int> start;  // row r's entries are [start[r], start[r + 1])
  std::vector<int> column;
  std::vector<double> weight;
  int rows() const { return int(diagonal.size()); }
};

// Scratch arrays kept between calls on one thread: a fresh megabyte costs about 0.5 ms of
// page faults here, and a 5,000-point classification touches several.
struct Workspace {
  KdTree tree;
  std::vector<int> order, uniq, first, knn, start, at, nb, parent, qrow;
  std::vector<double> points, coords, mult, w, rhs, x, r, pv, q, inv_diag, part;
  Laplacian L;
};

Workspace& workspace() {
  thread_local Workspace ws;
  return ws;
}

// Rows are processed in fixed chunks, each reducing into its own slot, so the sums (and the
// solution) do not depend on the thread count.
constexpr int kChunk = 4096;

template <typename F>
void for_chunks(int n, F&& fn) {
  const int chunks = (n + kChunk - 1) / kChunk;
  if (n < 8 * kChunk) {  // waking the thread pool costs more than a pass over a small system
    for (int c = 0; c < chunks; ++c) fn(c, c * kChunk, std::min(n, (c + 1) * kChunk));
    return;
  }
  tbb::parallel_for(tbb::blocked_range<int>(0, chunks, 1), [&](const auto& r) {
    for (int c = r.begin(); c < r.end(); ++c) fn(c, c * kChunk, std::min(n, (c + 1) * kChunk));
  }, tbb::simple_partitioner());
}

// Jacobi-preconditioned conjugate gradients for all W right-hand sides at once (W as a
// template parameter for the compiler to unroll; 0: any, given by w), so each iteration
// reads the matrix once, in three fused passes over the rows. A direct factorisation of a
// kNN graph in colour space fills in badly: 83 ms for 5,000 points. ws.rhs holds B and
// ws.x receives the solution, both row-major n x w.
template <int W>
void conjugate_gradients(Workspace& ws, int w, double tol) {
  if constexpr (W > 0) w = W;
  const Laplacian& L = ws.L;
  const int n = L.rows();
  const std::size_t size = std::size_t(n) * w;
  const int chunks = std::max(1, (n + kChunk - 1) / kChunk);
  std::vector<double>&X = ws.x, &R = ws.r, &P = ws.pv, &Q = ws.q, &inv_diag = ws.inv_diag, &part = ws.part;
  X.assign(size, 0.0);
  R.assign(ws.rhs.begin(), ws.rhs.end());
  P.resize(size);
  Q.resize(size);
  inv_diag.resize(n);
  for (int i = 0; i < n; ++i) inv_diag[i] = 1.0 / L.diagonal[i];
  // Per chunk and column partial sums (two kinds), reduced in chunk order.
  part.assign(std::size_t(chunks) * 2 * w, 0.0);  // the workspace holds the previous call's
  auto reduce = [&](int kind, std::vector<double>& out) {
    out.assign(w, 0.0);
    for (int c = 0; c < chunks; ++c)
      for (int j = 0; j < w; ++j) out[j] += part[(std::size_t(c) * 2 + kind) * w + j];
  };
  std::vector<double> rz, rr, bb, pq, rz_new, alpha(w), beta(w);
  for_chunks(n, [&](int c, int b, int e) {
    double* s = &part[std::size_t(c) * 2 * w];
    std::fill(s, s + 2 * w, 0.0);
    for (int i = b; i < e; ++i)
      for (int j = 0; j < w; ++j) {
        const double r = R[std::size_t(i) * w + j], z = r * inv_diag[i];
        P[std::size_t(i) * w + j] = z;
        s[j] += r * z, s[w + j] += r * r;
      }
  });
  reduce(0, rz);
  reduce(1, bb);
  rr = bb;
  const int max_iterations = std::max(1000, 2 * n);
  for (int it = 0; it < max_iterations; ++it) {
    bool done = true;
    for (int j = 0; j < w; ++j) done = done && rr[j] <= tol * tol * bb[j];
    if (done) return;
    // Q = L P and the column sums of P . Q.
    for_chunks(n, [&](int c, int b, int e) {
      double* s = &part[std::size_t(c) * 2 * w];
      std::fill(s, s + w, 0.0);
      for (int i = b; i < e; ++i) {
        const double* pi = &P[std::size_t(i) * w];
        double* qi = &Q[std::size_t(i) * w];
        if constexpr (W > 0) {  // a local accumulator: registers, no aliasing with P
          double acc[W];
          for (int j = 0; j < W; ++j) acc[j] = L.diagonal[i] * pi[j];
          for (int e2 = L.start[i]; e2 < L.start[i + 1]; ++e2) {
            const double* pc = &P[std::size_t(L.column[e2]) * W];
            const double v = L.weight[e2];
            for (int j = 0; j < W; ++j) acc[j] -= v * pc[j];
          }
          for (int j = 0; j < W; ++j) qi[j] = acc[j];
        } else {
          for (int j = 0; j < w; ++j) qi[j] = L.diagonal[i] * pi[j];
          for (int e2 = L.start[i]; e2 < L.start[i + 1]; ++e2) {
            const double* pc = &P[std::size_t(L.column[e2]) * w];
            const double v = L.weight[e2];
            for (int j = 0; j < w; ++j) qi[j] -= v * pc[j];
          }
        }
        for (int j = 0; j < w; ++j) s[j] += pi[j] * qi[j];
      }
    });
    reduce(0, pq);
    for (int j = 0; j < w; ++j) alpha[j] = pq[j] > 0 ? rz[j] / pq[j] : 0.0;
    // X += alpha P, R -= alpha Q, and the new r.z and r.r.
    for_chunks(n, [&](int c, int b, int e) {
      double* s = &part[std::size_t(c) * 2 * w];
      std::fill(s, s + 2 * w, 0.0);
      for (int i = b; i < e; ++i)
        for (int j = 0; j < w; ++j) {
          const std::size_t at = std::size_t(i) * w + j;
          X[at] += alpha[j] * P[at];
          const double r = R[at] -= alpha[j] * Q[at];
          s[j] += r * r * inv_diag[i], s[w + j] += r * r;
        }
    });
    reduce(0, rz_new);
    reduce(1, rr);
    for (int j = 0; j < w; ++j) beta[j] = rz[j] > 0 ? rz_new[j] / rz[j] : 0.0;
    rz.swap(rz_new);
    for_chunks(n, [&](int, int b, int e) {
      for (int i = b; i < e; ++i)
        for (int j = 0; j < w; ++j) {
          const std::size_t at = std::size_t(i) * w + j;
          P[at] = R[at] * inv_diag[i] + beta[j] * P[at];
        }
    });
  }
  throw Error("harmonic classifier: conjugate gradients did not converge in " + std::to_string(max_iterations) +
              " iterations");
}

void solve(Workspace& ws, int w, double tol) {
  switch (w) {
    case 1: return conjugate_gradients<1>(ws, w, tol);
    case 2: return conjugate_gradients<2>(ws, w, tol);
    case 3: return conjugate_gradients<3>(ws, w, tol);
    case 4: return conjugate_gradients<4>(ws, w, tol);
    case 5: return conjugate_gradients<5>(ws, w, tol);
    case 6: return conjugate_gradients<6>(ws, w, tol);
    case 7: return conjugate_gradients<7>(ws, w, tol);
    default: return conjugate_gradients<0>(ws, w, tol);
  }
}

int find_root(std::vector<int>& parent, int x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

}  // namespace

std::vector<int> k_nearest(const Eigen::MatrixXd& points, int k) {
  if (k < 1) throw Error("k nearest neighbours: k must be at least 1");
  const int n = int(points.rows()), d = int(points.cols());
  if (k >= n)
    throw Error("k nearest neighbours: " + std::to_string(k) + " neighbours of " + std::to_string(n) + " points asked");
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = points;
  KdTree tree;
  tree.build(rows.data(), n, d);
  std::vector<int> out;
  tree.k_nearest(k, out);
  return out;
}

HarmonicResult harmonic_classify(const Eigen::MatrixXd& XL, const std::vector<int>& ids,
                                 const Eigen::MatrixXd& XU, const HarmonicParams& p) {
  const int l = int(XL.rows()), u = int(XU.rows()), d = int(XL.cols());
  if (l == 0) throw Error("harmonic classifier: no labeled points (add marks first)");
  if (int(ids.size()) != l) throw Error("harmonic classifier: one region id per labeled point is needed");
  if (u > 0 && XU.cols() != XL.cols())
    throw Error("harmonic classifier: labeled and unlabeled points differ in dimension");
  if (!XL.allFinite() || !XU.allFinite()) throw Error("harmonic classifier: features must be finite");
  if (!(p.sigma > 0)) throw Error("harmonic classifier: sigma must be positive");
  if (p.knn < 1) throw Error("harmonic classifier: knn must be at least 1, got " + std::to_string(p.knn));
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
  Workspace& ws = workspace();

  // Identical unlabeled points (a transfer function maps many voxels to one colour) become
  // one node of multiplicity c; weights c_i c_j w_ij give the same harmonic solution, and a
  // kNN graph no longer falls apart into cliques of copies. Nodes: labeled, then unique.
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
  std::vector<double>& X = ws.coords;  // the graph's nodes, row-major
  X.resize(std::size_t(n) * d);
  for (int i = 0; i < l; ++i)
    for (int a = 0; a < d; ++a) X[std::size_t(i) * d + a] = XL(i, a);
  for (int q = 0; q < nu; ++q) std::copy_n(&Y[std::size_t(first[q]) * d], d, &X[std::size_t(l + q) * d]);
  const double inv_s2 = 1.0 / (p.sigma * p.sigma);
  auto weight = [&](int i, int j) {
    const double *x = &X[std::size_t(i) * d], *y = &X[std::size_t(j) * d];
    double d2 = 0;
    for (int a = 0; a < d; ++a) d2 += (x[a] - y[a]) * (x[a] - y[a]);
    return mult[i] * mult[j] * std::exp(-d2 * inv_s2);
  };

  // The graph as each node's neighbour list: the complete graph for small n, else the
  // symmetrised kNN graph ({i, j} when either is among the other's nearest).
  res.dense = n <= p.dense_max;
  auto &start = ws.start, &nb = ws.nb;
  start.assign(n + 1, 0);
  nb.clear();
  if (res.dense) {
    nb.reserve(std::size_t(n) * (n - 1));
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j)
        if (j != i) nb.push_back(j);
      start[i + 1] = int(nb.size());
    }
  } else {
    const int k = std::min(p.knn, n - 1);
    ws.tree.build(X.data(), n, d);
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
  auto& w = ws.w;
  w.resize(nb.size());
  tbb::parallel_for(tbb::blocked_range<int>(0, n, 512), [&](const auto& r) {
    for (int i = r.begin(); i < r.end(); ++i)
      for (int e = start[i]; e < start[i + 1]; ++e) w[e] = weight(i, nb[e]);
  });

  // Unlabeled points whose component has no labeled point get no harmonic value.
  auto& parent = ws.parent;
  parent.resize(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (int i = 0; i < n; ++i)
    for (int e = start[i]; e < start[i + 1]; ++e)
      if (w[e] > 0 && nb[e] > i) ++res.edges, parent[find_root(parent, i)] = find_root(parent, nb[e]);
  std::vector<bool> labeled_root(n, false);
  for (int i = 0; i < l; ++i) labeled_root[find_root(parent, i)] = true;
  std::vector<int> row(u, -1);  // unlabeled point -> row of the reduced system
  auto& qrow = ws.qrow;
  qrow.assign(nu, -1);
  int nr = 0;
  for (int q = 0; q < nu; ++q)
    if (labeled_root[find_root(parent, l + q)]) qrow[q] = nr++;
  for (int j = 0; j < u; ++j) row[j] = qrow[uniq[j]], res.reached[j] = row[j] >= 0;
  if (nr == 0) return res;  // no unlabeled point shares a component with a labeled one

  // L_uu = D_uu - W_uu over the reached points; right-hand side W_ul f_l (row-major). In
  // multiclass mode the class scores of a reached point sum to one (L_uu 1 = W_ul 1), so
  // an iterative solve leaves out the last column and takes it from the others.
  const int cols = paper ? 1 : m;
  const int solved = paper || res.dense ? cols : m - 1;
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
  using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  RowMatrix f(nr, cols);
  if (res.dense) {
    Eigen::MatrixXd D = Eigen::MatrixXd::Zero(nr, nr);
    for (int r = 0; r < nr; ++r) {
      D(r, r) = L.diagonal[r];
      for (int e = L.start[r]; e < L.start[r + 1]; ++e) D(r, L.column[e]) = -L.weight[e];
    }
    Eigen::LLT<Eigen::MatrixXd> llt(D);
    if (llt.info() != Eigen::Success) throw Error("harmonic classifier: the graph Laplacian is singular");
    f = llt.solve(Eigen::Map<const RowMatrix>(rhs.data(), nr, cols));
  } else {
    solve(ws, solved, p.tolerance);
    f.leftCols(solved) = Eigen::Map<const RowMatrix>(ws.x.data(), nr, solved);
    if (solved < cols) f.col(m - 1) = Eigen::VectorXd::Ones(nr) - f.leftCols(m - 1).rowwise().sum();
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
