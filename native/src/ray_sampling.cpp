#include <sinew/error.h>
#include <sinew/ray_sampling.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <tuple>

namespace sinew {

namespace {

struct Frame {
  Eigen::Vector3d forward, right, up;
};

Frame camera_frame(const Camera& c) {
  Eigen::Vector3d f = c.look_at - c.origin;
  if (!(f.norm() > 0)) throw Error("camera: look_at must differ from origin");
  f.normalize();
  Eigen::Vector3d r = f.cross(c.up);
  if (!(r.norm() > 1e-9 * c.up.norm()) || !(c.up.norm() > 0))
    throw Error("camera: up must not be zero or parallel to the view direction");
  r.normalize();
  return {f, r, r.cross(f)};
}

// The 8 trilinear corners of index point p (clamped into the volume) and their weights.
template <typename F>
void for_each_corner(const Volume& v, const Eigen::Vector3d& p, F&& fn) {
  std::int64_t i0[3];
  double f[3];
  for (int a = 0; a < 3; ++a) {
    const double x = std::clamp(p[a], 0.0, double(v.dims[a] - 1));
    i0[a] = std::min<std::int64_t>(static_cast<std::int64_t>(x), std::max<std::int64_t>(v.dims[a] - 2, 0));
    f[a] = v.dims[a] > 1 ? x - double(i0[a]) : 0.0;
  }
  for (int c = 0; c < 8; ++c) {
    double w = 1;
    std::array<std::int64_t, 3> idx;
    for (int a = 0; a < 3; ++a) {
      const bool hi = (c >> a) & 1;
      w *= hi ? f[a] : 1 - f[a];
      idx[a] = std::min(i0[a] + hi, v.dims[a] - 1);
    }
    fn(idx, w);
  }
}

// The voxel that carries a sample's colour: of the 8 trilinear corners the one with the largest
// trilinear weight times opacity. In homogeneous tissue the nearest; on a surface (a sample
// interpolated between muscle and bone, opaque only through the bone) the opaque side's voxel,
// not the nearest one on the transparent side.
std::array<std::int64_t, 3> carrier_voxel(const Volume& v, const TransferFunction& tf, const Eigen::Vector3d& p) {
  std::array<std::int64_t, 3> best{};
  double best_score = -1;
  for_each_corner(v, p, [&](const std::array<std::int64_t, 3>& idx, double w) {
    const float value = v.at(idx[0], idx[1], idx[2]);
    // Ties (a transparent neighbourhood, equal weights) go to the nearest corner.
    const double score = w * ((std::isfinite(value) ? tf.evaluate(value)[3] : 0.0f) + 1e-6);
    if (score > best_score) best_score = score, best = idx;
  });
  return best;
}

}  // namespace

Ray camera_ray(const Camera& c, double px, double py) {
  if (c.width <= 0 || c.height <= 0) throw Error("camera: image size must be positive");
  const Frame fr = camera_frame(c);
  const double half = 0.5 * std::max(c.width, c.height);
  const double x = (px - 0.5 * c.width) / half, y = (0.5 * c.height - py) / half;
  if (c.type == Camera::Type::Perspective) {
    if (!(c.fov_deg > 0 && c.fov_deg < 180)) throw Error("camera: fov_deg must lie in (0, 180)");
    const double s = std::tan(0.5 * c.fov_deg * M_PI / 180.0);
    return {c.origin, (fr.forward + s * (x * fr.right + y * fr.up)).normalized()};
  }
  if (!(c.ortho_scale > 0)) throw Error("camera: ortho_scale must be positive");
  const double s = 0.5 * c.ortho_scale;
  return {c.origin + s * (x * fr.right + y * fr.up), fr.forward};
}

std::vector<std::array<int, 2>> brush_offsets(double radius_px) {
  if (std::isnan(radius_px)) throw Error("brush radius must be a number of pixels, got NaN");
  if (radius_px > kMaxBrushRadiusPx) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "brush radius %g px exceeds the limit of %g px", radius_px,
                  kMaxBrushRadiusPx);
    throw Error(buf);
  }
  std::vector<std::array<int, 2>> offsets{{0, 0}};
  const int r = static_cast<int>(std::floor(std::max(0.0, radius_px)));
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx)
      if ((dx || dy) && dx * dx + dy * dy <= radius_px * radius_px) offsets.push_back({dx, dy});
  return offsets;
}

std::vector<Ray> brush_rays(const Camera& c, double px, double py, double radius_px) {
  std::vector<Ray> rays;
  for (const auto& [dx, dy] : brush_offsets(radius_px)) rays.push_back(camera_ray(c, px + dx, py + dy));
  return rays;
}

Ray index_ray_to_world(const Volume& v, const Ray& r) {
  const Eigen::Matrix3d A = v.index_to_world.topLeftCorner<3, 3>();
  return {A * r.origin + v.index_to_world.block<3, 1>(0, 3), A * r.direction};
}

float trilinear(const Volume& v, const Eigen::Vector3d& p) {
  double acc = 0;
  for_each_corner(v, p, [&](const std::array<std::int64_t, 3>& idx, double w) {
    if (w != 0) acc += w * v.at(idx[0], idx[1], idx[2]);
  });
  return static_cast<float>(acc);
}

