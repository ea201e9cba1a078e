// _core.FrankModel: the stitched model's forward and Jacobian for Python
// (the fitter itself stays in C++; this serves tests, checks and tools).
#include <algorithm>
#include <initializer_list>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/bindings.h"
#include "bindings/numpy_input.h"
#include "model/frank_model.h"
#include "solver/closed_form_start.h"
#include "solver/frank_fit.h"
#include "solver/icp_fit.h"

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

template <typename T>
T get_or(const py::dict& d, const char* key, T fallback) {
  return d.contains(key) ? d[key].cast<T>() : fallback;
}

/// robust_loss_from_name, with the error naming the option (`what`.loss).
RobustLoss loss_of(const std::string& name, const char* what) {
  try {
    return robust_loss_from_name(name);
  } catch (const std::invalid_argument&) {
    throw py::value_error(std::string(what) + ".loss: expected none, huber or cauchy, got \"" + name + "\"");
  }
}

FrankKeypointSet keypoint_set(const py::dict& d, int num_points) {
  FrankKeypointSet s;
  s.name = d["name"].cast<std::string>();
  s.group = get_or<std::string>(d, "group", "body");
  const std::string where = "keypoints[" + s.name + "]";
  const Int32Array indptr = to_int32(d["indptr"], where + ".indptr");
  const Int32Array ids = to_int32(d["ids"], where + ".ids");
  const Float64Array w = to_float64(d["weights"], where + ".weights");
  const Float64Array targets = to_float64(d["targets"], where + ".targets");
  const Float64Array conf = to_float64(d["confidences"], where + ".confidences");
  const py::ssize_t k = indptr.size() - 1;
  require_shape(targets, {k, 3}, where + ".targets");
  require_shape(conf, {k}, where + ".confidences");
  if (ids.size() != w.size()) throw py::value_error(where + ".weights: one weight per id");
  s.regressor.row_begin.assign(indptr.data(), indptr.data() + indptr.size());
  s.regressor.point_ids.assign(ids.data(), ids.data() + ids.size());
  s.regressor.weights.assign(w.data(), w.data() + w.size());
  try {
    s.regressor.validate(num_points);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(where + ".regressor: " + e.what());
  }
  s.targets = Eigen::Map<const KeypointErrorFunction::Targets>(targets.data(), k, 3);
  s.confidences = Eigen::Map<const Eigen::VectorXd>(conf.data(), k);
  if (d.contains("torso")) s.torso = d["torso"].cast<std::vector<int>>();
  return s;
}

