// _core.AdamModel: the learned model's forward and Jacobian, and its per-frame fit (keypoints,
// then ICP with a cloud), for Python.
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/bindings.h"
#include "bindings/frank_conversions.h"
#include "bindings/numpy_input.h"
#include "model/adam_model.h"
#include "solver/adam_fit.h"
#include "solver/closed_form_start.h"

namespace py = pybind11;

namespace tc::bindings {
namespace {

std::vector<std::int32_t> point_list(const AdamModel& model, py::object ids) {
  std::vector<std::int32_t> out;
  if (ids.is_none()) {  // the mesh (keypoint points by id only)
    out.resize(model.num_mesh_vertices());
    for (int i = 0; i < model.num_mesh_vertices(); ++i) out[i] = i;
    return out;
  }
  const Int32Array a = to_int32(ids, "point_ids");
  if (a.ndim() != 1) throw py::value_error("point_ids: expected a 1-D array, got " + shape_text(a));
  require_indices(a, 0, model.num_points(), "point_ids");
  out.assign(a.data(), a.data() + a.size());
  return out;
}

Float64Array adam_params(const AdamModel& model, py::handle params) { return param_vector(model, params); }

/// Adam's keypoint regressors take mesh vertices (its keypoint points are internal).
std::vector<KeypointSet> adam_keypoint_sets(const AdamModel& model, py::handle sets) {
  return keypoint_sets(model, sets, "keypoint_sets", model.num_mesh_vertices());
}

py::dict fit(const std::shared_ptr<AdamModel>& self, py::handle sets, py::handle initial, py::handle options_arg,
             py::object cloud) {
  const std::vector<KeypointSet> ks = adam_keypoint_sets(*self, sets);
  const FrankFitOptions options = options_arg.is_none() ? FrankFitOptions()
                                  : to_instance<FrankFitOptions>(options_arg, "options", "FitOptions");
  try {
    check_fit_options(options);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
  // As Frank's: a warm start may come from any parameters (non-finite or implausible ones fall
  // back to a cold start, with a warning); a cold start's must be finite.
  Float64Array init = to_float64(initial, "initial");
  require_shape(init, {self->num_params()}, "initial");
  if (!options.warm_start) require_finite(init, "initial");
  const Eigen::VectorXd x0 = Eigen::Map<const Eigen::VectorXd>(init.data(), init.size());
  const bool with_cloud = !cloud.is_none();
  PointCloud pc;
  if (with_cloud) pc = point_cloud(cloud);
  FrameResult r;
  IcpReport report;
  {
    py::gil_scoped_release release;
    r = with_cloud ? fit_adam_icp(self, ks, x0, options, pc, &report) : fit_adam(self, ks, x0, options);
  }
  py::dict out = result_dict(r);
  if (with_cloud) out["icp"] = icp_report_dict(report);
  return out;
}

}  // namespace

void bind_adam_model(py::module_& m) {
  py::class_<AdamModel, std::shared_ptr<AdamModel>>(m, "AdamModel", "The learned unified model Adam (C++).")
      .def_static("load", &load_adam_model, py::arg("path"), py::call_guard<py::gil_scoped_release>(),
                  "Read a learned .tcm file; raises ModelFileError naming file and field.")
      .def_property_readonly("num_params", &AdamModel::num_params)
      .def_property_readonly("num_points", &AdamModel::num_points)
      .def_property_readonly("blocks", [](const AdamModel& s) {
        py::list out;
        for (const ParameterBlock& b : s.blocks()) out.append(py::make_tuple(b.name, b.offset, b.size));
        return out;
      })
      .def("forward", [](const AdamModel& s, py::handle params, py::object point_ids) {
        const Float64Array p = adam_params(s, params);
        const std::vector<std::int32_t> ids = point_list(s, point_ids);
        py::array_t<double> out({py::ssize_t(ids.size()), py::ssize_t{3}});
        double* o = out.mutable_data();
        const double* pp = p.data();
        {
          py::gil_scoped_release release;
          s.evaluate(pp, ids, o, nullptr);
        }
        return out;
      }, py::arg("params"), py::arg("point_ids") = py::none(), "Positions (n, 3) of mesh vertices (all by default) or of keypoint points (ids from N on).")
      .def("forward_with_jacobian", [](const AdamModel& s, py::handle params, py::object point_ids) {
        const Float64Array p = adam_params(s, params);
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
      }, py::arg("params"), py::arg("point_ids") = py::none(), "As forward(), and d positions / d params, (n, 3, P).")
      .def("fit", &fit, py::arg("keypoint_sets"), py::arg("initial"), py::arg("options") = py::none(),
           py::arg("cloud") = py::none(),
           "Fit one frame (see totalcapture.fit_frame); with `cloud` the keypoint fit is followed by ICP "
           "(options.icp). Raises FitError when the body cannot be placed.")
      .def("closed_form_start", [](std::shared_ptr<AdamModel> self, py::list sets) -> py::object {
        const std::vector<KeypointSet> ks = adam_keypoint_sets(*self, sets);
        Eigen::VectorXd x = Eigen::VectorXd::Zero(self->num_params());
        if (!closed_form_start(*self, ks, &x)) return py::none();
        return py::array_t<double>(x.size(), x.data());
      }, py::arg("keypoint_sets"), "The cold fit's starting parameters from the keypoints, or None.");
}

}  // namespace tc::bindings
