// Muscle modeling and muscle volume: contours, shapes, fibers, penetration check, context,
// voxelization. Point lists cross as numpy arrays (n, 3) (plane coordinates: (n, 2)).
#include "bindings.h"

#include <sinew/context.h>
#include <sinew/contour.h>
#include <sinew/error.h>
#include <sinew/muscle.h>
#include <sinew/penetration.h>
#include <sinew/surface.h>
#include <sinew/voxelize.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <limits>

namespace py = pybind11;

namespace sinew::py_bindings {

namespace {

using Points = py::array_t<double, py::array::c_style | py::array::forcecast>;

template <int D>
py::array_t<double> to_array(const std::vector<Eigen::Matrix<double, D, 1>>& v) {
  py::array_t<double> a({py::ssize_t(v.size()), py::ssize_t(D)});
  auto r = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < v.size(); ++i)
    for (int c = 0; c < D; ++c) r(i, c) = v[i][c];
  return a;
}

template <int D>
std::vector<Eigen::Matrix<double, D, 1>> from_array(const Points& a, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != D)
    throw Error(std::string(what) + " must be an array of shape (n, " + std::to_string(D) + ")");
  std::vector<Eigen::Matrix<double, D, 1>> v(a.shape(0));
  auto r = a.unchecked<2>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i)
    for (int c = 0; c < D; ++c) v[i][c] = r(i, c);
  return v;
}

py::array_t<double> vec_array(const std::vector<double>& v) { return py::array_t<double>(v.size(), v.data()); }

TendonSettings::Mode parse_mode(const std::string& s) {
  if (s == "none") return TendonSettings::Mode::None;
  if (s == "rear") return TendonSettings::Mode::Rear;
  if (s == "both") return TendonSettings::Mode::Both;
  if (s == "taper") return TendonSettings::Mode::Taper;
  throw Error("tendon mode must be 'none', 'rear', 'both' or 'taper', got '" + s + "'");
}

const char* mode_name(TendonSettings::Mode m) {
  switch (m) {
    case TendonSettings::Mode::None: return "none";
    case TendonSettings::Mode::Rear: return "rear";
    case TendonSettings::Mode::Both: return "both";
    case TendonSettings::Mode::Taper: return "taper";
  }
  return "?";
}

CrossSectionShape parse_shape(const std::string& s) {
  if (s == "fitted") return CrossSectionShape::Fitted;
  if (s == "rotated") return CrossSectionShape::Rotated;
  throw Error("cross-section shape must be 'fitted' or 'rotated', got '" + s + "'");
}

const char* shape_name(CrossSectionShape s) { return s == CrossSectionShape::Fitted ? "fitted" : "rotated"; }

// build_shape's context from optional volumes (None: no CT, no walls).
ShapeContext shape_context(const std::shared_ptr<Volume>& ct, const std::shared_ptr<Volume>& labels,
                           const std::vector<int>& wall_ids) {
  return ShapeContext{ct.get(), labels.get(), wall_ids};
}

py::list rows(const std::vector<std::vector<double>>& v) {
  py::list out;
  for (const auto& r : v) out.append(vec_array(r));
  return out;
}

}  // namespace