/// Every scalar fit option, by the name Python gives it, once: fit_options() reads them,
/// fit_option_defaults() reports them (`O` is FrankFitOptions or const FrankFitOptions).
template <typename O, typename F>
void for_each_scalar_fit_option(O& o, F&& f) {
  f("body_sigma_m", o.body_sigma_m);
  f("hand_sigma_m", o.hand_sigma_m);
  f("face_sigma_m", o.face_sigma_m);
  f("loss_scale_sigmas", o.loss_scale_sigmas);
  f("seam_sigma_m", o.seam_sigma_m);
  f("seam_pair_step", o.seam_pair_step);
  f("final_dense_schur", o.final_dense_schur);
  f("body_pose_sigma_rad", o.body_pose_sigma_rad);
  f("body_pose_range_fraction", o.body_pose_range_fraction);
  f("hand_pose_sigma_rad", o.hand_pose_sigma_rad);
  f("face_pose_sigma_rad", o.face_pose_sigma_rad);
  f("limit_sigma_rad", o.limit_sigma_rad);
  f("identity_sigma", o.identity_sigma);
  f("expression_sigma", o.expression_sigma);
  f("expression_bound_weight", o.expression_bound_weight);
  f("rigid_iterations", o.rigid_iterations);
  f("body_iterations", o.body_iterations);
  f("parts_iterations", o.parts_iterations);
  f("pose_iterations", o.pose_iterations);
  f("all_iterations", o.all_iterations);
  f("function_tolerance", o.function_tolerance);
  f("body_function_tolerance", o.body_function_tolerance);
  f("min_cost_change", o.min_cost_change);
  f("warm_start", o.warm_start);
  f("warm_start_hold_identity", o.warm_start_hold_identity);
  f("warm_trust_region_radius", o.warm_trust_region_radius);
  f("warm_function_tolerance", o.warm_function_tolerance);
  f("warm_loss_widen_to_median", o.warm_loss_widen_to_median);
  f("warm_widened_iterations", o.warm_widened_iterations);
  f("warm_finish_tolerance", o.warm_finish_tolerance);
  f("temporal_pose_sigma_rad", o.temporal_pose_sigma_rad);
  f("temporal_expression_sigma", o.temporal_expression_sigma);
  f("closed_form_start", o.closed_form_start);
  f("num_threads", o.num_threads);
  f("trust_region_radius", o.trust_region_radius);
  f("fix_hand_sides", o.fix_hand_sides);
  f("face_identity_components", o.face_identity_components);
  f("finger_coupling_sigma_rad", o.finger_coupling_sigma_rad);
  f("finger_coupling_ratio", o.finger_coupling_ratio);
  f("hand_rest_curl", o.hand_rest_curl);
  f("hand_hinge_range_fraction", o.hand_hinge_range_fraction);
  f("log_progress", o.log_progress);
  f("nonmonotonic_steps", o.nonmonotonic_steps);
  f("split_keypoint_terms", o.split_keypoint_terms);
}

/// The same for the ICP options (some live in nested structs).
template <typename O, typename F>
void for_each_scalar_icp_option(O& o, F&& f) {
  f("searches", o.searches);
  f("lm_iterations", o.lm_iterations);
  f("start_distance_m", o.start_distance_m);
  f("end_distance_m", o.end_distance_m);
  f("max_normal_angle_deg", o.max_normal_angle_deg);
  f("reject_boundary", o.reject_boundary);
  f("max_model_points", o.max_model_points);
  f("reverse_points", o.reverse_points);
  f("reverse_voxel_m", o.reverse_voxel_m);
  f("sigma_m", o.sigma_m);
  f("loss_scale_sigmas", o.loss_scale_sigmas);
  f("body_only", o.body_only);
  f("hold_hands", o.hold_hands);
  f("stop_parameter_change", o.stop_parameter_change);
  f("normal_neighbours", o.normals.neighbours);
  f("boundary_ratio", o.normals.boundary_ratio);
  f("crop_margin_m", o.preparation.crop_margin_m);
  f("plane_distance_m", o.preparation.plane_distance_m);
  f("max_cloud_points", o.preparation.max_points);
}

/// Reads the scalar options of `o` (`for_each(o, f)` names them) and its loss from `d`, refusing
/// keys that are neither those nor one of `others` (which the caller reads).
template <typename O, typename ForEach>
void read_scalar_options(const py::dict& d, O& o, ForEach for_each, std::initializer_list<const char*> others,
                         const char* what) {
  std::vector<std::string> known(others.begin(), others.end());
  known.emplace_back("loss");
  for_each(o, [&](const char* name, const auto&) { known.emplace_back(name); });
  for (auto item : d) {
    const std::string k = item.first.cast<std::string>();
    if (std::find(known.begin(), known.end(), k) == known.end()) {
      throw py::value_error(std::string(what) + ": unknown option \"" + k + "\"");
    }
  }
  for_each(o, [&](const char* name, auto& value) { value = get_or(d, name, value); });
  if (d.contains("loss")) o.loss = loss_of(d["loss"].cast<std::string>(), what);
}

/// The C++ defaults of `O`'s scalar options and loss, by the names read_scalar_options() reads.
template <typename O, typename ForEach>
py::dict scalar_option_defaults(ForEach for_each) {
  const O o;
  py::dict d;
  for_each(o, [&](const char* name, const auto& value) { d[name] = value; });
  d["loss"] = robust_loss_name(o.loss);
  return d;
}

