// _core.visible_vertices and _core.depth_buffer: the z-buffer and vertex visibility of
// cpp/render for Python (tests, pictures, benchmarks; the tracker calls them in C++).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <string>
#include <vector>

#include "bindings/bindings.h"
#include "bindings/numpy_input.h"
#include "bindings/option_class.h"
#include "render/depth_buffer.h"
#include "render/visibility.h"

namespace py = pybind11;

namespace tc::bindings {
namespace {

using ConstRows3d = Eigen::Map<const RowMatrixX3d>;
using ConstRows3i = Eigen::Map<const RowMatrixX3i>;

double camera_number(const py::dict& camera, const char* key, bool required = true) {
  if (!camera.contains(key)) {
    if (required) throw py::value_error(std::string("camera: missing key '") + key + "'");
    return 0.0;
  }
  return OptionValue<double>::from_python(camera[key], std::string("camera.") + key);
}

/// camera = {R (3, 3), t (3,), fx, fy, cx, cy, skew (optional, 0), width, height}.
PinholeView pinhole_view(const py::dict& camera) {
  static const std::vector<std::string> keys = {"R", "t", "fx", "fy", "cx", "cy", "skew", "width", "height"};
  for (auto item : camera) {
    const std::string key = py::str(item.first);
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
      throw py::value_error("camera: unknown key '" + key + "' (expected R, t, fx, fy, cx, cy, skew, width, height)");
    }
  }
  if (!camera.contains("R") || !camera.contains("t")) throw py::value_error("camera: needs R (3, 3) and t (3,)");
  const Float64Array r = to_float64(camera["R"], "camera.R"), t = to_float64(camera["t"], "camera.t");
  require_shape(r, {3, 3}, "camera.R");
  require_shape(t, {3}, "camera.t");
  require_finite(r, "camera.R");
  require_finite(t, "camera.t");
  PinholeView view;
  view.camera.rotation = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(r.data());
  view.camera.translation = Eigen::Map<const Eigen::Vector3d>(t.data());
  view.camera.fx = camera_number(camera, "fx");
  view.camera.fy = camera_number(camera, "fy");
  view.camera.cx = camera_number(camera, "cx");
  view.camera.cy = camera_number(camera, "cy");
  view.camera.skew = camera_number(camera, "skew", false);
  for (const char* key : {"width", "height"}) {
    if (!camera.contains(key)) throw py::value_error(std::string("camera: missing key '") + key + "'");
  }
  view.width = OptionValue<int>::from_python(camera["width"], "camera.width");
  view.height = OptionValue<int>::from_python(camera["height"], "camera.height");
  check_pinhole_view(view, "camera");
  return view;
}

Float64Array vertex_array(py::handle vertices) {
  Float64Array v = to_float64(vertices, "vertices");
  require_shape(v, {-1, 3}, "vertices", "(N, 3)");
  require_finite(v, "vertices");
  return v;
}

Int32Array face_array(py::handle faces) {
  Int32Array f = to_int32(faces, "faces");
  require_shape(f, {-1, 3}, "faces", "(F, 3)");
  return f;
}

#define TC_READ_OPTION(type, name, default_value, doc)                                     \
  if (kw.contains(#name)) {                                                                 \
    o.name = OptionValue<type>::from_python(kw[#name], #name);                              \
    ++used;                                                                                 \
  }

VisibilityOptions visibility_options(const py::kwargs& kw) {
  VisibilityOptions o;
  std::size_t used = 0;
  TC_VISIBILITY_RASTER_OPTIONS(TC_READ_OPTION)
  TC_VISIBILITY_TEST_OPTIONS(TC_READ_OPTION)
  TC_VISIBILITY_RIM_OPTIONS(TC_READ_OPTION)
  if (used != kw.size()) {
    for (auto item : kw) {
      const std::string key = py::str(item.first);
#define TC_IS_OPTION(type, name, default_value, doc) || key == #name
      const bool known = false TC_VISIBILITY_RASTER_OPTIONS(TC_IS_OPTION) TC_VISIBILITY_TEST_OPTIONS(TC_IS_OPTION)
          TC_VISIBILITY_RIM_OPTIONS(TC_IS_OPTION);
#undef TC_IS_OPTION
      if (!known) throw py::type_error("visible_vertices: unknown option '" + key + "'");
    }
  }
  check_visibility_options(o);
  return o;
}

#undef TC_READ_OPTION

py::dict visible_vertices_py(py::handle vertices, py::handle faces, const py::dict& camera, py::handle normals,
                             const py::kwargs& kw) {
  const Float64Array v = vertex_array(vertices);
  const Int32Array f = face_array(faces);
  const py::ssize_t n = v.shape(0);
  Float64Array given;
  if (!normals.is_none()) {
    given = to_float64(normals, "normals");
    require_shape(given, {n, 3}, "normals", "(N, 3), N as in vertices");
    require_finite(given, "normals");
  }
  const PinholeView view = pinhole_view(camera);
  const VisibilityOptions options = visibility_options(kw);
  VisibleVertices seen;
  {
    py::gil_scoped_release release;
    const ConstRows3d vm(v.data(), n, 3);
    const ConstRows3i fm(f.data(), f.shape(0), 3);
    const ConstRows3d nm(normals.is_none() ? nullptr : given.data(), normals.is_none() ? 0 : n, 3);
    seen = tc::visible_vertices(vm, fm, nm, view, options);
  }
  const py::ssize_t k = static_cast<py::ssize_t>(seen.ids.size());
  py::array_t<std::int32_t> ids(k);
  py::array_t<double> pixels({k, py::ssize_t{2}}), depths(k);
  py::array_t<std::uint8_t> sight(n);
  for (py::ssize_t i = 0; i < k; ++i) {
    ids.mutable_at(i) = seen.ids[i];
    pixels.mutable_at(i, 0) = seen.pixels[i][0];
    pixels.mutable_at(i, 1) = seen.pixels[i][1];
    depths.mutable_at(i) = seen.depths[i];
  }
  for (py::ssize_t i = 0; i < n; ++i) sight.mutable_at(i) = static_cast<std::uint8_t>(seen.sight[i]);
  py::dict out;
  out["ids"] = ids;
  out["pixels"] = pixels;
  out["depths"] = depths;
  out["sight"] = sight;
  return out;
}

py::dict depth_buffer_py(py::handle vertices, py::handle faces, const py::dict& camera, int downscale, double near_m) {
  const Float64Array v = vertex_array(vertices);
  const Int32Array f = face_array(faces);
  const PinholeView view = pinhole_view(camera);
  DepthBuffer buffer(view, downscale, near_m);
  {
    py::gil_scoped_release release;
    buffer.render(ConstRows3d(v.data(), v.shape(0), 3), ConstRows3i(f.data(), f.shape(0), 3));
  }
  const py::ssize_t h = buffer.height(), w = buffer.width();
  py::array_t<double> depth({h, w});
  py::array_t<std::int32_t> triangle({h, w});
  for (py::ssize_t y = 0; y < h; ++y) {
    for (py::ssize_t x = 0; x < w; ++x) {
      depth.mutable_at(y, x) = buffer.depth(static_cast<int>(x), static_cast<int>(y));
      triangle.mutable_at(y, x) = buffer.triangle(static_cast<int>(x), static_cast<int>(y));
    }
  }
  py::dict out;
  out["depth"] = depth;
  out["triangle"] = triangle;
  return out;
}

std::string options_doc() {
  std::string doc;
#define TC_OPTION_DOC(type, name, default_value, text) \
  doc += std::string("\n    ") + #name + " (" + #type + ", default " + #default_value + "): " + text;
  TC_VISIBILITY_RASTER_OPTIONS(TC_OPTION_DOC)
  TC_VISIBILITY_TEST_OPTIONS(TC_OPTION_DOC)
  TC_VISIBILITY_RIM_OPTIONS(TC_OPTION_DOC)
#undef TC_OPTION_DOC
  return doc;
}

}  // namespace

void bind_render(py::module_& m) {
  py::tuple sights(6);
  for (int s = 0; s < 6; ++s) sights[s] = vertex_sight_name(static_cast<VertexSight>(s));
  m.attr("VERTEX_SIGHTS") = sights;
  static const std::string doc =
      "visible_vertices(vertices, faces, *, camera, normals=None, **options) -> dict\n\n"
      "The vertices (N, 3) of the mesh with faces (F, 3) that the ideal pinhole `camera` sees: in\n"
      "front, inside the image, facing it, not hidden in its z-buffer, off the silhouette's rim and\n"
      "occlusion edges (cpp/render/visibility.h). camera = dict(R (3, 3), t (3,), fx, fy, cx, cy,\n"
      "skew=0, width, height), world -> camera x = R p + t, pixels of the full-resolution image.\n"
      "normals (N, 3): None computes them from the faces (counter-clockwise = outwards).\n"
      "Returns ids (K,) int32 ascending, pixels (K, 2) and depths (K,) of the seen vertices, and\n"
      "sight (N,) uint8, each vertex's verdict as an index into VERTEX_SIGHTS.\nOptions:" +
      options_doc();
  m.def("visible_vertices", &visible_vertices_py, py::arg("vertices"), py::arg("faces"), py::kw_only(),
        py::arg("camera"), py::arg("normals") = py::none(), doc.c_str());
  m.def("depth_buffer", &depth_buffer_py, py::arg("vertices"), py::arg("faces"), py::kw_only(), py::arg("camera"),
        py::arg("downscale") = 1, py::arg("near_m") = VisibilityOptions{}.near_m,
        "depth_buffer(vertices, faces, *, camera, downscale=1, near_m) -> dict(depth (H', W') metres, +inf where "
        "empty; triangle (H', W') int32 face id, -1 where empty), on the ceil(height / downscale) x "
        "ceil(width / downscale) grid (cpp/render/depth_buffer.h).");
}

}  // namespace tc::bindings
