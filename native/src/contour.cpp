// Contours: least-squares cubic B-spline fits of strokes drawn on a slicing plane.
#include "message.h"

#include <sinew/contour.h>
#include <sinew/error.h>

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>

namespace sinew {

namespace {

using detail::fmt;

constexpr int kDegree = 3;

// Span index k with knots[k] <= t < knots[k+1] (the last span for t = 1).
int find_span(const std::vector<double>& U, int n, double t) {
  if (t >= U[n]) return n - 1;
  if (t <= U[kDegree]) return kDegree;
  const auto it = std::upper_bound(U.begin() + kDegree, U.begin() + n + 1, t);
  return int(it - U.begin()) - 1;
}

// The kDegree + 1 basis functions that are non-zero in `span` (Piegl & Tiller A2.2).
void basis(const std::vector<double>& U, int span, double t, double N[kDegree + 1]) {
  double left[kDegree + 1], right[kDegree + 1];
  N[0] = 1.0;
  for (int j = 1; j <= kDegree; ++j) {
    left[j] = t - U[span + 1 - j];
    right[j] = U[span + j] - t;
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      const double tmp = N[r] / (right[r + 1] + left[j - r]);
      N[r] = saved + right[r + 1] * tmp;
      saved = left[j - r] * tmp;
    }
    N[j] = saved;
  }
}

bool segments_cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                    const Eigen::Vector2d& d) {
  auto orient = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    const double v = (q - p).x() * (r - p).y() - (q - p).y() * (r - p).x();
    return (v > 0) - (v < 0);
  };
  const int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
  if (o1 != o2 && o3 != o4 && o1 != 0 && o2 != 0 && o3 != 0 && o4 != 0) return true;
  auto on = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    return std::min(p.x(), q.x()) <= r.x() && r.x() <= std::max(p.x(), q.x()) &&
           std::min(p.y(), q.y()) <= r.y() && r.y() <= std::max(p.y(), q.y());
  };
  return (o1 == 0 && on(a, b, c)) || (o2 == 0 && on(a, b, d)) || (o3 == 0 && on(c, d, a)) ||
         (o4 == 0 && on(c, d, b));
}

}  // namespace

void SlicingPlane::validate() const {
  if (!origin.allFinite() || !u.allFinite() || !v.allFinite())
    throw Error("slicing plane: origin and axes must be finite numbers");
  const double lu = u.norm(), lv = v.norm();
  if (lu == 0.0 || lv == 0.0) throw Error("slicing plane: an in-plane axis has zero length");
  if (u.cross(v).norm() <= 1e-6 * lu * lv)
    throw Error("slicing plane: the two in-plane axes are parallel, so they span no plane");
}

Eigen::Vector3d SlicingPlane::normal() const { return u.cross(v).normalized(); }

Eigen::Vector2d SlicingPlane::to_plane(const Eigen::Vector3d& p) const {
  // Least squares in the (possibly non-orthogonal) basis u, v.
  Eigen::Matrix<double, 3, 2> B;
  B << u, v;
  return (B.transpose() * B).ldlt().solve(B.transpose() * (p - origin));
}

BSplineCurve::BSplineCurve(std::vector<Eigen::Vector2d> control_points) : ctrl_(std::move(control_points)) {
  if (ctrl_.size() < kDegree + 1)
    throw Error("a cubic B-spline needs at least 4 control points, got " + std::to_string(ctrl_.size()));
  for (const auto& p : ctrl_)
    if (!p.allFinite()) throw Error("B-spline control points must be finite numbers");
}

void BSplineCurve::set_control_point(std::size_t i, const Eigen::Vector2d& p) {
  if (i >= ctrl_.size())
    throw Error("control point " + std::to_string(i) + " does not exist (the curve has " +
                std::to_string(ctrl_.size()) + ")");
  if (!p.allFinite()) throw Error("B-spline control points must be finite numbers");
  ctrl_[i] = p;
}

