#pragma once
// Each binding file fills in one part of the sinew._native module; module.cpp calls them all.
#include <pybind11/pybind11.h>

namespace sinew::py_bindings {
void bind_volume(pybind11::module_& m);
void bind_transfer_function(pybind11::module_& m);
void bind_modeling(pybind11::module_& m);
void bind_classification(pybind11::module_& m);
}  // namespace sinew::py_bindings