FrankFitOptions fit_options(const py::dict& d) {
  FrankFitOptions o;
  read_scalar_options(d, o, [](auto& opts, auto&& f) { for_each_scalar_fit_option(opts, f); },
                      {"linear_solver", "limits"}, "options");
  if (d.contains("linear_solver")) {
    const std::string ls = d["linear_solver"].cast<std::string>();
    if (ls == "dense") o.linear_solver = ceres::DENSE_NORMAL_CHOLESKY;
    else if (ls == "sparse") o.linear_solver = ceres::SPARSE_NORMAL_CHOLESKY;
    else if (ls == "dense_schur") o.linear_solver = ceres::DENSE_SCHUR;
    else throw py::value_error("options.linear_solver: expected dense, sparse or dense_schur, got \"" + ls + "\"");
  }
  if (d.contains("limits")) {
    for (auto item : d["limits"].cast<py::list>()) {
      const py::tuple t = item.cast<py::tuple>();
      const std::string block = t[0].cast<std::string>();
      const Float64Array frames = to_float64(t[1], "limits[" + block + "].frames");
      const Float64Array lo = to_float64(t[2], "limits[" + block + "].lower");
      const Float64Array hi = to_float64(t[3], "limits[" + block + "].upper");
      const py::ssize_t n = lo.shape(0);
      require_shape(frames, {n, 3, 3}, "limits[" + block + "].frames");
      require_shape(lo, {n, 3}, "limits[" + block + "].lower");
      require_shape(hi, {n, 3}, "limits[" + block + "].upper");
      std::vector<JointLimit> limits(n);
      for (py::ssize_t j = 0; j < n; ++j) {
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) limits[j].frame(r, c) = frames.data()[9 * j + 3 * r + c];
          limits[j].lower[r] = lo.data()[3 * j + r];
          limits[j].upper[r] = hi.data()[3 * j + r];
        }
      }
      o.limits.emplace_back(block, std::move(limits));
    }
  }
  return o;
}

/// The C++ defaults of every scalar fit option, by the names fit_options() reads: the Python
/// FitOptions must agree with them (tested), so that the C++ binary and the Python API fit alike.
py::dict fit_option_defaults() {
  py::dict d = scalar_option_defaults<FrankFitOptions>([](auto& o, auto&& f) { for_each_scalar_fit_option(o, f); });
  switch (FrankFitOptions{}.linear_solver) {
    case ceres::DENSE_NORMAL_CHOLESKY: d["linear_solver"] = "dense"; break;
    case ceres::SPARSE_NORMAL_CHOLESKY: d["linear_solver"] = "sparse"; break;
    case ceres::DENSE_SCHUR: d["linear_solver"] = "dense_schur"; break;
    default: throw std::logic_error("fit_option_defaults: a default linear solver that options.linear_solver cannot name");
  }
  return d;
}

/// The C++ defaults of the ICP options, by the names icp_options() reads (tested against the
/// Python IcpOptions, as fit_option_defaults()).
py::dict icp_option_defaults() {
  py::dict d = scalar_option_defaults<IcpOptions>([](auto& o, auto&& f) { for_each_scalar_icp_option(o, f); });
  const IcpOptions o;
  d["part_weights"] = std::vector<double>(o.part_weights.begin(), o.part_weights.end());
  return d;
}

IcpOptions icp_options(const py::dict& d) {
  IcpOptions o;
  read_scalar_options(d, o, [](auto& opts, auto&& f) { for_each_scalar_icp_option(opts, f); }, {"part_weights"},
                      "icp options");
  if (d.contains("part_weights")) {
    const auto w = d["part_weights"].cast<std::vector<double>>();
    if (w.size() != o.part_weights.size()) throw py::value_error("icp options: part_weights: expected 4 (body, face, left hand, right hand)");
    for (std::size_t i = 0; i < w.size(); ++i) o.part_weights[i] = w[i];
  }
  return o;
}

