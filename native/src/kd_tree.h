#pragma once
/// @file kd_tree.h
/// @brief A k-d tree for the k nearest neighbours of every point of a set, in parallel.
///
/// Private to sinew_core. It serves the harmonic classifier's sparse graph (harmonic.cpp:
/// the kNN graph in colour space) and the public sinew::k_nearest. Queries are exact
/// (Euclidean), nearest first, ties to the point found first, so the neighbour lists do not
/// depend on the thread count.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>
#include <limits>
#include <numeric>
#include <vector>

namespace sinew::detail {

/// The points are stored in tree order, so that a leaf's points are contiguous; the search
/// prunes a subtree by its box's distance to the query (Arya and Mount's incremental
/// distance). build() reuses the arrays of the previous build: the harmonic classifier keeps
/// one tree per thread, and fresh arrays cost page faults on every call.
class KdTree {
 public:
  /// @param pts  n points of dimension d, row-major; read only during the call
  /// @param n    number of points
  /// @param d    dimension (3 for colours takes a path unrolled at compile time)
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

  /// The k nearest other points of each point, nearest first: row i of out (n x k), in the
  /// numbering of the points given to build(). Needs k < n.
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

  // Splits [begin, end) of order_ at the median of its widest axis, down to leaves of kLeaf.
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

}  // namespace sinew::detail
