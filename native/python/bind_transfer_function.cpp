#include "bindings.h"

#include <sinew/transfer_function.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

namespace py = pybind11;

namespace sinew::py_bindings {

namespace {
template <typename F>
py::array_t<float> map_rgba(const py::array_t<float, py::array::forcecast>& in, F f) {
  py::array_t<float> out(std::vector<py::ssize_t>{in.size(), 4});
  auto o = out.mutable_unchecked<2>();
  const float* p = in.data();
  for (py::ssize_t i = 0; i < in.size(); ++i) {
    const RGBA c = f(p[i]);
    for (int k = 0; k < 4; ++k) o(i, k) = c[k];
  }
  return out;
}
}  // namespace

void bind_transfer_function(py::module_& m) {
  using TF = TransferFunction;
  py::class_<TF>(m, "TransferFunction",
                 "Window (Map Range) + colour stops (Color Ramp): value -> RGBA.")
      .def(py::init([](float lo, float hi, const std::vector<std::array<float, 5>>& stops,
                       const std::string& interpolation) {
             std::vector<TF::Stop> s;
             for (const auto& st : stops) s.push_back({st[0], {st[1], st[2], st[3], st[4]}});
             TF::Interpolation i;
             if (interpolation == "LINEAR") i = TF::Interpolation::Linear;
             else if (interpolation == "CONSTANT") i = TF::Interpolation::Constant;
             else throw py::value_error("interpolation must be 'LINEAR' or 'CONSTANT', got '" + interpolation + "'");
             return TF(lo, hi, std::move(s), i);
           }),
           py::arg("window_low"), py::arg("window_high"), py::arg("stops"),
           py::arg("interpolation") = "LINEAR", "stops: [(position, r, g, b, a), ...]")
      .def_property_readonly("window", [](const TF& t) { return std::array<float, 2>{t.window_low(), t.window_high()}; })
      .def_property_readonly("interpolation", [](const TF& t) {
        return t.interpolation() == TF::Interpolation::Linear ? "LINEAR" : "CONSTANT";
      })
      .def_property_readonly("stops", [](const TF& t) {
        std::vector<std::array<float, 5>> out;
        for (const auto& s : t.stops()) out.push_back({s.position, s.color[0], s.color[1], s.color[2], s.color[3]});
        return out;
      })
      .def("evaluate_normalised",
           [](const TF& t, py::array_t<float, py::array::forcecast> pos) {
             return map_rgba(pos, [&](float x) { return t.evaluate_normalised(x); });
           },
           py::arg("t"), "Color Ramp at positions t: (n, 4) RGBA")
      .def("evaluate",
           [](const TF& t, py::array_t<float, py::array::forcecast> values) {
             return map_rgba(values, [&](float x) { return t.evaluate(x); });
           },
           py::arg("values"), "RGBA of raw values through the window: (n, 4)");
}

}  // namespace sinew::py_bindings