PointCloud point_cloud(const py::dict& d) {
  PointCloud c;
  const Float64Array pts = to_float64(d["points"], "cloud.points");
  if (pts.ndim() != 2 || pts.shape(1) != 3) throw py::value_error("cloud.points: expected (N, 3), got " + shape_text(pts));
  const py::ssize_t n = pts.shape(0);
  c.points = Eigen::Map<const RowMatrixX3d>(pts.data(), n, 3);
  if (d.contains("normals") && !d["normals"].is_none()) {
    const Float64Array nr = to_float64(d["normals"], "cloud.normals");
    require_shape(nr, {n, 3}, "cloud.normals");
    c.normals = Eigen::Map<const RowMatrixX3d>(nr.data(), n, 3);
  }
  if (d.contains("sensor_centres") && !d["sensor_centres"].is_none()) {
    const Float64Array sc = to_float64(d["sensor_centres"], "cloud.sensor_centres");
    if (sc.ndim() != 2 || sc.shape(1) != 3) throw py::value_error("cloud.sensor_centres: expected (S, 3), got " + shape_text(sc));
    for (py::ssize_t i = 0; i < sc.shape(0); ++i) c.sensor_centres.emplace_back(sc.data()[3 * i], sc.data()[3 * i + 1], sc.data()[3 * i + 2]);
  }
  if (d.contains("sensor_index") && !d["sensor_index"].is_none()) {
    const Int32Array si = to_int32(d["sensor_index"], "cloud.sensor_index");
    require_shape(si, {n}, "cloud.sensor_index");
    c.sensor_of_point.assign(si.data(), si.data() + n);
  }
  try {
    c.check();
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
  return c;
}

py::dict icp_report_dict(const IcpReport& r) {
  py::dict d;
  d["applied"] = r.applied;
  d["skipped_reason"] = r.skipped_reason;
  d["warnings"] = r.warnings;
  d["points_in"] = r.points_in;
  d["points_used"] = r.points_used;
  d["kd_tree_seconds"] = r.kd_tree_seconds;
  d["normals_computed"] = r.normals_computed;
  d["query_seconds"] = r.query_seconds;
  d["solve_seconds"] = r.solve_seconds;
  py::list searches;
  for (const IcpSearchReport& s : r.searches) {
    py::dict e;
    e["threshold_m"] = s.threshold_m;
    e["candidates"] = s.candidates;
    e["pairs"] = s.pairs;
    e["reverse_pairs"] = s.reverse_pairs;
    e["mean_distance_m"] = s.mean_distance_m;
    e["iterations"] = s.iterations;
    searches.append(e);
  }
  d["searches"] = searches;
  return d;
}

py::dict result_dict(const FrameResult& r) {
  py::dict out;
  out["params"] = py::array_t<double>(r.params.size(), r.params.data());
  py::dict costs, dists, missing;
  for (const auto& kv : r.term_costs) costs[py::str(kv.first)] = kv.second;
  for (const auto& kv : r.keypoint_distances) {
    dists[py::str(kv.first)] = py::array_t<double>(kv.second.size(), kv.second.data());
  }
  for (const auto& kv : r.missing_keypoints) missing[py::str(kv.first)] = kv.second;
  out["term_costs"] = costs;
  out["keypoint_distances"] = dists;
  py::dict positions;
  for (const auto& kv : r.keypoint_positions) {
    py::array_t<double> a({py::ssize_t(kv.second.rows()), py::ssize_t{3}});
    std::copy(kv.second.data(), kv.second.data() + kv.second.size(), a.mutable_data());  // row-major both
    positions[py::str(kv.first)] = a;
  }
  out["keypoint_positions"] = positions;
  out["missing_keypoints"] = missing;
  out["input_changes"] = r.input_changes;
  py::list stages;
  for (const StageReport& s : r.stages) {
    py::dict d;
    d["name"] = s.name;
    d["iterations"] = s.iterations;
    d["initial_cost"] = s.initial_cost;
    d["final_cost"] = s.final_cost;
    d["seconds"] = s.seconds;
    d["residual_seconds"] = s.residual_seconds;
    d["jacobian_seconds"] = s.jacobian_seconds;
    d["linear_solver_seconds"] = s.linear_solver_seconds;
    d["residual_blocks"] = s.residual_blocks;
    d["parameter_blocks"] = s.parameter_blocks;
    d["termination"] = s.termination;
    d["skipped"] = s.skipped;
    py::dict widened;
    for (const auto& w : s.loss_scale_multipliers) widened[py::str(w.first)] = w.second;
    d["loss_scale_multipliers"] = widened;
    stages.append(d);
  }
  out["stages"] = stages;
  out["seconds"] = r.total_seconds;
  out["rigid_init_applied"] = r.rigid_init_applied;
  return out;
}

}  // namespace

