#include "bindings/option_class.h"

#include <algorithm>
#include <climits>

namespace tc::bindings {
namespace {

bool is_bool(py::handle h) {
  return PyBool_Check(h.ptr()) || py::str(py::type::of(h).attr("__name__")).cast<std::string>() == "bool_";
}

}  // namespace

std::string python_repr(py::handle value) {
  std::string text = py::repr(value).cast<std::string>();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text + " (" + py::str(py::type::of(value).attr("__name__")).cast<std::string>() + ")";
}

double OptionValue<double>::from_python(py::handle h, const std::string& where) {
  const bool number = PyFloat_Check(h.ptr()) || PyLong_Check(h.ptr()) || PyIndex_Check(h.ptr()) ||
                      (py::hasattr(h, "__float__") && !PyUnicode_Check(h.ptr()) && !PyBytes_Check(h.ptr()));
  if (!number || is_bool(h)) throw py::type_error(where + ": expected a number, got " + python_repr(h));
  const double v = PyFloat_AsDouble(h.ptr());
  if (PyErr_Occurred()) throw py::error_already_set();
  return v;
}

int OptionValue<int>::from_python(py::handle h, const std::string& where) {
  if (!PyIndex_Check(h.ptr()) || is_bool(h)) throw py::type_error(where + ": expected an integer, got " + python_repr(h));
  const py::int_ i = py::reinterpret_steal<py::int_>(PyNumber_Index(h.ptr()));
  if (!i) throw py::error_already_set();
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(i.ptr(), &overflow);
  if (overflow != 0 || v < INT_MIN || v > INT_MAX) {
    throw py::value_error(where + ": " + python_repr(h) + " is out of range for a 32-bit integer");
  }
  return static_cast<int>(v);
}

bool OptionValue<bool>::from_python(py::handle h, const std::string& where) {
  if (!is_bool(h)) throw py::type_error(where + ": expected True or False, got " + python_repr(h));
  return PyObject_IsTrue(h.ptr()) == 1;
}

std::string OptionValue<std::string>::from_python(py::handle h, const std::string& where) {
  if (!py::isinstance<py::str>(h)) throw py::type_error(where + ": expected a string, got " + python_repr(h));
  return h.cast<std::string>();
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace tc::bindings