std::vector<double> BSplineCurve::knots() const {
  const int n = int(ctrl_.size());
  std::vector<double> U(n + kDegree + 1);
  const int spans = n - kDegree;
  for (int i = 0; i < int(U.size()); ++i) {
    const int k = std::clamp(i - kDegree, 0, spans);
    U[i] = double(k) / spans;
  }
  return U;
}

Eigen::Vector2d BSplineCurve::evaluate(double t) const {
  if (ctrl_.empty()) throw Error("evaluating an empty B-spline");
  const auto U = knots();
  const int n = int(ctrl_.size());
  t = std::clamp(t, 0.0, 1.0);
  const int span = find_span(U, n, t);
  double N[kDegree + 1];
  basis(U, span, t, N);
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  for (int j = 0; j <= kDegree; ++j) p += N[j] * ctrl_[span - kDegree + j];
  return p;
}

std::pair<double, double> BSplineCurve::support(std::size_t i) const {
  const auto U = knots();
  return {U[i], U[i + kDegree + 1]};
}

BSplineCurve BSplineCurve::reversed() const {
  return BSplineCurve(std::vector<Eigen::Vector2d>(ctrl_.rbegin(), ctrl_.rend()));
}

std::vector<Eigen::Vector3d> Contour::control_points_world() const {
  std::vector<Eigen::Vector3d> out;
  for (const auto& p : curve.control_points()) out.push_back(plane.to_world(p));
  return out;
}

namespace {

// Dense samples of a contour with their cumulative world arc length.
void dense_samples(const Contour& c, std::vector<double>& t, std::vector<double>& s) {
  const int m = 64 * int(c.curve.control_points().size()) + 1;
  t.resize(m);
  s.resize(m);
  Eigen::Vector3d prev = c.evaluate(0.0);
  s[0] = 0.0;
  t[0] = 0.0;
  for (int k = 1; k < m; ++k) {
    t[k] = double(k) / (m - 1);
    const Eigen::Vector3d p = c.evaluate(t[k]);
    s[k] = s[k - 1] + (p - prev).norm();
    prev = p;
  }
}

}  // namespace

double Contour::length() const {
  std::vector<double> t, s;
  dense_samples(*this, t, s);
  return s.back();
}

std::vector<Eigen::Vector3d> Contour::resample(int n, std::vector<double>* params) const {
  if (n < 2) throw Error("resampling a contour needs at least 2 points, got " + std::to_string(n));
  std::vector<double> t, s;
  dense_samples(*this, t, s);
  std::vector<Eigen::Vector3d> out(n);
  if (params) params->resize(n);
  std::size_t k = 1;
  for (int i = 0; i < n; ++i) {
    const double target = s.back() * i / (n - 1);
    while (k + 1 < s.size() && s[k] < target) ++k;
    const double ds = s[k] - s[k - 1];
    const double a = ds > 0 ? std::clamp((target - s[k - 1]) / ds, 0.0, 1.0) : 0.0;
    const double ti = t[k - 1] + a * (t[k] - t[k - 1]);
    out[i] = evaluate(ti);
    if (params) (*params)[i] = ti;
  }
  return out;
}