void bind_frank_model(py::module_& m) {
  py::register_exception<FitError>(m, "FitError", PyExc_ValueError);
  py::class_<FrankModel, std::shared_ptr<FrankModel>>(m, "FrankModel", "The stitched body + face + hands model (C++).")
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
         "As forward(), and d positions / d params, (n, 3, P).")
      .def("fit", [](std::shared_ptr<FrankModel> self, py::list sets, py::handle initial, py::dict options,
                     py::object cloud, py::dict icp) {
        std::vector<FrankKeypointSet> ks;
        for (auto item : sets) ks.push_back(keypoint_set(item.cast<py::dict>(), self->num_points()));
        const Float64Array init = param_vector(*self, initial);
        const Eigen::VectorXd x0 = Eigen::Map<const Eigen::VectorXd>(init.data(), init.size());
        const FrankFitOptions o = fit_options(options);
        const bool with_cloud = !cloud.is_none();
        PointCloud pc;
        IcpOptions io;
        if (with_cloud) {
          pc = point_cloud(cloud.cast<py::dict>());
          io = icp_options(icp);
        }
        FrameResult r;
        IcpReport report;
        {
          py::gil_scoped_release release;
          r = with_cloud ? fit_frank_icp(self, ks, x0, o, pc, io, &report) : fit_frank(self, ks, x0, o);
        }
        py::dict out = result_dict(r);
        if (with_cloud) out["icp"] = icp_report_dict(report);
        return out;
      }, py::arg("keypoint_sets"), py::arg("initial"), py::arg("options") = py::dict(),
         py::arg("cloud") = py::none(), py::arg("icp") = py::dict(),
         "Fit one frame (see totalcapture.fit_frame); with `cloud` ({points, normals?, sensor_centres?, "
         "sensor_index?}) the keypoint fit is followed by ICP. Raises FitError when the body cannot be placed.")
      .def("closed_form_start", [](std::shared_ptr<FrankModel> self, py::list sets) -> py::object {
        std::vector<FrankKeypointSet> ks;
        for (auto item : sets) ks.push_back(keypoint_set(item.cast<py::dict>(), self->num_points()));
        Eigen::VectorXd x = Eigen::VectorXd::Zero(self->num_params());
        if (!closed_form_start(*self, ks, &x)) return py::none();
        return py::array_t<double>(x.size(), x.data());
      }, py::arg("keypoint_sets"),
         "The cold fit's starting parameters from the keypoints (solver/closed_form_start.h), or None "
         "when the torso is not seen.")
      .def_static("fit_option_defaults", &fit_option_defaults,
                  "The C++ defaults of the scalar fit options (FrankFitOptions), by option name.")
      .def_static("icp_option_defaults", &icp_option_defaults, "The C++ defaults of the ICP options, by option name.");
}

}  // namespace tc::bindings
