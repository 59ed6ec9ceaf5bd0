// Muscle shape from two contours (medial axis, half-widths, cross-sections, surface) and the
// fiber bundle inside it (paper sections 5.2-5.3).
#include "cross_section.h"

#include <sinew/error.h>
#include <sinew/muscle.h>

#include <algorithm>
#include <map>

#include <cmath>

namespace sinew {

MuscleSpec muscle_from_strokes(const std::string& name, const SlicingPlane& plane,
                               const std::vector<std::vector<Eigen::Vector3d>>& strokes,
                               int control_points) {
  if (strokes.size() != 2)
    throw Error("muscle '" + name + "' needs exactly two strokes (one per side), got " +
                std::to_string(strokes.size()));
  MuscleSpec spec;
  spec.name = name;
  spec.contour_a = fit_contour(plane, strokes[0], control_points, "muscle '" + name + "' stroke 1");
  spec.contour_b = fit_contour(plane, strokes[1], control_points, "muscle '" + name + "' stroke 2");
  return spec;
}

Eigen::Vector3d MuscleShape::boundary_offset(int i, double angle) const {
  angle = std::fmod(angle, 2.0 * M_PI);
  if (angle < 0) angle += 2.0 * M_PI;
  const bool up = angle <= M_PI;
  const auto& h = up ? depth_up[i] : depth_down[i];
  const double a = up ? angle : 2.0 * M_PI - angle;
  const double step = M_PI / double(h.size() - 1);
  const int c = std::min(int(a / step), int(h.size()) - 2);
  // Weights that give d sin(a) between columns of an ellipse exactly, and never more than
  // 1 / cos(step / 2) of the larger column otherwise.
  const double w0 = std::sin((c + 1) * step - a), w1 = std::sin(a - c * step);
  const double height = (w0 * h[c] + w1 * h[c + 1]) / std::sin(step);
  return half_width[i] * std::cos(angle) * normal[i] + (up ? height : -height) * binormal[i];
}

MuscleShape build_shape(const MuscleSpec& spec, const ShapeContext& context) {
  const std::string who = "muscle '" + spec.name + "'";
  const int n = spec.stations;
  if (n < 2 || n > 100000) throw Error(who + ": needs 2 to 100000 stations, got " + std::to_string(n));
  if (!(spec.thickness > 0.0) || !std::isfinite(spec.thickness))
    throw Error(who + ": thickness must be a positive number");
  if (spec.ring_vertices < 4 || spec.ring_vertices > 4096 || spec.ring_vertices % 2)
    throw Error(who + ": a cross-section ring needs an even count of 4 to 4096 vertices");
  if (spec.contour_a.curve.control_points().empty() || spec.contour_b.curve.control_points().empty())
    throw Error(who + ": both contours must be set");
  if (spec.shape == CrossSectionShape::Fitted && !context.ct)
    throw Error(who + ": fitted cross-sections take their shape from the CT, and none was given");
  spec.contour_a.plane.validate();
  spec.contour_b.plane.validate();

  MuscleShape sh;
  sh.side_a = spec.contour_a.resample(n, &sh.param_a);
  // Pair the sides start to start: contour b may have been drawn in the other direction.
  Contour b = spec.contour_b;
  const bool flip = (b.evaluate(0.0) - sh.side_a.front()).norm() + (b.evaluate(1.0) - sh.side_a.back()).norm() >
                    (b.evaluate(1.0) - sh.side_a.front()).norm() + (b.evaluate(0.0) - sh.side_a.back()).norm();
  if (flip) b.curve = b.curve.reversed();
  sh.side_b = b.resample(n, &sh.param_b);
  if (flip)
    for (double& t : sh.param_b) t = 1.0 - t;

  sh.centre.resize(n);
  for (int i = 0; i < n; ++i) sh.centre[i] = 0.5 * (sh.side_a[i] + sh.side_b[i]);
  const Eigen::Vector3d span = sh.centre.back() - sh.centre.front();
  if (span.norm() <= 1e-9 * (1.0 + sh.centre.front().norm()))
    throw Error(who + ": the two strokes give a medial axis of zero length");

  Eigen::Vector3d bin = spec.contour_a.plane.normal();
  if (bin.dot(spec.up) < 0) bin = -bin;
  double total = 0.0;
  for (int i = 1; i < n; ++i) total += (sh.centre[i] - sh.centre[i - 1]).norm();

  sh.tangent.resize(n);
  sh.normal.resize(n);
  sh.binormal.assign(n, bin);
  sh.half_width.resize(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d t = sh.centre[std::min(i + 1, n - 1)] - sh.centre[std::max(i - 1, 0)];
    t -= t.dot(bin) * bin;  // the in-plane axis lies in the plane
    if (t.norm() <= 1e-12 * total) t = span - span.dot(bin) * bin;  // a kink where stations coincide
    t.normalize();
    sh.tangent[i] = t;
    sh.normal[i] = bin.cross(t);
    // The cross-section is perpendicular to the axis: keep the perpendicular part only.
    const Eigen::Vector3d ra = sh.side_a[i] - sh.centre[i];
    sh.half_width[i] = (ra - ra.dot(t) * t).norm();
  }

  const int columns = spec.ring_vertices / 2 + 1;
  if (spec.shape == CrossSectionShape::Rotated) {
    sh.depth_up.assign(n, std::vector<double>(columns));
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < columns; ++c)
        sh.depth_up[i][c] = spec.thickness * sh.half_width[i] * std::sin(M_PI * c / (columns - 1));
    sh.depth_down = sh.depth_up;
  } else {
    detail::fit_cross_sections(spec, context, sh);
  }
  sh.depth.resize(n);
  for (int i = 0; i < n; ++i) {
    sh.depth[i] = 0.5 * (*std::max_element(sh.depth_up[i].begin(), sh.depth_up[i].end()) +
                         *std::max_element(sh.depth_down[i].begin(), sh.depth_down[i].end()));
  }

