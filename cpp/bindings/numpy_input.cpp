#include "bindings/numpy_input.h"

#include <algorithm>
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

std::string type_name(py::handle value) {
  return py::str(py::type::of(value).attr("__name__")).cast<std::string>();
}

[[noreturn]] void type_error(const std::string& name, const std::string& expected, py::handle value) {
  throw py::type_error(name + ": expected " + expected + ", got " + type_name(value));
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

void require_finite_or_nan(const Float64Array& array, const std::string& name, double limit) {
  const double* data = array.data();
  for (py::ssize_t i = 0; i < array.size(); ++i) {
    if (std::isnan(data[i])) continue;
    if (!(std::abs(data[i]) <= limit)) {
      std::ostringstream msg;
      msg << data[i] << " at flat index " << i << " is " << (std::isfinite(data[i]) ? "beyond +-" : "not finite (limit +-")
          << limit << (std::isfinite(data[i]) ? "" : ")");
      value_error(name, msg.str());
    }
  }
}

void require_within(const Float64Array& array, double lo, double hi, bool nan_ok, const std::string& name) {
  const double* data = array.data();
  for (py::ssize_t i = 0; i < array.size(); ++i) {
    if (nan_ok && std::isnan(data[i])) continue;
    if (!(data[i] >= lo && data[i] <= hi)) {
      std::ostringstream msg;
      msg << "expected values in [" << lo << ", " << hi << "]" << (nan_ok ? " or NaN" : "") << ", got " << data[i]
          << " at flat index " << i;
      value_error(name, msg.str());
    }
  }
}

void require_indices(const Int32Array& array, std::int64_t lo, std::int64_t hi, const std::string& name) {
  const std::int32_t* data = array.data();
  for (py::ssize_t i = 0; i < array.size(); ++i) {
    if (data[i] < lo || data[i] >= hi) {
      value_error(name, "index " + std::to_string(data[i]) + " at position " + std::to_string(i) + " is outside [" +
                            std::to_string(lo) + ", " + std::to_string(hi) + ")");
    }
  }
}

int to_int(py::handle value, const std::string& name) {
  if (PyBool_Check(value.ptr()) || !PyIndex_Check(value.ptr())) type_error(name, "an integer", value);
  const py::int_ i = py::reinterpret_steal<py::int_>(PyNumber_Index(value.ptr()));
  if (!i) throw py::error_already_set();
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(i.ptr(), &overflow);
  if (overflow != 0 || v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
    value_error(name, py::repr(value).cast<std::string>() + " is out of range for a 32-bit integer");
  }
  return static_cast<int>(v);
}

std::string utf8_text(py::handle value, const std::string& name) {
  const py::object text = py::isinstance<py::str>(value) ? py::reinterpret_borrow<py::object>(value) : py::str(value);
  Py_ssize_t size = 0;
  const char* data = PyUnicode_AsUTF8AndSize(text.ptr(), &size);
  if (data == nullptr) {
    PyErr_Clear();
    value_error(name, "text that is not valid Unicode: " + py::repr(value).cast<std::string>());
  }
  return std::string(data, static_cast<std::size_t>(size));
}

std::string to_string(py::handle value, const std::string& name) {
  if (!py::isinstance<py::str>(value)) type_error(name, "a string", value);
  return utf8_text(value, name);
}

py::dict to_dict(py::handle value, const std::string& name) {
  if (!py::isinstance<py::dict>(value)) type_error(name, "a dict", value);
  return py::reinterpret_borrow<py::dict>(value);
}

py::sequence to_sequence(py::handle value, const std::string& name) {
  if (!py::isinstance<py::list>(value) && !py::isinstance<py::tuple>(value)) type_error(name, "a list", value);
  return py::reinterpret_borrow<py::sequence>(value);
}

py::object required_key(const py::dict& d, const char* key, const std::string& where) {
  if (!d.contains(key)) value_error(where, std::string("missing key '") + key + "'");
  return d[key];
}

void refuse_unknown_keys(const py::dict& d, const std::vector<std::string>& known, const std::string& where) {
  for (auto item : d) {
    const std::string key = utf8_text(item.first, where);
    if (!py::isinstance<py::str>(item.first) || std::find(known.begin(), known.end(), key) == known.end()) {
      std::string list;
      for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
      value_error(where, "unknown key " + py::repr(item.first).cast<std::string>() + " (known: " + list + ")");
    }
  }
}

std::string to_path(py::handle value, const std::string& name) {
  const bool path_like = py::isinstance<py::str>(value) || py::hasattr(value, "__fspath__");
  if (!path_like) type_error(name, "a file path (str or os.PathLike)", value);
  const py::object text = py::module_::import("os").attr("fspath")(value);
  if (!py::isinstance<py::str>(text)) type_error(name, "a file path as text (str or os.PathLike of str)", text);
  std::string path = utf8_text(text, name);
  if (path.find('\0') != std::string::npos) value_error(name, "the path contains a NUL character");
  if (path.empty()) value_error(name, "the path is empty");
  return path;
}

}  // namespace tc::bindings
