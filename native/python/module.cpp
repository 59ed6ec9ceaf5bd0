#include "bindings.h"

#include <sinew/error.h>

namespace py = pybind11;

PYBIND11_MODULE(_native, m) {
  m.doc() = "Sinew native core: volumes, transfer functions, classification, muscle modeling";
  m.attr("__version__") = SINEW_VERSION;
  // C++ errors surface as Python exceptions of one hierarchy rooted at SinewError (the
  // sinew package adds SpecError and SessionError under it). FileError is also an OSError, so
  // code that handles file trouble the Python way catches it too.
  static py::handle error = PyErr_NewExceptionWithDoc(
      "sinew._native.SinewError", "Base of every error Sinew raises.", PyExc_Exception, nullptr);
  if (!error) throw py::error_already_set();
  const py::tuple file_bases = py::make_tuple(error, py::handle(PyExc_OSError));
  static py::handle file_error = PyErr_NewExceptionWithDoc(
      "sinew._native.FileError", "A file that cannot be read or written as asked; the message names it.",
      file_bases.ptr(), nullptr);
  if (!file_error) throw py::error_already_set();
  m.attr("SinewError") = error;
  m.attr("FileError") = file_error;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const sinew::FileError& e) {
      PyErr_SetString(file_error.ptr(), e.what());
    } catch (const sinew::Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });
  sinew::py_bindings::bind_volume(m);
  sinew::py_bindings::bind_transfer_function(m);
  sinew::py_bindings::bind_modeling(m);
  sinew::py_bindings::bind_classification(m);
}