Contour fit_contour(const SlicingPlane& plane, const std::vector<Eigen::Vector3d>& stroke,
                    int control_points, const std::string& what) {
  plane.validate();
  if (stroke.size() < 4)
    throw Error(what + " has " + std::to_string(stroke.size()) + " points; a stroke needs at least 4");
  if (stroke.size() > 20000)
    throw Error(what + " has " + std::to_string(stroke.size()) + " points; simplify it to at most 20000");
  for (const auto& p : stroke)
    if (!p.allFinite()) throw Error(what + " has a point that is not a finite number");
  // Grease pencil repeats points where the pen rests; repeated points carry no shape.
  std::vector<Eigen::Vector2d> q;
  const double scale = std::max(plane.u.norm(), plane.v.norm());
  for (const auto& p : stroke) {
    const Eigen::Vector2d st = plane.to_plane(p);
    if (q.empty() || (plane.to_world(st) - plane.to_world(q.back())).norm() > 1e-9 * scale) q.push_back(st);
  }
  if (q.size() == 1) throw Error(what + " has zero length (all its points coincide)");
  if (q.size() < 4)
    throw Error(what + " has only " + std::to_string(q.size()) + " distinct points; a stroke needs at least 4");
  const int m = int(q.size());
  for (int i = 0; i + 1 < m; ++i)
    for (int j = i + 2; j + 1 < m; ++j)
      if (segments_cross(q[i], q[i + 1], q[j], q[j + 1]))
        throw Error(what + " crosses itself near " + fmt(plane.to_world(q[j])) +
                    "; draw each side of the muscle as one simple line");

  const int n = control_points == 0 ? std::clamp(m / 4, 4, 10) : control_points;
  if (n < 4) throw Error("a contour needs at least 4 control points, asked for " + std::to_string(n));
  if (n > m)
    throw Error(what + " has " + std::to_string(m) + " distinct points, fewer than the " +
                std::to_string(n) + " control points asked for");

  // Chord-length parameters, measured in world units.
  std::vector<double> u(m, 0.0);
  for (int k = 1; k < m; ++k) u[k] = u[k - 1] + (plane.to_world(q[k]) - plane.to_world(q[k - 1])).norm();
  for (int k = 1; k < m; ++k) u[k] /= u[m - 1];

  // End points are kept; the interior control points solve the least-squares problem. A tiny
  // second-difference penalty keeps it well posed when a knot span holds no sample.
  BSplineCurve tmpl(std::vector<Eigen::Vector2d>(n, Eigen::Vector2d::Zero()));
  const auto U = tmpl.knots();
  const int free = n - 2;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(free, free);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(free, 2);
  for (int k = 0; k < m; ++k) {
    const int span = find_span(U, n, u[k]);
    double N[kDegree + 1];
    basis(U, span, u[k], N);
    Eigen::Vector2d r = q[k];
    for (int j = 0; j <= kDegree; ++j) {
      const int idx = span - kDegree + j;
      if (idx == 0) r -= N[j] * q.front();
      if (idx == n - 1) r -= N[j] * q.back();
    }
    for (int a = 0; a <= kDegree; ++a) {
      const int ia = span - kDegree + a - 1;
      if (ia < 0 || ia >= free) continue;
      rhs.row(ia) += N[a] * r.transpose();
      for (int b = 0; b <= kDegree; ++b) {
        const int ib = span - kDegree + b - 1;
        if (ib >= 0 && ib < free) A(ia, ib) += N[a] * N[b];
      }
    }
  }
  const double lambda = 1e-6 * double(m) / n;
  for (int j = 0; j < n - 2; ++j) {  // penalise P[j] - 2 P[j+1] + P[j+2]
    const int idx[3] = {j - 1, j, j + 1};
    const double w[3] = {1.0, -2.0, 1.0};
    Eigen::Vector2d fixed = Eigen::Vector2d::Zero();
    if (j == 0) fixed += q.front();
    if (j + 2 == n - 1) fixed += q.back();
    for (int a = 0; a < 3; ++a) {
      if (idx[a] < 0 || idx[a] >= free) continue;
      rhs.row(idx[a]) -= lambda * w[a] * fixed.transpose();
      for (int b = 0; b < 3; ++b)
        if (idx[b] >= 0 && idx[b] < free) A(idx[a], idx[b]) += lambda * w[a] * w[b];
    }
  }
  const Eigen::MatrixXd P = A.ldlt().solve(rhs);
  std::vector<Eigen::Vector2d> ctrl(n);
  ctrl.front() = q.front();
  ctrl.back() = q.back();
  for (int j = 0; j < free; ++j) ctrl[j + 1] = P.row(j).transpose();
  for (const auto& c : ctrl)
    if (!c.allFinite()) throw Error(what + ": the B-spline fit failed (degenerate stroke)");
  return Contour{plane, BSplineCurve(std::move(ctrl))};
}

}  // namespace sinew
