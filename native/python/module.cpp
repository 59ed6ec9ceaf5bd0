#include "bindings.h"

#include <sinew/error.h>

namespace py = pybind11;

PYBIND11_MODULE(_native, m) {
  m.doc() = "Sinew native core: volumes, transfer functions, classification, muscle modeling";
  m.attr("__version__") = SINEW_VERSION;
  // C++ errors surface as Python exceptions: FileError is also an OSError-like ValueError so
  // callers can catch either the specific or the generic one.
  static py::exception<sinew::Error> error(m, "SinewError", PyExc_RuntimeError);
  static py::exception<sinew::FileError> file_error(m, "FileError", error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const sinew::FileError& e) {
      file_error(e.what());
    } catch (const sinew::Error& e) {
      error(e.what());
    }
  });
  sinew::py_bindings::bind_volume(m);
  sinew::py_bindings::bind_transfer_function(m);
  sinew::py_bindings::bind_modeling(m);
  sinew::py_bindings::bind_classification(m);
}
