// Penetration check and region context on a label volume (paper section 5.2; the automatic
// axis estimation the paper leaves as future work).
#include <sinew/context.h>
#include <sinew/error.h>
#include <sinew/ray_sampling.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

namespace sinew {

namespace {

// Nearest-voxel lookups of region ids at world points.
class LabelLookup {
 public:
  explicit LabelLookup(const Volume& v) : v_(v), to_index_(v.index_to_world.inverse()) {
    if (v.values.size() != v.voxel_count() || v.values.empty()) throw Error("label volume is empty");
  }
  Eigen::Vector3d index_of(const Eigen::Vector3d& p) const {
    return to_index_.topLeftCorner<3, 3>() * p + to_index_.block<3, 1>(0, 3);
  }
  // Region id at index coordinates x (nearest voxel); -1 outside the volume.
  int at_index(const Eigen::Vector3d& x) const {
    const double fx = std::floor(x.x() + 0.5), fy = std::floor(x.y() + 0.5), fz = std::floor(x.z() + 0.5);
    if (!(fx >= 0 && fy >= 0 && fz >= 0 && fx < v_.dims[0] && fy < v_.dims[1] && fz < v_.dims[2])) return -1;
    return int(std::lround(v_.values[v_.index(std::int64_t(fx), std::int64_t(fy), std::int64_t(fz))]));
  }
  int at(const Eigen::Vector3d& p) const { return at_index(index_of(p)); }
  Eigen::Vector3d index_dir(const Eigen::Vector3d& d) const { return to_index_.topLeftCorner<3, 3>() * d; }
  double min_spacing() const { return v_.spacing().minCoeff(); }

