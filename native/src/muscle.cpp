// Muscle shape from two contours (medial axis, half-widths, cross-sections, surface) and the
// fiber bundle inside it (paper sections 5.2-5.3).
#include <sinew/error.h>
#include <sinew/muscle.h>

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

Eigen::Vector3d MuscleShape::cross_section_point(int i, double r, double angle) const {
  return axis[i] + r * (half_width[i] * std::cos(angle) * normal[i] + depth[i] * std::sin(angle) * binormal[i]);
}

MuscleShape build_shape(const MuscleSpec& spec) {
  const std::string who = "muscle '" + spec.name + "'";
  const int n = spec.stations;
  if (n < 2 || n > 100000) throw Error(who + ": needs 2 to 100000 stations, got " + std::to_string(n));
  if (!(spec.thickness > 0.0) || !std::isfinite(spec.thickness))
    throw Error(who + ": thickness must be a positive number");
  if (spec.ring_vertices < 4 || spec.ring_vertices > 4096)
    throw Error(who + ": a cross-section ring needs 4 to 4096 vertices");
  if (spec.contour_a.curve.control_points().empty() || spec.contour_b.curve.control_points().empty())
    throw Error(who + ": both contours must be set");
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

  sh.axis.resize(n);
  for (int i = 0; i < n; ++i) sh.axis[i] = 0.5 * (sh.side_a[i] + sh.side_b[i]);
  const Eigen::Vector3d span = sh.axis.back() - sh.axis.front();
  if (span.norm() <= 1e-9 * (1.0 + sh.axis.front().norm()))
    throw Error(who + ": the two strokes give a medial axis of zero length");

  Eigen::Vector3d bin = spec.contour_a.plane.normal();
  if (bin.dot(spec.up) < 0) bin = -bin;
  sh.axis_fraction.assign(n, 0.0);
  for (int i = 1; i < n; ++i) sh.axis_fraction[i] = sh.axis_fraction[i - 1] + (sh.axis[i] - sh.axis[i - 1]).norm();
  const double total = sh.axis_fraction.back();
  for (double& f : sh.axis_fraction) f /= total;

  sh.tangent.resize(n);
  sh.normal.resize(n);
  sh.binormal.assign(n, bin);
  sh.half_width.resize(n);
  sh.depth.resize(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d t = sh.axis[std::min(i + 1, n - 1)] - sh.axis[std::max(i - 1, 0)];
    t -= t.dot(bin) * bin;  // the axis lies in the plane
    if (t.norm() <= 1e-12 * total) t = span - span.dot(bin) * bin;  // a kink where stations coincide
    t.normalize();
    sh.tangent[i] = t;
    sh.normal[i] = bin.cross(t);
    // The cross-section is perpendicular to the axis: keep the perpendicular part only.
    const Eigen::Vector3d ra = sh.side_a[i] - sh.axis[i];
    sh.half_width[i] = (ra - ra.dot(t) * t).norm();
    sh.depth[i] = spec.thickness * sh.half_width[i];
  }

  const int K = spec.ring_vertices;
  sh.cross_sections.assign(n, std::vector<Eigen::Vector3d>(K));
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < K; ++k) sh.cross_sections[i][k] = sh.cross_section_point(i, 1.0, 2.0 * M_PI * k / K);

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
  // normalised polar coordinates fill every cross-section evenly.
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int f = 0; f < F; ++f) {
    const double r = spec.fiber_extent * std::sqrt((f + 0.5) / F);
    const double a = f * golden;
    const double ca = r * std::cos(a), sa = r * std::sin(a);
    for (int i = 0; i < n; ++i) {
      fb.points[std::size_t(f) * n + i] =
          shape.axis[i] + ca * shape.half_width[i] * shape.normal[i] + sa * shape.depth[i] * shape.binormal[i];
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