RayResult sample_ray(const Volume& v, const TransferFunction& tf, const Ray& world_ray,
                     const RaySamplingParams& p) {
  if (!(p.step > 0)) throw Error("ray sampling: step must be positive");
  if (p.representatives < 1) throw Error("ray sampling: representatives must be at least 1");
  RayResult out;
  if (!(world_ray.direction.norm() > 0) || !world_ray.origin.allFinite() || !world_ray.direction.allFinite())
    throw Error("ray sampling: a ray needs a finite origin and a non-zero direction");
  const Eigen::Matrix3d A = v.index_to_world.topLeftCorner<3, 3>();
  const Eigen::Matrix3d Ainv = A.inverse();
  const Eigen::Vector3d d_world = world_ray.direction.normalized();
  const Eigen::Vector3d o = Ainv * (world_ray.origin - v.index_to_world.block<3, 1>(0, 3));
  const Eigen::Vector3d d = Ainv * d_world;  // index units per world unit

  // Slab clipping against the voxel box [-0.5, n - 0.5].
  double t0 = -std::numeric_limits<double>::infinity(), t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double lo = -0.5, hi = double(v.dims[a]) - 0.5;
    if (std::abs(d[a]) < 1e-15) {
      if (o[a] < lo || o[a] > hi) return out;
      continue;
    }
    double ta = (lo - o[a]) / d[a], tb = (hi - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  t0 = std::max(t0, 0.0);  // only in front of the ray origin
  if (!(t1 > t0)) return out;
  out.hit = true;
  out.t_enter = t0;
  out.t_exit = t1;

  const double dt = p.step / d.norm();
  const auto n_steps = static_cast<std::int64_t>(std::floor((t1 - t0) / dt));
  double acc_rgb[3] = {0, 0, 0}, acc_a = 0;
  // Group running means, and per group the member sample indices.
  std::vector<std::array<double, 3>> means;
  std::vector<int> counts;
  bool gap = false;
  for (std::int64_t s = 0; s <= n_steps; ++s) {
    const double t = t0 + (double(s) + 0.5) * dt;
    if (t >= t1) break;
    const Eigen::Vector3d pos = o + t * d;
    const float value = trilinear(v, pos);
    if (!std::isfinite(value)) {
      gap = true;
      continue;
    }
    const RGBA c = tf.evaluate_step(value, static_cast<float>(p.step));
    double w = 0;
    if (acc_a < p.termination) {
      w = (1 - acc_a) * c[3];
      for (int k = 0; k < 3; ++k) acc_rgb[k] += w * c[k];
      acc_a += w;
    }
    // min_alpha is per voxel; compare with the same step correction.
    const float min_a = 1.0f - std::pow(1.0f - p.min_alpha, static_cast<float>(p.step));
    if (c[3] < min_a) {
      gap = true;
      continue;
    }
    const std::array<std::int64_t, 3> idx = carrier_voxel(v, tf, pos);
    double dist2 = std::numeric_limits<double>::infinity();
    if (!means.empty()) {
      dist2 = 0;
      for (int k = 0; k < 3; ++k) dist2 += (c[k] - means.back()[k]) * (c[k] - means.back()[k]);
    }
    // A new group where the colour leaves the group's mean, or after empty space.
    if (gap || dist2 > double(p.group_tolerance) * p.group_tolerance) {
      gap = false;
      means.push_back({0, 0, 0});
      counts.push_back(0);
    }
    auto& m = means.back();
    const int n = ++counts.back();
    for (int k = 0; k < 3; ++k) m[k] += (c[k] - m[k]) / n;
    out.samples.push_back({t, static_cast<std::int64_t>(v.index(idx[0], idx[1], idx[2])), c,
                           static_cast<int>(means.size()) - 1, static_cast<float>(w)});
    if (p.visible_only && acc_a >= p.termination) break;
  }
  if (acc_a > 0)
    out.observed = {float(acc_rgb[0] / acc_a), float(acc_rgb[1] / acc_a), float(acc_rgb[2] / acc_a),
                    float(acc_a)};

  // Representatives: the samples of each group closest to the group's mean colour.
  std::size_t begin = 0;
  while (begin < out.samples.size()) {
    const int g = out.samples[begin].group;
    std::size_t end = begin;
    while (end < out.samples.size() && out.samples[end].group == g) ++end;
    // Closest to the mean colour; among equal colours, closest to the group's middle, away
    // from its partial-volume ends.
    std::vector<std::tuple<double, double, int>> by_dist;
    const double mid = 0.5 * double(begin + end - 1);
    for (std::size_t i = begin; i < end; ++i) {
      double d2 = 0;
      for (int k = 0; k < 3; ++k) d2 += (out.samples[i].color[k] - means[g][k]) * (out.samples[i].color[k] - means[g][k]);
      by_dist.emplace_back(d2, std::abs(double(i) - mid), static_cast<int>(i));
    }
    const std::size_t keep =
        int(by_dist.size()) < p.min_group_samples ? 0 : std::min<std::size_t>(p.representatives, by_dist.size());
    std::partial_sort(by_dist.begin(), by_dist.begin() + keep, by_dist.end());
    for (std::size_t i = 0; i < keep; ++i) out.representatives.push_back(std::get<2>(by_dist[i]));
    begin = end;
  }
  return out;
}

std::vector<int> visible_samples(const RayResult& r, float share) {
  std::vector<int> order(r.samples.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = int(i);
  // Heaviest first; equal weights in ray order (the nearer is seen first).
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return r.samples[a].weight > r.samples[b].weight; });
  const double goal = double(share) * r.observed[3];
  double acc = 0;
  std::size_t keep = 0;
  while (keep < order.size() && acc < goal && r.samples[order[keep]].weight > 0) acc += r.samples[order[keep++]].weight;
  order.resize(keep);
  std::sort(order.begin(), order.end());
  return order;
}

}  // namespace sinew
