#pragma once
/// @file block_cg.h
/// @brief Jacobi-preconditioned block conjugate gradients: all right-hand sides of a graph
/// Laplacian system at once, deterministic for any thread count.
///
/// Private to sinew_core; it serves the harmonic classifier (harmonic.cpp) the way OpenVDB's
/// math/ConjGradient.h serves tools/PoissonSolver.h. Why our own: Eigen's sparse solvers take
/// one right-hand side at a time and allocate per call, and a direct factorisation of a kNN
/// graph in colour space fills in badly (SimplicialLDLT: 83 ms for 5,000 points, the whole
/// block CG about 6 ms).
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <cstddef>
#include <vector>

namespace sinew::detail {

/// A symmetric positive definite system L = D - W in compressed rows (the harmonic
/// classifier's L_uu = D_uu - W_uu): the diagonal apart, the off-diagonal weights stored
/// positive (the matrix's entries are their negatives).
struct Laplacian {
  std::vector<double> diagonal;
  std::vector<int> start;  // row r's entries are [start[r], start[r + 1])
  std::vector<int> column;
  std::vector<double> weight;
  int rows() const { return int(diagonal.size()); }
};

/// The solver's arrays, kept by the caller between solves: a fresh megabyte costs about
/// 0.5 ms of page faults on the machines measured, and a solve touches several.
struct BlockCgScratch {
  std::vector<double> x;  // the solution, row-major rows x columns
  std::vector<double> r, p, q, inv_diag, part;
};

struct BlockCgResult {
  bool converged = false;
  int max_iterations = 0;  // the iteration limit: max(1000, 2 rows)
};

/// Rows are processed in fixed chunks, each reducing into its own slot, so the sums (and the
/// solution) do not depend on the thread count.
constexpr int kCgChunk = 4096;

/// Solves L X = B for all w columns at once, starting from X = 0, until every column's
/// residual r satisfies |r| <= tol |b|. Each iteration reads the matrix once, in three fused
/// passes over the rows.
/// @tparam W    the column count when known at compile time (for the compiler to unroll and
///              keep a row's columns in registers); 0: any, given by w
/// @param L     the system; its diagonal must be positive
/// @param rhs   B, row-major rows x w
/// @param w     columns of B
/// @param tol   relative residual per column
/// @param s     scratch; s.x receives X, row-major rows x w
template <int W>
BlockCgResult block_cg_columns(const Laplacian& L, const std::vector<double>& rhs, int w, double tol,
                               BlockCgScratch& s) {
  if constexpr (W > 0) w = W;
  const int n = L.rows();
  const std::size_t size = std::size_t(n) * w;
  const int chunks = std::max(1, (n + kCgChunk - 1) / kCgChunk);
  // fn(chunk, begin, end) over the chunks: on the calling thread below 8 chunks (waking the
  // thread pool costs more than a pass over a small system), else in parallel. A local
  // lambda, not a function template, so the compiler inlines every pass into this one.
  auto for_chunks = [n](auto&& fn) {
    const int count = (n + kCgChunk - 1) / kCgChunk;
    if (n < 8 * kCgChunk) {
      for (int c = 0; c < count; ++c) fn(c, c * kCgChunk, std::min(n, (c + 1) * kCgChunk));
      return;
    }
    tbb::parallel_for(tbb::blocked_range<int>(0, count, 1), [&](const auto& r) {
      for (int c = r.begin(); c < r.end(); ++c) fn(c, c * kCgChunk, std::min(n, (c + 1) * kCgChunk));
    }, tbb::simple_partitioner());
  };
  std::vector<double>&X = s.x, &R = s.r, &P = s.p, &Q = s.q, &inv_diag = s.inv_diag, &part = s.part;
  X.assign(size, 0.0);
  R.assign(rhs.begin(), rhs.end());
  P.resize(size);
  Q.resize(size);
  inv_diag.resize(n);
  for (int i = 0; i < n; ++i) inv_diag[i] = 1.0 / L.diagonal[i];
  // Per chunk and column partial sums (two kinds), reduced in chunk order.
  part.assign(std::size_t(chunks) * 2 * w, 0.0);  // the scratch holds the previous solve's
  auto reduce = [&](int kind, std::vector<double>& out) {
    out.assign(w, 0.0);
    for (int c = 0; c < chunks; ++c)
      for (int j = 0; j < w; ++j) out[j] += part[(std::size_t(c) * 2 + kind) * w + j];
  };
  std::vector<double> rz, rr, bb, pq, rz_new, alpha(w), beta(w);
  for_chunks([&](int c, int b, int e) {
    double* sum = &part[std::size_t(c) * 2 * w];
    std::fill(sum, sum + 2 * w, 0.0);
    for (int i = b; i < e; ++i)
      for (int j = 0; j < w; ++j) {
        const double r = R[std::size_t(i) * w + j], z = r * inv_diag[i];
        P[std::size_t(i) * w + j] = z;
        sum[j] += r * z, sum[w + j] += r * r;
      }
  });
  reduce(0, rz);
  reduce(1, bb);
  rr = bb;
  BlockCgResult result;
  result.max_iterations = std::max(1000, 2 * n);
  for (int it = 0; it < result.max_iterations; ++it) {
    bool done = true;
    for (int j = 0; j < w; ++j) done = done && rr[j] <= tol * tol * bb[j];
    if (done) {
      result.converged = true;
      return result;
    }
    // Q = L P and the column sums of P . Q.
    for_chunks([&](int c, int b, int e) {
      double* sum = &part[std::size_t(c) * 2 * w];
      std::fill(sum, sum + w, 0.0);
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
        for (int j = 0; j < w; ++j) sum[j] += pi[j] * qi[j];
      }
    });
    reduce(0, pq);
    for (int j = 0; j < w; ++j) alpha[j] = pq[j] > 0 ? rz[j] / pq[j] : 0.0;
    // X += alpha P, R -= alpha Q, and the new r.z and r.r.
    for_chunks([&](int c, int b, int e) {
      double* sum = &part[std::size_t(c) * 2 * w];
      std::fill(sum, sum + 2 * w, 0.0);
      for (int i = b; i < e; ++i)
        for (int j = 0; j < w; ++j) {
          const std::size_t at = std::size_t(i) * w + j;
          X[at] += alpha[j] * P[at];
          const double r = R[at] -= alpha[j] * Q[at];
          sum[j] += r * r * inv_diag[i], sum[w + j] += r * r;
        }
    });
    reduce(0, rz_new);
    reduce(1, rr);
    for (int j = 0; j < w; ++j) beta[j] = rz[j] > 0 ? rz_new[j] / rz[j] : 0.0;
    rz.swap(rz_new);
    for_chunks([&](int, int b, int e) {
      for (int i = b; i < e; ++i)
        for (int j = 0; j < w; ++j) {
          const std::size_t at = std::size_t(i) * w + j;
          P[at] = R[at] * inv_diag[i] + beta[j] * P[at];
        }
    });
  }
  return result;
}

/// block_cg_columns with the column count unrolled for 1 to 7 columns (the harmonic
/// classifier solves one per region but one), any count otherwise.
inline BlockCgResult block_cg(const Laplacian& L, const std::vector<double>& rhs, int w, double tol,
                              BlockCgScratch& s) {
  switch (w) {
    case 1: return block_cg_columns<1>(L, rhs, w, tol, s);
    case 2: return block_cg_columns<2>(L, rhs, w, tol, s);
    case 3: return block_cg_columns<3>(L, rhs, w, tol, s);
    case 4: return block_cg_columns<4>(L, rhs, w, tol, s);
    case 5: return block_cg_columns<5>(L, rhs, w, tol, s);
    case 6: return block_cg_columns<6>(L, rhs, w, tol, s);
    case 7: return block_cg_columns<7>(L, rhs, w, tol, s);
    default: return block_cg_columns<0>(L, rhs, w, tol, s);
  }
}

}  // namespace sinew::detail