 private:
  const Volume& v_;
  Eigen::Matrix4d to_index_;
};

std::string fmt(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s.precision(4);
  s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

struct Allowed {
  explicit Allowed(const std::vector<int>& ids) : ids_(ids) {
    if (ids.empty()) throw Error("penetration check: no allowed region ids given");
  }
  bool operator()(int id) const { return std::find(ids_.begin(), ids_.end(), id) != ids_.end(); }
  const std::vector<int>& ids_;
};

// Checks station i on one side (sign +1: the side of the normal). Returns true when clear.
bool check_station(const MuscleShape& sh, const LabelLookup& L, const Allowed& ok, int i, double side,
                   PenetrationResult& res) {
  const double step = 0.5 * L.min_spacing();
  const double w = sh.half_width[i], d = sh.depth[i];
  const double r_max = std::max(w, d);
  const int angles = std::max(8, int(std::ceil(M_PI * r_max / step)));
  const double a0 = side > 0 ? -0.5 * M_PI : 0.5 * M_PI;
  // Work in index coordinates with the angles tabled: the inward search
  // below looks up thousands of points per station.
  const Eigen::Vector3d c = L.index_of(sh.axis[i]), nw = L.index_dir(w * sh.normal[i]),
                        bd = L.index_dir(d * sh.binormal[i]);
  thread_local std::vector<Eigen::Vector3d> dirs;
  dirs.resize(angles + 1);
  // Angles by rotation recurrence: trigonometric calls would cost more than the lookups.
  const double cd = std::cos(M_PI / angles), sd = std::sin(M_PI / angles);
  double ca = std::cos(a0), sa = std::sin(a0);
  for (int k = 0; k <= angles; ++k) {
    dirs[k] = ca * nw + sa * bd;
    const double c2 = ca * cd - sa * sd;
    sa = sa * cd + ca * sd;
    ca = c2;
  }
  auto index_point = [&](double r, int k) { return Eigen::Vector3d(c + r * dirs[k]); };
  auto point = [&](double r, int k) { return sh.cross_section_point(i, r, a0 + M_PI * k / angles); };
  res.stations.push_back(i);
  int hit_k = -1, hit_label = 0;
  for (int k = 0; k <= angles && hit_k < 0; ++k) {
    const int id = L.at_index(index_point(1.0, k));
    if (!ok(id)) hit_k = k, hit_label = id;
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
    << fmt(r.hit_points.front()) << " (region " << r.hit_labels.front() << ")";
  r.message = s.str();
}

}  // namespace

void check_inside_volume(const std::string& name, const MuscleShape& shape, const Volume& volume) {
  const Eigen::Matrix4d inv = volume.index_to_world.inverse();
  for (int i = 0; i < shape.stations(); ++i)
    for (const auto& p : shape.cross_sections[i]) {
      const Eigen::Vector3d x = inv.topLeftCorner<3, 3>() * p + inv.block<3, 1>(0, 3);
      for (int a = 0; a < 3; ++a)
        if (!(x[a] >= -0.5 && x[a] <= volume.dims[a] - 0.5))
          throw Error("muscle '" + name + "' lies outside the volume at station " + std::to_string(i) +
                      " near " + fmt(p) + "; draw its strokes inside the CT");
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
    const double side = (side_pts[i] - sh.axis[i]).dot(sh.normal[i]) >= 0 ? 1.0 : -1.0;
    check_station(sh, L, ok, i, side, res);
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
    const bool a = check_station(sh, L, ok, i, 1.0, side);
    const bool b = check_station(sh, L, ok, i, -1.0, side);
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

RegionContext region_context(const Volume& labels, int region_id, const Eigen::Vector3d& point, int bone_id,
                             int skin_id) {
  const LabelLookup L(labels);
  const auto& d = labels.dims;
  auto label = [&](std::int64_t i, std::int64_t j, std::int64_t k) {
    return int(std::lround(labels.values[labels.index(i, j, k)]));
  };
  const Eigen::Vector3d x = L.index_of(point);
  const std::int64_t ci = std::llround(x.x()), cj = std::llround(x.y()), ck = std::llround(x.z());
  // Seed: the nearest voxel of the region within a few voxels of the picked point.
  constexpr int kSearch = 5;
  std::int64_t seed = -1;
  double best = 1e300;
  for (int dk = -kSearch; dk <= kSearch; ++dk)
    for (int dj = -kSearch; dj <= kSearch; ++dj)
      for (int di = -kSearch; di <= kSearch; ++di) {
        const std::int64_t i = ci + di, j = cj + dj, k = ck + dk;
        if (i < 0 || j < 0 || k < 0 || i >= d[0] || j >= d[1] || k >= d[2]) continue;
        const double dist = di * di + dj * dj + dk * dk;
        if (dist < best && label(i, j, k) == region_id) best = dist, seed = std::int64_t(labels.index(i, j, k));
      }
  if (seed < 0)
    throw Error("no voxel of region " + std::to_string(region_id) + " within " + std::to_string(kSearch) +
                " voxels of " + fmt(point));

  std::vector<std::uint8_t> seen(labels.voxel_count(), 0);
  std::vector<std::int64_t> comp{seed};
  seen[seed] = 1;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
  const std::int64_t sx = 1, sy = d[0], sz = d[0] * d[1];
  for (std::size_t h = 0; h < comp.size(); ++h) {
    const std::int64_t id = comp[h];
    const std::int64_t i = id % d[0], j = (id / d[0]) % d[1], k = id / sz;
    const Eigen::Vector3d p{double(i), double(j), double(k)};
    sum += p;
    sum2 += p * p.transpose();
    const std::int64_t nb[6][4] = {{i - 1, j, k, -sx}, {i + 1, j, k, sx}, {i, j - 1, k, -sy},
                                   {i, j + 1, k, sy},  {i, j, k - 1, -sz}, {i, j, k + 1, sz}};
    for (const auto& q : nb) {
      if (q[0] < 0 || q[1] < 0 || q[2] < 0 || q[0] >= d[0] || q[1] >= d[1] || q[2] >= d[2]) continue;
      const std::int64_t nid = id + q[3];
      if (!seen[nid] && label(q[0], q[1], q[2]) == region_id) {
        seen[nid] = 1;
        comp.push_back(nid);
      }
    }
  }

  RegionContext c;
  c.voxel_count = std::int64_t(comp.size());
  const double n = double(comp.size());
  const Eigen::Vector3d mean_idx = sum / n;
  const Eigen::Matrix3d cov_idx = sum2 / n - mean_idx * mean_idx.transpose();
  const Eigen::Matrix3d Lin = labels.index_to_world.topLeftCorner<3, 3>();
  c.centroid = Lin * mean_idx + labels.index_to_world.block<3, 1>(0, 3);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(Lin * cov_idx * Lin.transpose());
  for (int a = 0; a < 3; ++a) {  // eigenvalues come ascending; longest first
    c.axes.col(a) = eig.eigenvectors().col(2 - a);
    c.spread[a] = std::sqrt(std::max(0.0, eig.eigenvalues()[2 - a]));
  }
  // Long axis up the volume's z; right-handed.
  const Eigen::Vector3d z = Lin.col(2).normalized();
  if (c.axes.col(0).dot(z) < 0) c.axes.col(0) *= -1;
  c.axes.col(2) = c.axes.col(0).cross(c.axes.col(1));

  c.box_min.setConstant(1e300);
  c.box_max.setConstant(-1e300);
  for (const std::int64_t id : comp) {
    const Eigen::Vector3d p(double(id % d[0]), double((id / d[0]) % d[1]), double(id / sz));
    const Eigen::Vector3d q = c.axes.transpose() * (Lin * (p - mean_idx));
    c.box_min = c.box_min.cwiseMin(q);
    c.box_max = c.box_max.cwiseMax(q);
  }
  c.plane.origin = c.centroid;
  c.plane.u = c.axes.col(0);
  c.plane.v = c.axes.col(1);

  const double step = 0.5 * L.min_spacing();
  auto march = [&](const Eigen::Vector3d& dir, int target) {
    if (target < 0) return -1.0;
    for (double t = 0.0;; t += step) {
      const int id = L.at(c.centroid + t * dir);
      if (id == -1) return -1.0;
      if (id == target) return t;
    }
  };
  const Eigen::Vector3d dirs[6] = {c.axes.col(0), -c.axes.col(0), c.axes.col(1),
                                   -c.axes.col(1), c.axes.col(2), -c.axes.col(2)};
  for (int a = 0; a < 6; ++a) {
    c.bone_distance[a] = march(dirs[a], bone_id);
    c.skin_distance[a] = march(dirs[a], skin_id);
  }
  return c;
}

std::vector<float> sample_plane(const Volume& volume, const SlicingPlane& plane, const Eigen::Vector2d& lo,
                                const Eigen::Vector2d& hi, int width, int height, bool nearest, float outside) {
  plane.validate();
  if (width < 1 || height < 1 || std::int64_t(width) * height > (std::int64_t(1) << 26))
    throw Error("sample_plane: the image must have 1 to 64 M pixels, got " + std::to_string(width) + " x " +
                std::to_string(height));
  if (volume.voxel_count() == 0) throw Error("sample_plane: the volume is empty");
  const Eigen::Matrix4d to_index = volume.index_to_world.inverse();
  std::vector<float> out(std::size_t(width) * height);
  tbb::parallel_for(0, height, [&](int r) {
    for (int c = 0; c < width; ++c) {
      const Eigen::Vector2d st(lo.x() + (c + 0.5) * (hi.x() - lo.x()) / width,
                               lo.y() + (r + 0.5) * (hi.y() - lo.y()) / height);
      const Eigen::Vector3d p = (to_index * plane.to_world(st).homogeneous()).head<3>();
      bool inside = true;
      for (int a = 0; a < 3; ++a) inside = inside && p[a] >= -0.5 && p[a] <= double(volume.dims[a]) - 0.5;
      float& o = out[std::size_t(r) * width + c];
      if (!inside) o = outside;
      else if (nearest) {
        std::int64_t i[3];
        for (int a = 0; a < 3; ++a) i[a] = std::clamp<std::int64_t>(std::llround(p[a]), 0, volume.dims[a] - 1);
        o = volume.at(i[0], i[1], i[2]);
      } else {
        o = trilinear(volume, p);
      }
    }
  });
  return out;
}

}  // namespace sinew