  const int K = spec.ring_vertices;
  sh.cross_sections.assign(n, std::vector<Eigen::Vector3d>(K));
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < K; ++k) sh.cross_sections[i][k] = sh.cross_section_point(i, 1.0, 2.0 * M_PI * k / K);

  // The medial axis through the cross-sections' centroids (of the ring's polygon), so it leaves
  // the plane where the muscle does; the rotated shape's stays on the centres.
  sh.axis = sh.centre;
  for (int i = 0; i < n; ++i) {
    double area = 0.0;
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (int k = 0; k < K; ++k) {
      const Eigen::Vector3d p = sh.cross_sections[i][k] - sh.centre[i], q = sh.cross_sections[i][(k + 1) % K] - sh.centre[i];
      const Eigen::Vector2d a(p.dot(sh.normal[i]), p.dot(bin)), b(q.dot(sh.normal[i]), q.dot(bin));
      const double cross = a.x() * b.y() - b.x() * a.y();
      area += cross;
      c += cross * (a + b);
    }
    if (std::abs(area) > 1e-12) sh.axis[i] += (c.y() / (3.0 * area)) * bin;
  }
  sh.axis_fraction.assign(n, 0.0);
  for (int i = 1; i < n; ++i) sh.axis_fraction[i] = sh.axis_fraction[i - 1] + (sh.axis[i] - sh.axis[i - 1]).norm();
  for (double& f : sh.axis_fraction) f /= sh.axis_fraction.back();

  // Closed surface: rings joined by quads (two triangles each), a fan cap at each end,
  // wound so the normals face outwards (the frame is right-handed: normal x binormal = tangent).
  auto& mesh = sh.surface;
  for (const auto& ring : sh.cross_sections) mesh.vertices.insert(mesh.vertices.end(), ring.begin(), ring.end());
  const int c0 = int(mesh.vertices.size()), c1 = c0 + 1;
  mesh.vertices.push_back(sh.axis.front());
  mesh.vertices.push_back(sh.axis.back());
  auto vid = [K](int i, int k) { return i * K + (k % K); };
  for (int i = 0; i + 1 < n; ++i)
    for (int k = 0; k < K; ++k) {
      mesh.triangles.push_back({vid(i, k), vid(i, k + 1), vid(i + 1, k + 1)});
      mesh.triangles.push_back({vid(i, k), vid(i + 1, k + 1), vid(i + 1, k)});
    }
  for (int k = 0; k < K; ++k) {
    mesh.triangles.push_back({c0, vid(0, k + 1), vid(0, k)});
    mesh.triangles.push_back({c1, vid(n - 1, k), vid(n - 1, k + 1)});
  }
  return sh;
}

