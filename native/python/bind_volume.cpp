#include "bindings.h"

#include <sinew/error.h>
#include <sinew/io.h>
#include <sinew/memory.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <memory>

namespace py = pybind11;

namespace sinew::py_bindings {

namespace {

ValueType parse_type(const std::string& name) {
  for (ValueType t : {ValueType::Int8, ValueType::UInt8, ValueType::Int16, ValueType::UInt16,
                      ValueType::Int32, ValueType::UInt32, ValueType::Int64, ValueType::UInt64,
                      ValueType::Float32, ValueType::Float64})
    if (name == value_type_name(t)) return t;
  throw py::value_error("unknown value type '" + name + "'");
}

GridKind parse_kind(const std::string& name) {
  if (name == "scalar") return GridKind::Scalar;
  if (name == "fog") return GridKind::Fog;
  if (name == "label") return GridKind::Label;
  if (name == "mask") return GridKind::Mask;
  throw py::value_error("grid kind must be 'scalar', 'fog', 'label' or 'mask', got '" + name + "'");
}

// The numpy view (z, y, x) of a volume's values; it keeps the volume alive.
py::array_t<float> values_view(py::object self) {
  auto& v = self.cast<Volume&>();
  const py::ssize_t nx = v.dims[0], ny = v.dims[1], nz = v.dims[2];
  return py::array_t<float>({nz, ny, nx},
                            {ny * nx * py::ssize_t(sizeof(float)), nx * py::ssize_t(sizeof(float)),
                             py::ssize_t(sizeof(float))},
                            v.values.data(), self);
}

}  // namespace

void bind_volume(py::module_& m) {
  py::class_<Volume, std::shared_ptr<Volume>>(m, "Volume",
      "Dense float32 CT volume; `values` is a (z, y, x) numpy view without copy.")
      .def(py::init([](py::array_t<float, py::array::c_style | py::array::forcecast> values,
                       const Eigen::Matrix4d& index_to_world, const std::string& units) {
             if (values.ndim() != 3) throw py::value_error("values must be a 3D array (z, y, x)");
             auto v = std::make_shared<Volume>(
                 std::array<std::int64_t, 3>{values.shape(2), values.shape(1), values.shape(0)});
             std::copy(values.data(), values.data() + values.size(), v->values.begin());
             v->index_to_world = index_to_world;
             v->units = units;
             return v;
           }),
           py::arg("values"), py::arg("index_to_world") = Eigen::Matrix4d::Identity(),
           py::arg("units") = "")
      .def_property_readonly("values", &values_view)
      .def_property_readonly("dims", [](const Volume& v) { return v.dims; },
                             "(nx, ny, nz), x fastest")
      .def_property("index_to_world", [](const Volume& v) { return v.index_to_world; },
                    [](Volume& v, const Eigen::Matrix4d& A) { v.index_to_world = A; })
      .def_property_readonly("spacing", &Volume::spacing)
      .def_property_readonly("origin", &Volume::origin)
      .def_property_readonly("value_range", &Volume::value_range)
      .def_property_readonly("original_type", [](const Volume& v) { return value_type_name(v.original_type); })
      .def_readwrite("units", &Volume::units)
      .def_readwrite("space", &Volume::space, "\"LPS\", \"RAS\" or \"\" (the file does not say)")
      .def_readonly("source", &Volume::source)
      .def("__repr__", [](const Volume& v) {
        return "<sinew.Volume " + std::to_string(v.dims[0]) + "x" + std::to_string(v.dims[1]) + "x" +
               std::to_string(v.dims[2]) + " " + value_type_name(v.original_type) + ">";
      });

  m.def("memory_limit", &memory_limit,
        "Largest allocation (bytes) a reader may make; half the machine's memory unless "
        "SINEW_MEMORY_LIMIT or set_memory_limit says otherwise.");
  m.def("set_memory_limit", &set_memory_limit, py::arg("bytes"),
        "Sets the memory limit of this process in bytes; 0 returns to the default.");
  m.def("read_volume", &read_volume, py::arg("path"), py::call_guard<py::gil_scoped_release>(),
        "Read a CT file or DICOM series folder (format chosen by extension).");
  m.def("read_nrrd", &read_nrrd, py::arg("path"), py::call_guard<py::gil_scoped_release>());
  m.def("read_metaimage", &read_metaimage, py::arg("path"), py::call_guard<py::gil_scoped_release>());
  m.def("read_nifti", &read_nifti, py::arg("path"), py::call_guard<py::gil_scoped_release>());
  m.def("read_slc", &read_slc, py::arg("path"), py::call_guard<py::gil_scoped_release>());
  m.def("read_dicom_series", &read_dicom_series, py::arg("path"),
        py::call_guard<py::gil_scoped_release>(),
        "Read a folder holding one DICOM series (or one DICOM file).");
  m.def("read_vdb", &read_vdb, py::arg("path"), py::arg("grid") = "",
        py::call_guard<py::gil_scoped_release>());
  m.def("read_raw",
        [](const std::string& path, std::array<std::int64_t, 3> dims, const std::string& type,
           bool big_endian, std::int64_t header_bytes, Eigen::Vector3d spacing, Eigen::Vector3d origin) {
          RawLayout l{dims, parse_type(type), big_endian, header_bytes, spacing, origin};
          py::gil_scoped_release release;
          return read_raw(path, l);
        },
        py::arg("path"), py::arg("dims"), py::arg("type"), py::arg("big_endian") = false,
        py::arg("header_bytes") = 0, py::arg("spacing") = Eigen::Vector3d(1, 1, 1),
        py::arg("origin") = Eigen::Vector3d(0, 0, 0));
  m.def("write_nrrd", &write_nrrd, py::arg("path"), py::arg("volume"),
        py::call_guard<py::gil_scoped_release>());
  m.def("write_vdb",
        [](const std::string& path, const std::vector<py::tuple>& grids,
           const std::map<std::string, std::string>& metadata, double world_scale) {
          std::vector<std::shared_ptr<Volume>> keep;
          std::vector<VdbGrid> gs;
          for (const auto& t : grids) {
            if (t.size() != 4 && t.size() != 5)
              throw py::value_error("each grid is (name, volume, background, kind[, region])");
            keep.push_back(t[1].cast<std::shared_ptr<Volume>>());
            gs.push_back({t[0].cast<std::string>(), keep.back().get(), t[2].cast<float>(),
                          parse_kind(t[3].cast<std::string>()), t.size() == 5 ? t[4].cast<int>() : 0});
            if ((gs.back().kind == GridKind::Mask) != (t.size() == 5))
              throw py::value_error("a 'mask' grid, and only it, names its region: (name, volume, 0, 'mask', region)");
          }
          py::gil_scoped_release release;
          write_vdb(path, gs, metadata, world_scale);
        },
        py::arg("path"), py::arg("grids"), py::arg("metadata") = std::map<std::string, std::string>{},
        py::arg("world_scale") = 1.0,
        "Write grids [(name, volume, background, kind)] atomically, kind 'scalar', 'fog' "
        "(densities 0..1) or 'label' (Int32 region ids), or (name, label volume, 0, 'mask', region): "
        "1 where the volume holds that region (a fog grid); voxels equal to the background stay "
        "inactive; world_scale multiplies the transforms (0.001: mm to metres).");
}

}  // namespace sinew::py_bindings
