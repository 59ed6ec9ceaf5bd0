#include "bindings.h"

#include <sinew/classification.h>
#include <sinew/error.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>

namespace py = pybind11;

namespace sinew::py_bindings {

namespace {

using Points = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

std::vector<Ray> to_rays(const Points& origins, const Points& directions) {
  if (origins.rows() != directions.rows()) throw py::value_error("origins and directions differ in length");
  std::vector<Ray> rays;
  for (Eigen::Index i = 0; i < origins.rows(); ++i)
    rays.push_back({origins.row(i).transpose(), directions.row(i).transpose()});
  return rays;
}

py::tuple from_rays(const std::vector<Ray>& rays) {
  Points o(rays.size(), 3), d(rays.size(), 3);
  for (std::size_t i = 0; i < rays.size(); ++i) o.row(i) = rays[i].origin, d.row(i) = rays[i].direction;
  return py::make_tuple(o, d);
}

HarmonicParams::Mode parse_mode(const std::string& m) {
  if (m == "multiclass") return HarmonicParams::Mode::Multiclass;
  if (m == "paper") return HarmonicParams::Mode::Paper;
  throw Error("classification mode must be 'multiclass' or 'paper', got '" + m + "'");
}

ClassificationMethod parse_method(const std::string& m) {
  if (m == "region_graph") return ClassificationMethod::RegionGraph;
  if (m == "seeded_merging") return ClassificationMethod::SeededMerging;
  throw Error("classification method must be 'region_graph' or 'seeded_merging' (the paper's), got '" + m + "'");
}

const char* method_name(ClassificationMethod m) {
  return m == ClassificationMethod::RegionGraph ? "region_graph" : "seeded_merging";
}

// Keyword parameters (the session file's "classification" names) onto the C++ structs.
void configure(ClassificationParams& p, const py::kwargs& kw) {
  for (const auto& item : kw) {
    const std::string k = item.first.cast<std::string>();
    const py::handle v = item.second;
    auto& h = p.harmonic;
    auto& s = p.sampling;
    if (k == "method") p.method = parse_method(v.cast<std::string>());
    else if (k == "mode") h.mode = parse_mode(v.cast<std::string>());
    else if (k == "visible_share") p.visible_share = v.cast<float>();
    else if (k == "brush_tolerance") p.brush_tolerance = v.cast<float>();
    else if (k == "partition_q") p.partition_q = v.cast<double>();
    else if (k == "context_q") p.context_q = v.cast<double>();
    else if (k == "walk_beta") p.random_walk.beta = v.cast<double>();
    else if (k == "walk_prior") p.random_walk.prior = v.cast<double>();
    else if (k == "sigma") h.sigma = v.cast<double>();
    else if (k == "theta") h.theta = v.cast<double>();
    else if (k == "margin") h.margin = v.cast<double>();
    else if (k == "class_mass_normalisation") h.class_mass_normalisation = v.cast<bool>();
    else if (k == "knn") h.knn = v.cast<int>();
    else if (k == "dense_max") h.dense_max = v.cast<int>();
    else if (k == "tolerance") h.tolerance = v.cast<double>();
    else if (k == "step") s.step = v.cast<double>();
    else if (k == "min_alpha") s.min_alpha = v.cast<float>();
    else if (k == "termination") s.termination = v.cast<float>();
    else if (k == "group_tolerance") s.group_tolerance = v.cast<float>();
    else if (k == "representatives") s.representatives = v.cast<int>();
    else if (k == "visible_only") s.visible_only = v.cast<bool>();
    else if (k == "min_group_samples") s.min_group_samples = v.cast<int>();
    else if (k == "min_observed_alpha") p.min_observed_alpha = v.cast<float>();
    else if (k == "brush_radius_px") p.brush_radius_px = v.cast<double>();
    else if (k == "srm_q") p.merging.q = v.cast<double>();
    else if (k == "fill_unseeded") p.merging.fill_unseeded = v.cast<bool>();
    else if (k == "srm_coarse_q") p.coarse_q = v.cast<double>();
    else if (k == "value_range") {
      if (v.is_none()) p.value_range.reset();
      else p.value_range = v.cast<std::array<float, 2>>();
    } else
      throw Error("classification: unknown parameter '" + k + "'");
  }
}

py::array_t<std::uint8_t> label_array(VoxelVector<std::uint8_t> labels, const std::array<std::int64_t, 3>& dims) {
  auto* heap = new VoxelVector<std::uint8_t>(std::move(labels));
  py::capsule owner(heap, [](void* p) { delete static_cast<VoxelVector<std::uint8_t>*>(p); });
  return py::array_t<std::uint8_t>({dims[2], dims[1], dims[0]}, heap->data(), owner);
}

py::dict counts(const std::map<int, std::size_t>& m) {
  py::dict d;
  for (const auto& [k, v] : m) d[py::int_(k)] = v;
  return d;
}

const char* mode_name(HarmonicParams::Mode m) {
  return m == HarmonicParams::Mode::Paper ? "paper" : "multiclass";
}

}  // namespace

void bind_classification(py::module_& m) {
  m.def("classification_defaults",
        [] {
          const ClassificationParams p;
          py::dict d;
          d["method"] = method_name(p.method);
          d["mode"] = mode_name(p.harmonic.mode);
          d["theta"] = p.harmonic.theta;
          d["sigma"] = p.harmonic.sigma;
          d["srm_q"] = p.merging.q;
          d["srm_coarse_q"] = p.coarse_q;
          d["fill_unseeded"] = p.merging.fill_unseeded;
          d["brush_radius_px"] = p.brush_radius_px;
          d["visible_share"] = p.visible_share;
          d["brush_tolerance"] = p.brush_tolerance;
          d["partition_q"] = p.partition_q;
          d["context_q"] = p.context_q;
          d["walk_beta"] = p.random_walk.beta;
          d["walk_prior"] = p.random_walk.prior;
          return d;
        },
        "The session's `classification` defaults, from the native parameter structs (their one source).");
  m.def("camera_rays",
        [](const std::string& type, Eigen::Vector3d origin, Eigen::Vector3d look_at, Eigen::Vector3d up,
           double fov_deg, double ortho_scale, std::array<int, 2> size, std::array<double, 2> pixel,
           double radius_px) {
          Camera c;
          if (type == "PERSP") c.type = Camera::Type::Perspective;
          else if (type == "ORTHO") c.type = Camera::Type::Orthographic;
          else throw Error("camera type must be 'PERSP' or 'ORTHO', got '" + type + "'");
          c.origin = origin, c.look_at = look_at, c.up = up, c.fov_deg = fov_deg, c.ortho_scale = ortho_scale;
          c.width = size[0], c.height = size[1];
          return from_rays(brush_rays(c, pixel[0], pixel[1], radius_px));
        },
        py::arg("type"), py::arg("origin"), py::arg("look_at"), py::arg("up"), py::arg("fov_deg") = 30.0,
        py::arg("ortho_scale") = 1.0, py::arg("size") = std::array<int, 2>{800, 800}, py::arg("pixel"),
        py::arg("radius_px") = 0.0,
        "World rays (origins (n,3), directions (n,3)) of a brush of radius_px around a pixel.");
  m.def("brush_offsets", &brush_offsets, py::arg("radius_px"),
        "Pixel offsets (dx, dy) of the brush disc, the clicked pixel (0, 0) first.");
  m.def("index_rays_to_world",
        [](const Volume& v, const Points& o, const Points& d) {
          std::vector<Ray> rays = to_rays(o, d);
          for (auto& r : rays) r = index_ray_to_world(v, r);
          return from_rays(rays);
        },
        py::arg("volume"), py::arg("origins"), py::arg("directions"));
  m.def("sample_ray",
        [](const Volume& v, const TransferFunction& tf, Eigen::Vector3d origin, Eigen::Vector3d direction,
           double step, float visible_share) {
          RaySamplingParams p;
          p.step = step;
          const RayResult r = sample_ray(v, tf, {origin, direction}, p);
          py::dict out;
          out["hit"] = r.hit;
          out["observed"] = r.observed;
          std::vector<std::int64_t> voxels;
          std::vector<int> groups;
          std::vector<float> weights;
          for (const auto& s : r.samples)
            voxels.push_back(s.voxel), groups.push_back(s.group), weights.push_back(s.weight);
          out["voxels"] = voxels;
          out["groups"] = groups;
          out["weights"] = weights;
          out["representatives"] = r.representatives;
          out["visible"] = visible_samples(r, visible_share);
          return out;
        },
        py::arg("volume"), py::arg("transfer_function"), py::arg("origin"), py::arg("direction"),
        py::arg("step") = 0.5, py::arg("visible_share") = ClassificationParams{}.visible_share,
        "One world ray through the volume: composite, samples (voxels, colour groups, compositing "
        "weights), the paper's representatives and the visible samples (what a click labels).");
  m.def("harmonic_classify",
        [](const Eigen::MatrixXd& XL, const std::vector<int>& ids, const Eigen::MatrixXd& XU, const py::kwargs& kw) {
          ClassificationParams p;
          configure(p, kw);
          HarmonicResult r;
          {
            py::gil_scoped_release release;
            r = harmonic_classify(XL, ids, XU, p.harmonic);
          }
          py::dict out;
          out["labels"] = r.labels;
          out["harmonic"] = r.harmonic;
          out["confidence"] = r.confidence;
          out["reached"] = r.reached;
          out["classes"] = r.classes;
          out["dense"] = r.dense;
          out["edges"] = r.edges;
          return out;
        },
        py::arg("labeled_features"), py::arg("labeled_ids"), py::arg("unlabeled_features"),
        "Harmonic classifier over feature rows; keywords as Classification.configure.");
  m.def("region_merging",
        [](const Volume& v, const std::vector<std::int64_t>& voxels, const std::vector<int>& regions, double q,
           bool fill_unseeded, std::array<float, 2> value_range) {
          if (voxels.size() != regions.size()) throw py::value_error("one region per seed voxel is needed");
          std::vector<Seed> seeds;
          for (std::size_t i = 0; i < voxels.size(); ++i) seeds.push_back({voxels[i], regions[i]});
          RegionMergingResult r;
          {
            py::gil_scoped_release release;
            const RegionMerging rm(v, value_range[0], value_range[1]);
            RegionMergingParams p;
            p.q = q;
            p.fill_unseeded = fill_unseeded;
            r = rm.run(seeds, p);
          }
          return label_array(std::move(r.labels), v.dims);
        },
        py::arg("volume"), py::arg("seed_voxels"), py::arg("seed_regions"), py::arg("q") = RegionMergingParams{}.q,
        py::arg("fill_unseeded") = false, py::arg("value_range") = std::array<float, 2>{0, 0},
        "Seeded statistical region merging: a (z, y, x) uint8 label array.");

  m.def("region_partition",
        [](const Volume& v, double q, std::array<float, 2> value_range) {
          std::pair<VoxelVector<std::int32_t>, std::size_t> r;
          {
            py::gil_scoped_release release;
            const RegionMerging rm(v, value_range[0], value_range[1]);
            RegionMergingParams p;
            p.q = q;
            r = rm.partition(p);
          }
          auto* heap = new VoxelVector<std::int32_t>(std::move(r.first));
          py::capsule owner(heap, [](void* p) { delete static_cast<VoxelVector<std::int32_t>*>(p); });
          return py::make_tuple(py::array_t<std::int32_t>({v.dims[2], v.dims[1], v.dims[0]}, heap->data(), owner),
                                r.second);
        },
        py::arg("volume"), py::arg("q") = RegionMergingParams{}.q,
        py::arg("value_range") = std::array<float, 2>{0, 0},
        "Unseeded region merging: ((z, y, x) int32 region index per voxel, -1 on NaN; region count).");
  py::class_<Classification>(m, "Classification",
      "Marks accumulate (each under its transfer function); run() classifies with all of them.")
      .def(py::init([](std::shared_ptr<Volume> volume, std::vector<int> region_ids, const py::kwargs& kw) {
             ClassificationParams p;
             configure(p, kw);
             return std::make_unique<Classification>(std::move(volume), std::move(region_ids), p);
           }),
           py::arg("volume"), py::arg("region_ids"))
      .def("configure", [](Classification& c, const py::kwargs& kw) { configure(c.params(), kw); },
           "Change parameters: method, visible_share, brush_tolerance, partition_q, context_q, walk_beta, walk_prior, mode, sigma, theta, margin, class_mass_normalisation, knn, dense_max, "
           "tolerance, step, min_alpha, termination, group_tolerance, representatives, visible_only, min_group_samples, "
           "min_observed_alpha, srm_q, fill_unseeded, srm_coarse_q, value_range.")
      .def("add_transfer_function", &Classification::add_transfer_function, py::arg("transfer_function"))
      .def("add_mark",
           [](Classification& c, int region, const Points& o, const Points& d, int tf) {
             const std::vector<Ray> rays = to_rays(o, d);
             MarkSummary s;
             {
               py::gil_scoped_release release;
               s = c.add_mark(region, rays, tf);
             }
             py::dict out;
             out["region"] = s.region;
             out["rays"] = s.rays;
             out["rays_hit"] = s.rays_hit;
             out["labeled_points"] = s.labeled_points;
             out["unlabeled_points"] = s.unlabeled_points;
             return out;
           },
           py::arg("region"), py::arg("origins"), py::arg("directions"), py::arg("transfer_function") = 0,
           "Add a mark: world rays with a region id; returns its sample counts.")
      .def_property_readonly("mark_count", &Classification::mark_count)
      .def("clear_marks", &Classification::clear_marks,
           "Forget marks and transfer functions; the merging channels and region graph stay cached.")
      .def("run", [](Classification& c) {
             ClassificationResult r;
             {
               py::gil_scoped_release release;
               r = c.run();
             }
             py::dict rep;
             rep["labeled_points"] = r.labeled_points;
             rep["unlabeled_points"] = r.unlabeled_points;
             rep["labeled_per_region"] = counts(r.labeled_per_region);
             rep["seeds_per_region"] = counts(r.seeds_per_region);
             rep["voxels_per_region"] = counts(r.voxels_per_region);
             rep["unclassified_voxels"] = r.unclassified_voxels;
             rep["unreached_points"] = r.unreached_points;
             rep["graph_edges"] = r.graph_edges;
             rep["dense_graph"] = r.dense_graph;
             rep["srm_regions"] = r.srm_regions;
             rep["boundary_regions"] = r.boundary_regions;
             rep["value_range"] = r.value_range;
             py::dict models;
             for (const auto& [id, m] : r.class_models) models[py::int_(id)] = py::dict(py::arg("centre") = m[0], py::arg("spread") = m[1]);
             rep["class_models"] = models;
             rep["confidence"] = label_array(std::move(r.confidence), c.volume().dims);
             rep["seconds"] = py::dict(py::arg("harmonic") = r.seconds_harmonic,
                                       py::arg("merging_channels") = r.seconds_channels,
                                       py::arg("merging") = r.seconds_merging);
             std::vector<std::int64_t> sv;
             std::vector<int> sr;
             for (const auto& s : r.seeds) sv.push_back(s.voxel), sr.push_back(s.region);
             rep["seed_voxels"] = sv;
             rep["seed_regions"] = sr;
             return py::make_tuple(label_array(std::move(r.labels), c.volume().dims), rep);
           },
           "Classify with all marks: ((z, y, x) uint8 labels, report dict).");
}

}  // namespace sinew::py_bindings