void bind_modeling(py::module_& m) {
  m.def("muscle_defaults",
        [] {
          const MuscleSpec spec;
          const VoxelizeSettings vox;
          py::dict muscle, tendon, volume;
          muscle["stations"] = spec.stations;
          muscle["fiber_count"] = spec.fiber_count;
          muscle["shape"] = shape_name(spec.shape);
          py::dict fit;
          fit["reach"] = spec.fit.reach;
          fit["tolerance"] = spec.fit.tolerance;
          fit["smooth"] = spec.fit.smooth;
          muscle["fit"] = fit;
          muscle["thickness"] = spec.thickness;
          muscle["fiber_extent"] = spec.fiber_extent;
          muscle["control_points"] = 0;  // fit_contour's: a count from the stroke's length
          tendon["mode"] = mode_name(spec.tendon.mode);
          tendon["fraction"] = spec.tendon.fraction;
          tendon["taper_radius"] = spec.tendon.taper_radius;
          muscle["tendon"] = tendon;
          volume["upsample"] = vox.upsample;
          volume["line_width_voxels"] = vox.line_width_voxels;
          volume["sigma_voxels"] = vox.sigma_voxels;
          volume["threads"] = vox.threads;
          return py::make_tuple(muscle, volume);
        },
        "(a session `muscles` entry's defaults, `muscle_volume` defaults), from the native structs.");
  py::class_<SlicingPlane>(m, "SlicingPlane", "Plane through origin spanned by in-plane axes u, v (world).")
      .def(py::init([](const Eigen::Vector3d& o, const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
             SlicingPlane p{o, u, v};
             p.validate();
             return p;
           }),
           py::arg("origin"), py::arg("u"), py::arg("v"))
      .def_readwrite("origin", &SlicingPlane::origin)
      .def_readwrite("u", &SlicingPlane::u)
      .def_readwrite("v", &SlicingPlane::v)
      .def_property_readonly("normal", &SlicingPlane::normal)
      .def("validate", &SlicingPlane::validate)
      .def("to_world", &SlicingPlane::to_world, py::arg("st"))
      .def("to_plane", &SlicingPlane::to_plane, py::arg("point"));

  py::class_<BSplineCurve>(m, "BSplineCurve",
                           "Clamped uniform cubic B-spline in plane coordinates (Blender NURBS order 4, Endpoint).")
      .def(py::init([](const Points& ctrl) { return BSplineCurve(from_array<2>(ctrl, "control points")); }),
           py::arg("control_points"))
      .def_property_readonly("control_points", [](const BSplineCurve& c) { return to_array<2>(c.control_points()); })
      .def("set_control_point", &BSplineCurve::set_control_point, py::arg("index"), py::arg("st"))
      .def_property_readonly("knots", &BSplineCurve::knots)
      .def("evaluate", &BSplineCurve::evaluate, py::arg("t"))
      .def("support", &BSplineCurve::support, py::arg("index"))
      .def("reversed", &BSplineCurve::reversed);

  py::class_<Contour>(m, "Contour", "A B-spline curve on a slicing plane.")
      .def(py::init([](const SlicingPlane& p, const BSplineCurve& c) { return Contour{p, c}; }), py::arg("plane"),
           py::arg("curve"))
      .def_readwrite("plane", &Contour::plane)
      .def_readwrite("curve", &Contour::curve)
      .def("evaluate", &Contour::evaluate, py::arg("t"))
      .def_property_readonly("length", &Contour::length)
      .def_property_readonly("control_points_world", [](const Contour& c) { return to_array<3>(c.control_points_world()); })
      .def("resample",
           [](const Contour& c, int n) {
             std::vector<double> t;
             auto pts = c.resample(n, &t);
             return py::make_tuple(to_array<3>(pts), vec_array(t));
           },
           py::arg("n"), "n points equally spaced by arc length and their parameters.");

  m.def("fit_contour",
        [](const SlicingPlane& p, const Points& stroke, int n, const std::string& what) {
          return fit_contour(p, from_array<3>(stroke, "a stroke"), n, what);
        },
        py::arg("plane"), py::arg("stroke"), py::arg("control_points") = 0, py::arg("what") = "stroke",
        "Least-squares cubic B-spline fit of a stroke (world points projected onto the plane).");

  py::class_<TendonSettings>(m, "TendonSettings")
      .def(py::init([](const std::string& mode, double fraction, double taper_radius) {
             return TendonSettings{parse_mode(mode), fraction, taper_radius};
           }),
           py::arg("mode") = mode_name(TendonSettings{}.mode), py::arg("fraction") = TendonSettings{}.fraction,
           py::arg("taper_radius") = TendonSettings{}.taper_radius)
      .def_property("mode", [](const TendonSettings& t) { return mode_name(t.mode); },
                    [](TendonSettings& t, const std::string& s) { t.mode = parse_mode(s); })
      .def_readwrite("fraction", &TendonSettings::fraction)
      .def_readwrite("taper_radius", &TendonSettings::taper_radius);

  py::class_<FitSettings>(m, "FitSettings", "How a fitted cross-section reads the context (sinew/muscle.h).")
      .def(py::init([](double reach, double tolerance, int smooth) { return FitSettings{reach, tolerance, smooth}; }),
           py::arg("reach") = FitSettings{}.reach, py::arg("tolerance") = FitSettings{}.tolerance,
           py::arg("smooth") = FitSettings{}.smooth)
      .def_readwrite("reach", &FitSettings::reach)
      .def_readwrite("tolerance", &FitSettings::tolerance)
      .def_readwrite("smooth", &FitSettings::smooth);

  py::class_<MuscleSpec>(m, "MuscleSpec", "Everything that defines one muscle; a value (copy() clones).")
      .def(py::init<>())
      .def_property("shape", [](const MuscleSpec& s) { return shape_name(s.shape); },
                    [](MuscleSpec& s, const std::string& v) { s.shape = parse_shape(v); })
      .def_readwrite("fit", &MuscleSpec::fit)
      .def_readwrite("surface_offset", &MuscleSpec::surface_offset)
      .def_readwrite("name", &MuscleSpec::name)
      .def_readwrite("contour_a", &MuscleSpec::contour_a)
      .def_readwrite("contour_b", &MuscleSpec::contour_b)
      .def_readwrite("stations", &MuscleSpec::stations)
      .def_readwrite("thickness", &MuscleSpec::thickness)
      .def_readwrite("fiber_count", &MuscleSpec::fiber_count)
      .def_readwrite("fiber_extent", &MuscleSpec::fiber_extent)
      .def_readwrite("tendon", &MuscleSpec::tendon)
      .def_readwrite("ring_vertices", &MuscleSpec::ring_vertices)
      .def_readwrite("up", &MuscleSpec::up)
      .def("copy", [](const MuscleSpec& s) { return MuscleSpec(s); })
      .def("translated", &translated, py::arg("offset"))
      .def("rotated", &rotated, py::arg("rotation"), py::arg("center"))
      .def("scaled", &scaled, py::arg("factor"), py::arg("center"));

  m.def("muscle_from_strokes",
        [](const std::string& name, const SlicingPlane& p, const std::vector<Points>& strokes, int n) {
          std::vector<std::vector<Eigen::Vector3d>> s;
          for (const auto& a : strokes) s.push_back(from_array<3>(a, "a stroke"));
          return muscle_from_strokes(name, p, s, n);
        },
        py::arg("name"), py::arg("plane"), py::arg("strokes"), py::arg("control_points") = 0);

  py::class_<MuscleShape>(m, "MuscleShape")
      .def_property_readonly("stations", &MuscleShape::stations)
      .def_property_readonly("axis", [](const MuscleShape& s) { return to_array<3>(s.axis); })
      .def_property_readonly("centre", [](const MuscleShape& s) { return to_array<3>(s.centre); })
      .def_property_readonly("depth_up", [](const MuscleShape& s) { return rows(s.depth_up); })
      .def_property_readonly("depth_down", [](const MuscleShape& s) { return rows(s.depth_down); })
      .def_property_readonly("side_a", [](const MuscleShape& s) { return to_array<3>(s.side_a); })
      .def_property_readonly("side_b", [](const MuscleShape& s) { return to_array<3>(s.side_b); })
      .def_property_readonly("param_a", [](const MuscleShape& s) { return vec_array(s.param_a); })
      .def_property_readonly("param_b", [](const MuscleShape& s) { return vec_array(s.param_b); })
      .def_property_readonly("half_width", [](const MuscleShape& s) { return vec_array(s.half_width); })
      .def_property_readonly("depth", [](const MuscleShape& s) { return vec_array(s.depth); })
      .def_property_readonly("axis_fraction", [](const MuscleShape& s) { return vec_array(s.axis_fraction); })
      .def_property_readonly("tangent", [](const MuscleShape& s) { return to_array<3>(s.tangent); })
      .def_property_readonly("normal", [](const MuscleShape& s) { return to_array<3>(s.normal); })
      .def_property_readonly("binormal", [](const MuscleShape& s) { return to_array<3>(s.binormal); })
      .def_property_readonly("cross_sections",
                             [](const MuscleShape& s) {
                               std::vector<Eigen::Vector3d> flat;
                               for (const auto& r : s.cross_sections) flat.insert(flat.end(), r.begin(), r.end());
                               auto a = to_array<3>(flat);
                               const py::ssize_t k = s.cross_sections.empty() ? 0 : s.cross_sections[0].size();
                               return a.reshape({py::ssize_t(s.cross_sections.size()), k, py::ssize_t(3)});
                             })
      .def_property_readonly("surface_vertices", [](const MuscleShape& s) { return to_array<3>(s.surface.vertices); })
      .def_property_readonly("surface_triangles", [](const MuscleShape& s) {
        py::array_t<int> a({py::ssize_t(s.surface.triangles.size()), py::ssize_t(3)});
        auto r = a.mutable_unchecked<2>();
        for (std::size_t i = 0; i < s.surface.triangles.size(); ++i)
          for (int c = 0; c < 3; ++c) r(i, c) = s.surface.triangles[i][c];
        return a;
      });
  m.def("build_shape",
        [](const MuscleSpec& spec, std::shared_ptr<Volume> ct, std::shared_ptr<Volume> labels,
           const std::vector<int>& wall_ids) {
          const ShapeContext context = shape_context(ct, labels, wall_ids);
          py::gil_scoped_release release;
          return build_shape(spec, context);
        },
        py::arg("spec"), py::arg("ct") = nullptr, py::arg("labels") = nullptr,
        py::arg("wall_ids") = std::vector<int>{},
        "The muscle's shape; a fitted one takes its cross-sections from the CT, never entering a voxel of "
        "`labels` whose id is in wall_ids.");

  m.def("mark_muscle", &mark_muscle, py::arg("shape"), py::arg("labels"), py::arg("id"), py::arg("in_plane") = false,
        py::call_guard<py::gil_scoped_release>(),
        "Set `id` in every voxel of `labels` that the shape sweeps (in_plane: its chord in the slicing plane), "
        "in place: the muscle as a wall. Returns {other non-zero id: voxels it took}.");

  py::class_<FiberBundle>(m, "FiberBundle", "points: (fibers, stations, 3) world; tendon: (fibers, stations) 0/1.")
      .def(py::init([](const std::string& name, const py::array_t<double, py::array::c_style | py::array::forcecast>& pts,
                       const py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>& tendon) {
             if (pts.ndim() != 3 || pts.shape(2) != 3) throw Error("fiber points must have shape (fibers, stations, 3)");
             if (tendon.ndim() != 2 || tendon.shape(0) != pts.shape(0) || tendon.shape(1) != pts.shape(1))
               throw Error("tendon flags must have shape (fibers, stations)");
             FiberBundle b;
             b.name = name;
             b.fiber_count = int(pts.shape(0));
             b.stations = int(pts.shape(1));
             b.points.resize(std::size_t(b.fiber_count) * b.stations);
             for (std::size_t i = 0; i < b.points.size(); ++i)
               b.points[i] = Eigen::Vector3d(pts.data()[3 * i], pts.data()[3 * i + 1], pts.data()[3 * i + 2]);
             b.tendon.assign(tendon.data(), tendon.data() + tendon.size());
             return b;
           }),
           py::arg("name"), py::arg("points"), py::arg("tendon"))
      .def_readonly("name", &FiberBundle::name)
      .def_readonly("fiber_count", &FiberBundle::fiber_count)
      .def_readonly("stations", &FiberBundle::stations)
      .def_property_readonly("points", [](const FiberBundle& b) {
        return to_array<3>(b.points).reshape({py::ssize_t(b.fiber_count), py::ssize_t(b.stations), py::ssize_t(3)});
      })
      .def_property_readonly("tendon", [](const FiberBundle& b) {
        py::array_t<std::uint8_t> a({py::ssize_t(b.fiber_count), py::ssize_t(b.stations)});
        std::copy(b.tendon.begin(), b.tendon.end(), a.mutable_data());
        return a;
      });
  m.def("build_fibers", &build_fibers, py::arg("spec"), py::arg("shape"));

  py::class_<PenetrationResult>(m, "PenetrationResult")
      .def_readonly("ok", &PenetrationResult::ok)
      .def_readonly("stations", &PenetrationResult::stations)
      .def_readonly("colliding_stations", &PenetrationResult::colliding_stations)
      .def_property_readonly("hit_points", [](const PenetrationResult& r) { return to_array<3>(r.hit_points); })
      .def_readonly("hit_labels", &PenetrationResult::hit_labels)
      .def_readonly("safe_half_width", &PenetrationResult::safe_half_width)
      .def_readonly("message", &PenetrationResult::message);
  m.def("check_inside_volume", &check_inside_volume, py::arg("name"), py::arg("shape"), py::arg("volume"));
  m.def("check_penetration", &check_penetration, py::arg("spec"), py::arg("shape"), py::arg("labels"),
        py::arg("allowed_ids"), py::arg("contour"), py::arg("control_point") = -1,
        py::call_guard<py::gil_scoped_release>(),
        "Sweep one contour's vertices (0 = a, 1 = b) about the medial axis; control_point -1 = all stations.");
  m.def("check_muscle_penetration", &check_muscle_penetration, py::arg("spec"), py::arg("shape"), py::arg("labels"),
        py::arg("allowed_ids"), py::call_guard<py::gil_scoped_release>());

  py::class_<ShrinkResult>(m, "ShrinkResult")
      .def_readonly("spec", &ShrinkResult::spec)
      .def_readonly("check", &ShrinkResult::check)
      .def_readonly("rounds", &ShrinkResult::rounds);
  m.def("shrink_to_fit",
        [](const MuscleSpec& spec, const Volume& labels, const std::vector<int>& allowed_ids, int rounds,
           std::shared_ptr<Volume> ct, std::shared_ptr<Volume> wall_labels, const std::vector<int>& wall_ids) {
          const ShapeContext context = shape_context(ct, wall_labels, wall_ids);
          py::gil_scoped_release release;
          return shrink_to_fit(spec, labels, allowed_ids, rounds, context);
        },
        py::arg("spec"), py::arg("labels"), py::arg("allowed_ids"), py::arg("rounds") = 6, py::arg("ct") = nullptr,
        py::arg("wall_labels") = nullptr, py::arg("wall_ids") = std::vector<int>{},
        "Shrink a colliding muscle to fit; ct, wall_labels and wall_ids are build_shape's.");

  py::class_<RegionContext>(m, "RegionContext")
      .def_readonly("voxel_count", &RegionContext::voxel_count)
      .def_readonly("centroid", &RegionContext::centroid)
      .def_readonly("axes", &RegionContext::axes)
      .def_readonly("spread", &RegionContext::spread)
      .def_readonly("box_min", &RegionContext::box_min)
      .def_readonly("box_max", &RegionContext::box_max)
      .def_readonly("plane", &RegionContext::plane)
      .def_readonly("bone_distance", &RegionContext::bone_distance)
      .def_readonly("skin_distance", &RegionContext::skin_distance);
  m.def("region_context", &region_context, py::arg("labels"), py::arg("region_id"), py::arg("point"),
        py::arg("bone_id") = -1, py::arg("skin_id") = -1, py::arg("near_radius") = 0.0,
        py::call_guard<py::gil_scoped_release>());
  m.def("surface_normals",
        [](const Volume& labels, const std::vector<int>& region_ids, int radius) {
          std::array<Volume, 3> n;
          {
            py::gil_scoped_release release;
            n = surface_normals(labels, region_ids, radius);
          }
          return py::make_tuple(std::make_shared<Volume>(std::move(n[0])), std::make_shared<Volume>(std::move(n[1])),
                                std::make_shared<Volume>(std::move(n[2])));
        },
        py::arg("labels"), py::arg("region_ids"), py::arg("radius") = 1,
        "Outward unit normals (x, y, z volumes, world axes) of the surface of the regions' union, "
        "from the gradient of its box-smoothed mask; 0 where it is flat.");
  m.def("sample_plane",
        [](const Volume& v, const SlicingPlane& p, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi,
           std::array<int, 2> size, bool nearest, float outside) {
          std::vector<float> values;
          {
            py::gil_scoped_release release;
            values = sample_plane(v, p, lo, hi, size[0], size[1], nearest, outside);
          }
          py::array_t<float> a({py::ssize_t(size[1]), py::ssize_t(size[0])});
          std::copy(values.begin(), values.end(), a.mutable_data());
          return a;
        },
        py::arg("volume"), py::arg("plane"), py::arg("lo"), py::arg("hi"), py::arg("size"), py::arg("nearest") = false,
        py::arg("outside") = std::numeric_limits<float>::quiet_NaN(),
        "The volume on a (height, width) grid of plane coordinates lo..hi (sample centres, row 0 at lo's t); "
        "nearest for label volumes; outside the volume: `outside`.");

  py::class_<MuscleVolume>(m, "MuscleVolume", "Sparse muscle, tendon and fiber_direction grids.")
      .def_property_readonly("dims", [](const MuscleVolume& v) { return v.space().dims; })
      .def_property_readonly("index_to_world", [](const MuscleVolume& v) { return v.space().index_to_world; })
      .def_property_readonly("active_voxels", &MuscleVolume::active_voxels)
      .def_property_readonly("tendon_voxels", &MuscleVolume::tendon_voxels)
      .def_property_readonly("memory_bytes", &MuscleVolume::memory_bytes)
      .def("muscle", &MuscleVolume::muscle, py::arg("i"), py::arg("j"), py::arg("k"))
      .def("tendon", &MuscleVolume::tendon, py::arg("i"), py::arg("j"), py::arg("k"))
      .def("direction", &MuscleVolume::direction, py::arg("i"), py::arg("j"), py::arg("k"));

  m.def("upsampled_space",
        [](const Volume& ct, int factor) {
          const VoxelSpace s = upsampled_space(ct, factor);
          return py::make_tuple(s.dims, s.index_to_world);
        },
        py::arg("ct"), py::arg("factor"), "(dims, index_to_world) of the CT refined factor times per axis.");
  m.def("voxelize_fibers",
        [](const std::vector<FiberBundle>& bundles, std::array<std::int64_t, 3> dims, const Eigen::Matrix4d& A,
           double width, double sigma, int threads) {
          VoxelSpace s{dims, A};
          VoxelizeSettings st;
          st.line_width_voxels = width, st.sigma_voxels = sigma, st.threads = threads;
          py::gil_scoped_release release;
          return voxelize_fibers(bundles, s, st);
        },
        py::arg("bundles"), py::arg("dims"), py::arg("index_to_world"), py::arg("line_width_voxels") = VoxelizeSettings{}.line_width_voxels,
        py::arg("sigma_voxels") = VoxelizeSettings{}.sigma_voxels, py::arg("threads") = VoxelizeSettings{}.threads);
  m.def("write_muscle_vdb",
        [](const std::string& path, const MuscleVolume& mv, std::shared_ptr<Volume> ct, std::shared_ptr<Volume> labels,
           const std::map<int, std::string>& regions, const std::vector<std::string>& muscles,
           std::array<float, 2> window, const std::map<std::string, std::string>& meta, const std::string& source,
           double world_scale) {
          MuscleVdbExtras ex{ct.get(), labels.get(), window, regions, muscles, source, world_scale};
          py::gil_scoped_release release;
          write_muscle_vdb(path, mv, ex, meta);
        },
        py::arg("path"), py::arg("muscles"), py::arg("ct") = nullptr, py::arg("labels") = nullptr,
        py::arg("region_names") = std::map<int, std::string>{}, py::arg("muscle_names") = std::vector<std::string>{},
        py::arg("density_window") = std::array<float, 2>{0.0f, 1500.0f},
        py::arg("metadata") = std::map<std::string, std::string>{}, py::arg("source") = "",
        py::arg("world_scale") = 1.0,
        "Write muscle, tendon, fiber_direction (+ label, ct, density) atomically; source: the CT as "
        "a reader of the file finds it; world_scale multiplies the transforms (0.001: mm to metres).");
  m.def("surface_isovalue",
        [](double width, double sigma, double inset) {
          VoxelizeSettings v;
          v.line_width_voxels = width, v.sigma_voxels = sigma;
          return surface_isovalue(v, {inset});
        },
        py::arg("line_width_voxels") = VoxelizeSettings{}.line_width_voxels,
        py::arg("sigma_voxels") = VoxelizeSettings{}.sigma_voxels, py::arg("inset_voxels") = SurfaceSettings{}.inset_voxels,
        "The muscle grid's value on its surface (muscle_surface's isovalue) for these line settings.");
  m.def("surface_offset",
        [](std::array<std::int64_t, 3> dims, const Eigen::Matrix4d& A, double width, double sigma, double inset) {
          VoxelizeSettings v;
          v.line_width_voxels = width, v.sigma_voxels = sigma;
          return surface_offset(VoxelSpace{dims, A}, v, {inset});
        },
        py::arg("dims"), py::arg("index_to_world"), py::arg("line_width_voxels") = VoxelizeSettings{}.line_width_voxels,
        py::arg("sigma_voxels") = VoxelizeSettings{}.sigma_voxels, py::arg("inset_voxels") = SurfaceSettings{}.inset_voxels,
        "How far (world units) the muscle surface lies outside the fibers it wraps in this voxel space.");
  m.def("muscle_surface",
        [](const MuscleVolume& mv, const std::string& grid, double width, double sigma, double inset) {
          if (grid != "muscle" && grid != "tendon") throw Error("grid must be 'muscle' or 'tendon', got '" + grid + "'");
          VoxelizeSettings v;
          v.line_width_voxels = width, v.sigma_voxels = sigma;
          TriangleMesh mesh;
          {
            py::gil_scoped_release release;
            mesh = muscle_surface(mv, grid == "tendon" ? MuscleGrid::Tendon : MuscleGrid::Muscle, v, {inset});
          }
          py::array_t<std::int32_t> tris({py::ssize_t(mesh.triangles.size()), py::ssize_t(3)});
          std::copy_n(mesh.triangles.data()->data(), 3 * mesh.triangles.size(), tris.mutable_data());
          return py::make_tuple(to_array<3>(mesh.vertices), tris);
        },
        py::arg("volume"), py::arg("grid") = "muscle", py::arg("line_width_voxels") = VoxelizeSettings{}.line_width_voxels,
        py::arg("sigma_voxels") = VoxelizeSettings{}.sigma_voxels, py::arg("inset_voxels") = SurfaceSettings{}.inset_voxels,
        "(vertices (n, 3) world, triangles (m, 3) int32, counter-clockwise from outside): the closed surface of "
        "the volume's 'muscle' or 'tendon' grid, voxelized with these line settings.");
}

}  // namespace sinew::py_bindings