std::map<int, std::size_t> mark_muscle(const MuscleShape& shape, Volume& labels, float id, bool in_plane) {
  if (labels.values.size() != labels.voxel_count() || labels.values.empty()) throw Error("mark_muscle: the volume is empty");
  const Eigen::Matrix4d to_index = labels.index_to_world.inverse();
  const double step = 0.5 * labels.spacing().minCoeff();
  std::map<int, std::size_t> overwritten;
  auto mark = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d x = (to_index * p.homogeneous()).head<3>();
    std::int64_t v[3];
    for (int a = 0; a < 3; ++a) {
      v[a] = std::llround(x[a]);
      if (!(v[a] >= 0 && v[a] < labels.dims[a])) return;
    }
    float& value = labels.values[labels.index(v[0], v[1], v[2])];
    if (value != id && value != 0.0f) ++overwritten[int(std::lround(value))];
    value = id;
  };
  const int n = shape.stations();
  double extent = 0.0;
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 16; ++k) extent = std::max(extent, shape.boundary_offset(i, M_PI * k / 8).norm());
  // In the plane the section is the chord between the strokes: its two ends, at angles 0 and pi.
  const int angles = in_plane ? 2 : std::max(8, int(std::ceil(2.0 * M_PI * extent / step)));
  const int radii = std::max(1, int(std::ceil(extent / step)));
  std::vector<Eigen::Vector3d> ring0(angles), ring1(angles);
  for (int i = 0; i + 1 < n; ++i) {
    for (int k = 0; k < angles; ++k) {
      ring0[k] = shape.boundary_offset(i, 2.0 * M_PI * k / angles);
      ring1[k] = shape.boundary_offset(i + 1, 2.0 * M_PI * k / angles);
    }
    const int sub = std::max(1, int(std::ceil((shape.centre[i + 1] - shape.centre[i]).norm() / step)));
    for (int t = 0; t <= sub; ++t) {
      const double f = double(t) / sub;
      const Eigen::Vector3d c = (1 - f) * shape.centre[i] + f * shape.centre[i + 1];
      for (int k = 0; k < angles; ++k) {
        const Eigen::Vector3d b = (1 - f) * ring0[k] + f * ring1[k];
        for (int r = 0; r <= radii; ++r) mark(c + (double(r) / radii) * b);
      }
    }
  }
  return overwritten;
}

