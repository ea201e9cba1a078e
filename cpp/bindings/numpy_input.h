// Checked conversion of Python arguments to C-contiguous float64 / int32
// numpy arrays. Every failure is a Python ValueError whose message starts
// with the argument's name, e.g. "pose: expected shape (22, 3), got (21, 3)".
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <string>
#include <vector>

namespace tc::bindings {

namespace py = pybind11;

using Float64Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Int32Array = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;

/// Any real numeric array-like (float or integer dtypes; not bool, complex,
/// strings or objects), converted explicitly to C-contiguous float64. No copy
/// when the input already is one.
Float64Array to_float64(py::handle value, const std::string& name);

/// Any integer array-like whose values fit in int32, converted explicitly to
/// C-contiguous int32. Floats are refused.
Int32Array to_int32(py::handle value, const std::string& name);

/// Shape check; -1 in `expected` matches any size. `pattern` (e.g. "(N, 3)")
/// is shown in the message when given, otherwise `expected` is.
void require_shape(const py::array& array, const std::vector<py::ssize_t>& expected,
                   const std::string& name, const std::string& pattern = "");

/// ValueError when any element is NaN or infinite.
void require_finite(const Float64Array& array, const std::string& name);

/// "(22, 3)", "(5,)".
std::string shape_text(const std::vector<py::ssize_t>& shape);
std::string shape_text(const py::array& array);

}  // namespace tc::bindings
