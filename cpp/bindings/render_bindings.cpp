// _core.visible_vertices and _core.depth_buffer: the z-buffer and vertex visibility of
// cpp/render for Python (tests, pictures, benchmarks; the tracker calls them in C++).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <string>
#include <vector>

#include "bindings/bindings.h"
#include "bindings/camera_input.h"
#include "bindings/numpy_input.h"
#include "bindings/option_class.h"
#include "render/depth_buffer.h"
#include "render/visibility.h"

namespace py = pybind11;

namespace tc::bindings {
namespace {

using ConstRows3d = Eigen::Map<const RowMatrixX3d>;
using ConstRows3i = Eigen::Map<const RowMatrixX3i>;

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

VisibilityOptions visibility_options(py::handle options, const py::kwargs& kw) {
  VisibilityOptions o = options.is_none() ? VisibilityOptions{} : options.cast<VisibilityOptions>();
  OptionClass<VisibilityOptions>::apply(o, kw);
  check_visibility_options(o);
  return o;
}

py::dict visible_vertices_py(py::handle vertices, py::handle faces, py::handle camera, py::handle normals,
                             py::handle options, const py::kwargs& kw) {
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
  const VisibilityOptions chosen = visibility_options(options, kw);
  VisibleVertices seen;
  {
    py::gil_scoped_release release;
    const ConstRows3d vm(v.data(), n, 3);
    const ConstRows3i fm(f.data(), f.shape(0), 3);
    const ConstRows3d nm(normals.is_none() ? nullptr : given.data(), normals.is_none() ? 0 : n, 3);
    seen = tc::visible_vertices(vm, fm, nm, view, chosen);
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

py::dict depth_buffer_py(py::handle vertices, py::handle faces, py::handle camera, int downscale, double near_m) {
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

}  // namespace

void bind_render(py::module_& m) {
  py::tuple sights(6);
  for (int s = 0; s < 6; ++s) sights[s] = vertex_sight_name(static_cast<VertexSight>(s));
  m.attr("VERTEX_SIGHTS") = sights;
  static const std::string doc =
      "visible_vertices(vertices, faces, *, camera, normals=None, options=None, **option_values) -> dict\n\n"
      "The vertices (N, 3) of the mesh with faces (F, 3) that the ideal pinhole `camera` sees: in\n"
      "front, inside the image, facing it, not hidden in its z-buffer, off the silhouette's rim and\n"
      "occlusion edges (cpp/render/visibility.h). camera = dict(R (3, 3), t (3,), fx, fy, cx, cy,\n"
      "skew=0, width, height), world -> camera x = R p + t, pixels of the full-resolution image.\n"
      "normals (N, 3): None computes them from the faces (counter-clockwise = outwards).\n"
      "Returns ids (K,) int32 ascending, pixels (K, 2) and depths (K,) of the seen vertices, and\n"
      "sight (N,) uint8, each vertex's verdict as an index into VERTEX_SIGHTS. options: a VisibilityOptions\n"
      "(default VisibilityOptions()), any of its fields changed by keyword.";
  m.def("visible_vertices", &visible_vertices_py, py::arg("vertices"), py::arg("faces"), py::kw_only(),
        py::arg("camera"), py::arg("normals") = py::none(), py::arg("options") = py::none(), doc.c_str());
  m.def("depth_buffer", &depth_buffer_py, py::arg("vertices"), py::arg("faces"), py::kw_only(), py::arg("camera"),
        py::arg("downscale") = 1, py::arg("near_m") = VisibilityOptions{}.near_m,
        "depth_buffer(vertices, faces, *, camera, downscale=1, near_m) -> dict(depth (H', W') metres, +inf where "
        "empty; triangle (H', W') int32 face id, -1 where empty), on the ceil(height / downscale) x "
        "ceil(width / downscale) grid (cpp/render/depth_buffer.h).");
}

}  // namespace tc::bindings