FiberBundle build_fibers(const MuscleSpec& spec, const MuscleShape& shape) {
  const std::string who = "muscle '" + spec.name + "'";
  if (spec.fiber_count <= 0)
    throw Error(who + ": fiber count must be at least 1, got " + std::to_string(spec.fiber_count));
  if (std::int64_t(spec.fiber_count) * shape.stations() > 100000000)
    throw Error(who + ": fiber count x stations above 100 million points");
  if (!(spec.fiber_extent > 0.0 && spec.fiber_extent <= 1.0))
    throw Error(who + ": fiber extent must be in (0, 1]");
  const auto& td = spec.tendon;
  using Mode = TendonSettings::Mode;
  if (td.mode == Mode::Rear && !(td.fraction >= 0.0 && td.fraction <= 1.0))
    throw Error(who + ": tendon fraction must be in [0, 1]");
  if (td.mode == Mode::Both && !(td.fraction >= 0.0 && td.fraction <= 0.5))
    throw Error(who + ": tendon fraction at both ends must be in [0, 0.5]");
  if (td.mode == Mode::Taper && !(td.taper_radius >= 0.0))
    throw Error(who + ": tendon taper radius must be >= 0");

  const int n = shape.stations(), F = spec.fiber_count;
  std::vector<std::uint8_t> station_tendon(n, 0);
  for (int i = 0; i < n; ++i) {
    const double s = shape.axis_fraction[i];
    switch (td.mode) {
      case Mode::None: break;
      case Mode::Rear: station_tendon[i] = td.fraction > 0 && s >= 1.0 - td.fraction; break;
      case Mode::Both:
        station_tendon[i] = td.fraction > 0 && (s <= td.fraction || s >= 1.0 - td.fraction);
        break;
      case Mode::Taper:
        station_tendon[i] = 0.5 * (shape.half_width[i] + shape.depth[i]) < td.taper_radius;
        break;
    }
  }

  FiberBundle fb;
  fb.name = spec.name;
  fb.fiber_count = F;
  fb.stations = n;
  fb.points.resize(std::size_t(F) * n);
  fb.tendon.resize(std::size_t(F) * n);
  // Sunflower pattern: equal area per fiber (r ~ sqrt), golden-angle turns, so the same
  // normalised polar coordinates fill every cross-section evenly. The pattern fills the
  // boundary drawn in by the surface offset, so the lines' outer edge lies on the boundary.
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  if (!(spec.surface_offset >= 0.0) || !std::isfinite(spec.surface_offset))
    throw Error(who + ": the surface offset must be a number >= 0 (mm)");
  for (int f = 0; f < F; ++f) {
    const double r = spec.fiber_extent * std::sqrt((f + 0.5) / F);
    const double a = f * golden;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d to_boundary = shape.boundary_offset(i, a);
      const double length = to_boundary.norm();
      const double inset = length > spec.surface_offset ? 1.0 - spec.surface_offset / length : 0.0;
      fb.points[std::size_t(f) * n + i] = shape.centre[i] + r * inset * to_boundary;
      fb.tendon[std::size_t(f) * n + i] = station_tendon[i];
    }
  }
  return fb;
}

namespace {

template <class Fn>
MuscleSpec map_planes(const MuscleSpec& m, Fn fn) {
  MuscleSpec out = m;
  fn(out.contour_a.plane);
  fn(out.contour_b.plane);
  return out;
}

}  // namespace

MuscleSpec translated(const MuscleSpec& m, const Eigen::Vector3d& offset) {
  if (!offset.allFinite()) throw Error("translate: offset must be finite");
  return map_planes(m, [&](SlicingPlane& p) { p.origin += offset; });
}

MuscleSpec rotated(const MuscleSpec& m, const Eigen::Matrix3d& R, const Eigen::Vector3d& center) {
  if (!R.allFinite() || !(R.transpose() * R).isIdentity(1e-6) || R.determinant() < 0)
    throw Error("rotate: the matrix is not a rotation");
  return map_planes(m, [&](SlicingPlane& p) {
    p.origin = center + R * (p.origin - center);
    p.u = R * p.u;
    p.v = R * p.v;
  });
}

MuscleSpec scaled(const MuscleSpec& m, double factor, const Eigen::Vector3d& center) {
  if (!(factor > 0.0) || !std::isfinite(factor)) throw Error("scale: factor must be a positive number");
  return map_planes(m, [&](SlicingPlane& p) {
    p.origin = center + factor * (p.origin - center);
    p.u *= factor;
    p.v *= factor;
  });
}

}  // namespace sinew
