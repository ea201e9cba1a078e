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

/// ValueError unless every element is finite or NaN (NaN marks a missing value), and within
/// +-limit.
void require_finite_or_nan(const Float64Array& array, const std::string& name, double limit);

/// ValueError unless every element lies in [lo, hi] (NaN allowed when `nan_ok`).
void require_within(const Float64Array& array, double lo, double hi, bool nan_ok, const std::string& name);

/// ValueError unless every element lies in [lo, hi).
void require_indices(const Int32Array& array, std::int64_t lo, std::int64_t hi, const std::string& name);

/// A Python int (not bool, not float) as a C++ int; TypeError / ValueError naming the argument.
int to_int(py::handle value, const std::string& name);

/// A Python str; TypeError naming the argument.
std::string to_string(py::handle value, const std::string& name);

/// The UTF-8 bytes of a Python str (ValueError naming `name` for text that has none, such as lone
/// surrogates); any other object by its str().
std::string utf8_text(py::handle value, const std::string& name);

/// A dict; TypeError naming the argument.
py::dict to_dict(py::handle value, const std::string& name);

/// A list or tuple (not a str, not an array); TypeError naming the argument.
py::sequence to_sequence(py::handle value, const std::string& name);

/// dict[key], ValueError naming "where.key" when missing.
py::object required_key(const py::dict& d, const char* key, const std::string& where);

/// ValueError naming the first key of `d` that is not in `known`.
void refuse_unknown_keys(const py::dict& d, const std::vector<std::string>& known, const std::string& where);

/// An instance of the bound class T (e.g. FitOptions); TypeError naming the argument otherwise.
template <class T>
const T& to_instance(py::handle value, const std::string& name, const std::string& class_name) {
  if (!py::isinstance<T>(value)) {
    throw py::type_error(name + ": expected " + class_name + ", got " +
                         py::str(py::type::of(value).attr("__name__")).cast<std::string>());
  }
  return value.cast<const T&>();
}

/// A file path (str or os.PathLike) as UTF-8 text; TypeError naming the argument.
std::string to_path(py::handle value, const std::string& name);

/// "(22, 3)", "(5,)".
std::string shape_text(const std::vector<py::ssize_t>& shape);
std::string shape_text(const py::array& array);

}  // namespace tc::bindings
