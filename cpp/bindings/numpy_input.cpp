#include "bindings/numpy_input.h"

#include <cmath>
#include <limits>
#include <sstream>

namespace tc::bindings {
namespace {

[[noreturn]] void value_error(const std::string& name, const std::string& what) {
  throw py::value_error(name + ": " + what);
}

py::array as_numpy(py::handle value, const std::string& name) {
  if (value.is_none()) value_error(name, "expected an array, got None");
  try {
    return py::module_::import("numpy").attr("asarray")(value);
  } catch (py::error_already_set& error) {
    value_error(name, std::string("cannot be converted to an array (") + error.what() + ")");
  }
}

std::string dtype_text(const py::array& array) {
  return py::str(array.dtype()).cast<std::string>();
}

}  // namespace

std::string shape_text(const std::vector<py::ssize_t>& shape) {
  std::ostringstream s;
  s << "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s << ", ";
    s << shape[i];
  }
  if (shape.size() == 1) s << ",";
  s << ")";
  return s.str();
}

std::string shape_text(const py::array& array) {
  return shape_text(std::vector<py::ssize_t>(array.shape(), array.shape() + array.ndim()));
}

Float64Array to_float64(py::handle value, const std::string& name) {
  py::array array = as_numpy(value, name);
  const char kind = array.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u') {
    value_error(name, "expected a real numeric array (float or integer), got dtype " +
                          dtype_text(array));
  }
  // Explicit conversion; returns the same object when already float64 C-contiguous.
  py::object converted = py::module_::import("numpy").attr("ascontiguousarray")(
      array, py::arg("dtype") = py::dtype::of<double>());
  return Float64Array::ensure(converted);
}

Int32Array to_int32(py::handle value, const std::string& name) {
  py::array array = as_numpy(value, name);
  const char kind = array.dtype().kind();
  // An empty list becomes an empty float64 array in numpy: accept it.
  const bool empty_numeric = array.size() == 0 && kind == 'f';
  if (kind != 'i' && kind != 'u' && !empty_numeric) {
    value_error(name, "expected an integer array, got dtype " + dtype_text(array));
  }
  const bool is_int32 = kind == 'i' && array.dtype().itemsize() == 4;
  if (!is_int32 && !empty_numeric) {
    // Values must survive the narrowing conversion.
    const py::int_ lo(array.attr("min")());
    const py::int_ hi(array.attr("max")());
    const bool fits = lo >= py::int_(std::numeric_limits<std::int32_t>::min()) &&
                      hi <= py::int_(std::numeric_limits<std::int32_t>::max());
    if (!fits) value_error(name, "values do not fit in int32");
  }
  py::object converted = py::module_::import("numpy").attr("ascontiguousarray")(
      array, py::arg("dtype") = py::dtype::of<std::int32_t>());
  return Int32Array::ensure(converted);
}

void require_shape(const py::array& array, const std::vector<py::ssize_t>& expected,
                   const std::string& name, const std::string& pattern) {
  bool ok = array.ndim() == static_cast<py::ssize_t>(expected.size());
  for (std::size_t i = 0; ok && i < expected.size(); ++i) {
    ok = expected[i] < 0 || array.shape(static_cast<py::ssize_t>(i)) == expected[i];
  }
  if (!ok) {
    value_error(name, "expected shape " + (pattern.empty() ? shape_text(expected) : pattern) +
                          ", got " + shape_text(array));
  }
}

void require_finite(const Float64Array& array, const std::string& name) {
  const double* data = array.data();
  const py::ssize_t n = array.size();
  for (py::ssize_t i = 0; i < n; ++i) {
    if (!std::isfinite(data[i])) {
      std::ostringstream msg;
      msg << "contains a non-finite value (" << data[i] << ") at flat index " << i;
      value_error(name, msg.str());
    }
  }
}

}  // namespace tc::bindings
