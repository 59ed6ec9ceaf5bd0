// Penetration check on a label volume (paper section 5.2): the path a contour vertex sweeps
// about the medial axis, looked up voxel by voxel in index coordinates.
#include "label_lookup.h"
#include "message.h"

#include <sinew/contour.h>
#include <sinew/error.h>
#include <sinew/penetration.h>

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

namespace sinew {

namespace {

using detail::fmt;
using detail::LabelLookup;

struct Allowed {
  explicit Allowed(const std::vector<int>& ids) : ids_(ids) {
    if (ids.empty()) throw Error("penetration check: no allowed region ids given");
  }
  bool operator()(int id) const { return std::find(ids_.begin(), ids_.end(), id) != ids_.end(); }
  const std::vector<int>& ids_;
};

// Checks station i on one side (sign +1: the side of the normal). Returns true when clear.
// depth (world units) > 0: a boundary point collides only where the region it lies in is not
// allowed this far inside the boundary too.
bool check_station(const MuscleShape& sh, const LabelLookup& L, const Allowed& ok, int i, double side, double depth,
                   PenetrationResult& res) {
  const double step = 0.5 * L.min_spacing();
  const double a0 = side > 0 ? -0.5 * M_PI : 0.5 * M_PI;
  // The half boundary swept, in index coordinates with the angles tabled: the inward search
  // below looks up thousands of points per station.
  double r_max = 0.0;
  for (int k = 0; k <= 16; ++k) r_max = std::max(r_max, sh.boundary_offset(i, a0 + M_PI * k / 16).norm());
  const int angles = std::max(8, int(std::ceil(M_PI * r_max / step)));
  const Eigen::Vector3d c = L.index_of(sh.centre[i]);
  thread_local std::vector<Eigen::Vector3d> dirs;
  dirs.resize(angles + 1);
  for (int k = 0; k <= angles; ++k) dirs[k] = L.index_dir(sh.boundary_offset(i, a0 + M_PI * k / angles));
  const double w = sh.half_width[i];
  auto index_point = [&](double r, int k) { return Eigen::Vector3d(c + r * dirs[k]); };
  auto point = [&](double r, int k) { return sh.cross_section_point(i, r, a0 + M_PI * k / angles); };
  res.stations.push_back(i);
  int hit_k = -1, hit_label = 0;
  for (int k = 0; k <= angles && hit_k < 0; ++k) {
    const int id = L.at_index(index_point(1.0, k));
    if (ok(id)) continue;
    const double length = (point(1.0, k) - sh.centre[i]).norm();
    if (depth > 0 && length > 0 && L.at_index(index_point(std::max(0.0, 1.0 - depth / length), k)) != id) continue;
    hit_k = k, hit_label = id;
  }
  if (hit_k < 0) {
    res.safe_half_width.push_back(w);
    return true;
  }
  // Shrink the path inwards, half a voxel at a time, until it is clear at two successive
  // radii (a margin for the paths between sampled angles); report the inner one.
  const int radial = std::max(2, int(std::ceil(r_max / step)));
  // A ring that collides usually does so at the angle where the last one did: try it first.
  int last = hit_k;
  auto ring_clear = [&](int s) {
    if (!ok(L.at_index(index_point(double(s) / radial, last)))) return false;
    for (int k = 0; k <= angles; ++k)
      if (!ok(L.at_index(index_point(double(s) / radial, k)))) {
        last = k;
        return false;
      }
    return true;
  };
  double safe = 0.0;
  bool outer_clear = false;
  for (int s = radial - 1; s >= 0; --s) {
    const bool clear = ring_clear(s);
    if (clear && outer_clear) {
      safe = double(s) / radial;
      break;
    }
    outer_clear = clear;
  }
  res.ok = false;
  res.colliding_stations.push_back(i);
  res.hit_points.push_back(point(1.0, hit_k));
  res.hit_labels.push_back(hit_label);
  res.safe_half_width.push_back(safe * w);
  return false;
}

void finish(const MuscleSpec& spec, PenetrationResult& r) {
  if (r.ok) return;
  std::ostringstream s;
  s << "muscle '" << spec.name << "' leaves its allowed regions at " << r.colliding_stations.size()
    << " station(s); first at station " << r.colliding_stations.front() << " near "
    << fmt(r.hit_points.front());
  r.message = s.str();
}

// How deep a wall must reach into a muscle to refuse it. A fitted muscle's sections already
// stop at the walls, so what touches its boundary there is a wall's edge voxel, partial volume
// a classification is not sure of (the strokes win inside their outline); a wall reaching a
// voxel into it is the artist's stroke across it.
double wall_depth(const MuscleSpec& spec, const LabelLookup& L) {
  return spec.shape == CrossSectionShape::Fitted ? L.min_spacing() : 0.0;
}

}  // namespace

void check_inside_volume(const std::string& name, const MuscleShape& shape, const Volume& volume) {
  const Eigen::Matrix4d inv = volume.index_to_world.inverse();
  for (int i = 0; i < shape.stations(); ++i)
    for (const auto* side : {&shape.side_a, &shape.side_b}) {
      const Eigen::Vector3d& p = (*side)[i];
      if (!volume.contains_index(inv.topLeftCorner<3, 3>() * p + inv.block<3, 1>(0, 3)))
        throw Error("muscle '" + name + "' lies outside the volume at station " + std::to_string(i) + " near " +
                    fmt(p) + "; draw its strokes inside the CT");
    }
}

PenetrationResult check_penetration(const MuscleSpec& spec, const MuscleShape& sh, const Volume& labels,
                                    const std::vector<int>& allowed_ids, int contour, int control_point) {
  if (contour != 0 && contour != 1) throw Error("penetration check: contour must be 0 (a) or 1 (b)");
  const LabelLookup L(labels);
  const Allowed ok(allowed_ids);
  const auto& curve = (contour == 0 ? spec.contour_a : spec.contour_b).curve;
  const auto& params = contour == 0 ? sh.param_a : sh.param_b;
  const auto& side_pts = contour == 0 ? sh.side_a : sh.side_b;
  std::pair<double, double> sup{0.0, 1.0};
  if (control_point >= 0) {
    if (std::size_t(control_point) >= curve.control_points().size())
      throw Error("penetration check: contour has no control point " + std::to_string(control_point));
    sup = curve.support(control_point);
  }
  PenetrationResult res;
  for (int i = 0; i < sh.stations(); ++i) {
    if (params[i] < sup.first || params[i] > sup.second) continue;
    const double side = (side_pts[i] - sh.centre[i]).dot(sh.normal[i]) >= 0 ? 1.0 : -1.0;
    check_station(sh, L, ok, i, side, wall_depth(spec, L), res);
  }
  finish(spec, res);
  return res;
}

PenetrationResult check_muscle_penetration(const MuscleSpec& spec, const MuscleShape& sh, const Volume& labels,
                                           const std::vector<int>& allowed_ids) {
  const LabelLookup L(labels);
  const Allowed ok(allowed_ids);
  PenetrationResult res;
  for (int i = 0; i < sh.stations(); ++i) {
    PenetrationResult side;
    const bool a = check_station(sh, L, ok, i, 1.0, wall_depth(spec, L), side);
    const bool b = check_station(sh, L, ok, i, -1.0, wall_depth(spec, L), side);
    res.stations.push_back(i);
    res.safe_half_width.push_back(std::min(side.safe_half_width[0], side.safe_half_width[1]));
    if (a && b) continue;
    res.ok = false;
    res.colliding_stations.push_back(i);
    res.hit_points.push_back(side.hit_points.front());
    res.hit_labels.push_back(side.hit_labels.front());
  }
  finish(spec, res);
  return res;
}

ShrinkResult shrink_to_fit(const MuscleSpec& spec, const Volume& labels, const std::vector<int>& allowed_ids,
                           int rounds, const ShapeContext& context) {
  if (rounds < 1) throw Error("shrink to fit: rounds must be >= 1");
  // The narrowest a cross-section is made (of its drawn half-width): a muscle squeezed thinner
  // than this is not the muscle the user drew, and its axis is what collides.
  constexpr double kMinFraction = 0.15;
  constexpr int kEase = 2;  // stations each side a shrink spreads to, so the refit has no notch
  ShrinkResult res{spec, {}, 0};
  for (;; ++res.rounds) {
    const MuscleShape sh = build_shape(res.spec, context);
    res.check = check_muscle_penetration(res.spec, sh, labels, allowed_ids);
    if (res.check.ok || res.rounds == rounds) return res;
    const int n = sh.stations();
    std::vector<double> f(n, 1.0);
    for (int i = 0; i < n; ++i)
      if (sh.half_width[i] > 0) f[i] = std::min(1.0, res.check.safe_half_width[i] / sh.half_width[i]);
    // Later rounds shrink a little past the safe width: the refit smooths the sides outwards.
    const double margin = res.rounds == 0 ? 1.0 : 0.92;
    std::vector<Eigen::Vector3d> a(n), b(n);
    for (int i = 0; i < n; ++i) {
      double fi = 1.0;
      for (int j = std::max(0, i - kEase); j <= std::min(n - 1, i + kEase); ++j) fi = std::min(fi, f[j]);
      if (fi < 1.0) fi = std::max(kMinFraction, fi * margin);
      a[i] = sh.centre[i] + fi * (sh.side_a[i] - sh.centre[i]);
      b[i] = sh.centre[i] + fi * (sh.side_b[i] - sh.centre[i]);
    }
    res.spec.contour_a = fit_contour(res.spec.contour_a.plane, a, int(res.spec.contour_a.curve.control_points().size()),
                                     "the shrunk contour a of '" + spec.name + "'");
    res.spec.contour_b = fit_contour(res.spec.contour_b.plane, b, int(res.spec.contour_b.curve.control_points().size()),
                                     "the shrunk contour b of '" + spec.name + "'");
  }
}

}  // namespace sinew
