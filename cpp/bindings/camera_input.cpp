#include "bindings/camera_input.h"

#include <algorithm>
#include <vector>

#include "bindings/numpy_input.h"
#include "bindings/option_class.h"

namespace tc::bindings {
namespace {

double camera_number(const py::dict& camera, const char* key, const std::string& where, bool required = true) {
  if (!camera.contains(key)) {
    if (required) throw py::value_error(where + ": missing key '" + key + "'");
    return 0.0;
  }
  return OptionValue<double>::from_python(camera[key], where + "." + key);
}

}  // namespace

PinholeView pinhole_view(py::handle given, const std::string& where) {
  if (!py::isinstance<py::dict>(given)) throw py::type_error(where + ": expected a dict {R, t, fx, fy, cx, cy, skew, width, height}");
  const py::dict camera = given.cast<py::dict>();
  static const std::vector<std::string> keys = {"R", "t", "fx", "fy", "cx", "cy", "skew", "width", "height"};
  for (auto item : camera) {
    const std::string key = py::str(item.first);
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
      throw py::value_error(where + ": unknown key '" + key + "' (expected R, t, fx, fy, cx, cy, skew, width, height)");
    }
  }
  if (!camera.contains("R") || !camera.contains("t")) throw py::value_error(where + ": needs R (3, 3) and t (3,)");
  const Float64Array r = to_float64(camera["R"], where + ".R"), t = to_float64(camera["t"], where + ".t");
  require_shape(r, {3, 3}, where + ".R");
  require_shape(t, {3}, where + ".t");
  require_finite(r, where + ".R");
  require_finite(t, where + ".t");
  PinholeView view;
  view.camera.rotation = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(r.data());
  view.camera.translation = Eigen::Map<const Eigen::Vector3d>(t.data());
  view.camera.fx = camera_number(camera, "fx", where);
  view.camera.fy = camera_number(camera, "fy", where);
  view.camera.cx = camera_number(camera, "cx", where);
  view.camera.cy = camera_number(camera, "cy", where);
  view.camera.skew = camera_number(camera, "skew", where, false);
  for (const char* key : {"width", "height"}) {
    if (!camera.contains(key)) throw py::value_error(where + ": missing key '" + key + "'");
  }
  view.width = OptionValue<int>::from_python(camera["width"], where + ".width");
  view.height = OptionValue<int>::from_python(camera["height"], where + ".height");
  check_pinhole_view(view, where);
  return view;
}

}  // namespace tc::bindings
