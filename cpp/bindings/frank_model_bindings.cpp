// _core.FrankModel: the stitched model's forward and Jacobian for Python
// (the fitter itself stays in C++; this serves tests, checks and tools).
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/bindings.h"
#include "bindings/numpy_input.h"
#include "model/frank_model.h"

namespace py = pybind11;

namespace tc::bindings {
namespace {

std::vector<std::int32_t> point_list(const FrankModel& model, py::object ids) {
  std::vector<std::int32_t> out;
  if (ids.is_none()) {
    out.resize(model.num_unified());
    for (int i = 0; i < model.num_unified(); ++i) out[i] = i;
    return out;
  }
  const Int32Array a = to_int32(ids, "point_ids");
  if (a.ndim() != 1) throw py::value_error("point_ids: expected a 1-D array, got " + shape_text(a));
  out.assign(a.data(), a.data() + a.size());
  return out;
}

Float64Array param_vector(const FrankModel& model, py::handle params) {
  Float64Array p = to_float64(params, "params");
  require_shape(p, {model.num_params()}, "params");
  require_finite(p, "params");
  return p;
}

}  // namespace

void bind_frank_model(py::module_& m) {
  py::class_<FrankModel>(m, "FrankModel", "The stitched body + face + hands model (C++).")
      .def_static("load", &load_frank_model, py::arg("path"),
                  py::call_guard<py::gil_scoped_release>(),
                  "Read a stitched .tcm file; raises ModelFileError naming file and field.")
      .def_property_readonly("num_params", &FrankModel::num_params)
      .def_property_readonly("num_points", &FrankModel::num_points)
      .def_property_readonly("num_unified", &FrankModel::num_unified)
      .def_property_readonly("num_sources", &FrankModel::num_sources)
      .def("source_offset", &FrankModel::source_offset, py::arg("part"))
      .def_property_readonly("blocks", [](const FrankModel& s) {
        py::list out;
        for (const ParameterBlock& b : s.blocks()) out.append(py::make_tuple(b.name, b.offset, b.size));
        return out;
      })
      .def("forward", [](const FrankModel& s, py::handle params, py::object point_ids) {
        const Float64Array p = param_vector(s, params);
        const std::vector<std::int32_t> ids = point_list(s, point_ids);
        py::array_t<double> out({py::ssize_t(ids.size()), py::ssize_t{3}});
        double* o = out.mutable_data();
        const double* pp = p.data();
        {
          py::gil_scoped_release release;
          s.evaluate(pp, ids, o, nullptr);
        }
        return out;
      }, py::arg("params"), py::arg("point_ids") = py::none(),
         "Positions (n, 3) of unified vertices (all by default) or of points N_U + s (source s).")
      .def("forward_with_jacobian", [](const FrankModel& s, py::handle params, py::object point_ids) {
        const Float64Array p = param_vector(s, params);
        const std::vector<std::int32_t> ids = point_list(s, point_ids);
        const py::ssize_t n = static_cast<py::ssize_t>(ids.size());
        py::array_t<double> out({n, py::ssize_t{3}});
        py::array_t<double> jac({n, py::ssize_t{3}, py::ssize_t(s.num_params())});
        double* o = out.mutable_data();
        double* j = jac.mutable_data();
        const double* pp = p.data();
        {
          py::gil_scoped_release release;
          s.evaluate(pp, ids, o, j);
        }
        return py::make_tuple(out, jac);
      }, py::arg("params"), py::arg("point_ids") = py::none(),
         "As forward(), and d positions / d params, (n, 3, P).");
}

}  // namespace tc::bindings
