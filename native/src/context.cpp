// Region context on a label volume (the automatic axis estimation the paper leaves as
// future work) and what a slicing plane cuts of a volume.
#include "label_lookup.h"
#include "message.h"

#include <sinew/context.h>
#include <sinew/error.h>
#include <sinew/ray_sampling.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace sinew {

using detail::fmt;
using detail::LabelLookup;

RegionContext region_context(const Volume& labels, int region_id, const Eigen::Vector3d& point, int bone_id,
                             int skin_id, double near_radius) {
  if (!(near_radius >= 0) || !std::isfinite(near_radius))
    throw Error("region context: near_radius must be >= 0 mm, got " + std::to_string(near_radius));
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

  auto world_of = [&](std::int64_t id) {
    const Eigen::Vector3d p(double(id % d[0]), double((id / d[0]) % d[1]), double(id / sz));
    return Eigen::Vector3d(Lin * p + labels.index_to_world.block<3, 1>(0, 3));
  };
  Eigen::Vector3d about = c.centroid;
  if (near_radius > 0) {
    // The voxels within near_radius of the long axis' line through the point; their centroid,
    // spread and box, about the point.
    const Eigen::Vector3d u = c.axes.col(0);
    Eigen::Vector3d s1 = Eigen::Vector3d::Zero();
    Eigen::Matrix3d s2 = Eigen::Matrix3d::Zero();
    std::int64_t m = 0;
    std::vector<std::int64_t> near;
    for (const std::int64_t id : comp) {
      const Eigen::Vector3d w = world_of(id) - point;
      if ((w - w.dot(u) * u).squaredNorm() > near_radius * near_radius) continue;
      near.push_back(id);
      const Eigen::Vector3d a = c.axes.transpose() * w;
      s1 += a, s2 += a * a.transpose(), ++m;
    }
    if (near.empty())
      throw Error("no voxel of region " + std::to_string(region_id) + " within " + std::to_string(near_radius) +
                  " mm of " + fmt(point) + " across its long axis");
    comp.swap(near);
    const Eigen::Vector3d mean = s1 / double(m);
    for (int a = 0; a < 3; ++a) c.spread[a] = std::sqrt(std::max(0.0, s2(a, a) / double(m) - mean[a] * mean[a]));
    c.voxel_count = m;
    c.centroid = point + c.axes * mean;
    // Through the point across the plane (its depth), about the near part's centroid in it.
    const Eigen::Vector3d n = c.axes.col(2);
    about = c.centroid + n * n.dot(point - c.centroid);
  }
  c.box_min.setConstant(1e300);
  c.box_max.setConstant(-1e300);
  for (const std::int64_t id : comp) {
    const Eigen::Vector3d q = c.axes.transpose() * (world_of(id) - about);
    c.box_min = c.box_min.cwiseMin(q);
    c.box_max = c.box_max.cwiseMax(q);
  }
  c.plane.origin = about;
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
      float& o = out[std::size_t(r) * width + c];
      if (!volume.contains_index(p)) o = outside;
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

namespace {

// One pass of a box filter of 2r+1 voxels along `axis` (clamped at the edges), in place.
void box_pass(std::vector<float>& v, const std::array<std::int64_t, 3>& dims, int axis, int r) {
  const std::int64_t n = dims[axis];
  const std::int64_t stride = axis == 0 ? 1 : axis == 1 ? dims[0] : dims[0] * dims[1];
  const std::int64_t a = axis == 0 ? 1 : 0, b = axis == 2 ? 1 : 2;  // the other two axes
  const std::int64_t na = dims[a == 0 ? 0 : 1], nb = dims[b];
  const std::int64_t sa = a == 0 ? 1 : dims[0], sb = b == 1 ? dims[0] : dims[0] * dims[1];
  tbb::parallel_for(std::int64_t(0), nb, [&](std::int64_t jb) {
    std::vector<float> line(static_cast<std::size_t>(n)), prefix(static_cast<std::size_t>(n) + 1);
    for (std::int64_t ja = 0; ja < na; ++ja) {
      const std::int64_t base = ja * sa + jb * sb;
      prefix[0] = 0.0f;
      for (std::int64_t i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + v[static_cast<std::size_t>(base + i * stride)];
      for (std::int64_t i = 0; i < n; ++i) {
        const std::int64_t lo = std::max<std::int64_t>(0, i - r), hi = std::min<std::int64_t>(n - 1, i + r);
        line[i] = (prefix[hi + 1] - prefix[lo]) / static_cast<float>(hi - lo + 1);
      }
      for (std::int64_t i = 0; i < n; ++i) v[static_cast<std::size_t>(base + i * stride)] = line[i];
    }
  });
}

}  // namespace

std::array<Volume, 3> surface_normals(const Volume& labels, const std::vector<int>& region_ids, int radius) {
  if (radius < 0 || radius > 16)
    throw Error("surface_normals: radius must be 0..16 voxels, got " + std::to_string(radius));
  const auto& d = labels.dims;
  std::vector<float> mask(labels.values.size());
  tbb::parallel_for(std::size_t(0), mask.size(), [&](std::size_t i) {
    const float id = labels.values[i];
    mask[i] = std::any_of(region_ids.begin(), region_ids.end(), [&](int r) { return std::abs(id - r) < 0.5f; })
                  ? 1.0f : 0.0f;
  });
  for (int axis = 0; axis < 3; ++axis)
    if (d[axis] > 1) box_pass(mask, d, axis, radius);
  // The index gradient g_i turns into the world gradient by the inverse transpose of the
  // affine's linear part: g_w = A^-T g_i.
  const Eigen::Matrix3d to_world = labels.index_to_world.block<3, 3>(0, 0).inverse().transpose();
  const double flat = 1e-3 / std::max(1.0, labels.spacing().maxCoeff());
  std::array<Volume, 3> out;
  for (auto& o : out) {
    o = Volume(d, 0.0f);
    o.index_to_world = labels.index_to_world;
    o.space = labels.space;
    o.source = labels.source;
  }
  tbb::parallel_for(std::int64_t(0), d[2], [&](std::int64_t k) {
    for (std::int64_t j = 0; j < d[1]; ++j)
      for (std::int64_t i = 0; i < d[0]; ++i) {
        auto diff = [&](std::int64_t di, std::int64_t dj, std::int64_t dk, std::int64_t n, std::int64_t c) {
          const std::int64_t lo = std::max<std::int64_t>(0, c - 1), hi = std::min<std::int64_t>(n - 1, c + 1);
          if (hi == lo) return 0.0;
          const auto at = [&](std::int64_t t) {
            return mask[labels.index(di ? t : i, dj ? t : j, dk ? t : k)];
          };
          return double(at(hi) - at(lo)) / double(hi - lo);
        };
        const Eigen::Vector3d g = to_world * Eigen::Vector3d(diff(1, 0, 0, d[0], i), diff(0, 1, 0, d[1], j),
                                                             diff(0, 0, 1, d[2], k));
        const double len = g.norm();
        if (len <= flat) continue;
        const std::size_t at = labels.index(i, j, k);
        for (int c = 0; c < 3; ++c) out[c].values[at] = static_cast<float>(-g[c] / len);
      }
  });
  return out;
}

}  // namespace sinew
