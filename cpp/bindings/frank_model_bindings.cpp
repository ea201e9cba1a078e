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

RobustLoss loss_of(const std::string& name) {
  if (name == "none") return RobustLoss::kNone;
  if (name == "huber") return RobustLoss::kHuber;
  if (name == "cauchy") return RobustLoss::kCauchy;
  throw py::value_error("options.loss: expected none, huber or cauchy, got \"" + name + "\"");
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

FrankFitOptions fit_options(const py::dict& d) {
  FrankFitOptions o;
  static const char* known[] = {"body_sigma_m", "hand_sigma_m", "face_sigma_m", "loss", "loss_scale_sigmas",
                                "seam_sigma_m", "body_pose_sigma_rad", "body_pose_range_fraction", "hand_pose_sigma_rad",
                                "face_pose_sigma_rad", "limit_sigma_rad", "identity_sigma", "expression_sigma",
                                "expression_bound_weight", "rigid_iterations", "body_iterations", "parts_iterations", "pose_iterations",
                                "all_iterations", "function_tolerance", "warm_start", "num_threads", "limits",
                                "linear_solver", "trust_region_radius", "face_identity_components", "finger_coupling_sigma_rad",
                                "finger_coupling_ratio", "log_progress", "body_function_tolerance", "closed_form_start",
                                "warm_start_hold_identity", "warm_trust_region_radius", "warm_function_tolerance",
                                "nonmonotonic_steps", "split_keypoint_terms", "min_cost_change", "hand_rest_curl", "hand_hinge_range_fraction"};
  for (auto item : d) {
    const std::string k = item.first.cast<std::string>();
    bool ok = false;
    for (const char* n : known) ok = ok || k == n;
    if (!ok) throw py::value_error("options: unknown option \"" + k + "\"");
  }
  o.body_sigma_m = get_or(d, "body_sigma_m", o.body_sigma_m);
  o.hand_sigma_m = get_or(d, "hand_sigma_m", o.hand_sigma_m);
  o.face_sigma_m = get_or(d, "face_sigma_m", o.face_sigma_m);
  if (d.contains("loss")) o.loss = loss_of(d["loss"].cast<std::string>());
  o.loss_scale_sigmas = get_or(d, "loss_scale_sigmas", o.loss_scale_sigmas);
  o.seam_sigma_m = get_or(d, "seam_sigma_m", o.seam_sigma_m);
  o.body_pose_sigma_rad = get_or(d, "body_pose_sigma_rad", o.body_pose_sigma_rad);
  o.body_pose_range_fraction = get_or(d, "body_pose_range_fraction", o.body_pose_range_fraction);
  o.hand_pose_sigma_rad = get_or(d, "hand_pose_sigma_rad", o.hand_pose_sigma_rad);
  o.face_pose_sigma_rad = get_or(d, "face_pose_sigma_rad", o.face_pose_sigma_rad);
  o.limit_sigma_rad = get_or(d, "limit_sigma_rad", o.limit_sigma_rad);
  o.identity_sigma = get_or(d, "identity_sigma", o.identity_sigma);
  o.expression_sigma = get_or(d, "expression_sigma", o.expression_sigma);
  o.expression_bound_weight = get_or(d, "expression_bound_weight", o.expression_bound_weight);
  o.rigid_iterations = get_or(d, "rigid_iterations", o.rigid_iterations);
  o.body_iterations = get_or(d, "body_iterations", o.body_iterations);
  o.all_iterations = get_or(d, "all_iterations", o.all_iterations);
  o.parts_iterations = get_or(d, "parts_iterations", o.parts_iterations);
  o.pose_iterations = get_or(d, "pose_iterations", o.pose_iterations);
  o.function_tolerance = get_or(d, "function_tolerance", o.function_tolerance);
  o.warm_start = get_or(d, "warm_start", o.warm_start);
  o.closed_form_start = get_or(d, "closed_form_start", o.closed_form_start);
  o.num_threads = get_or(d, "num_threads", o.num_threads);
  o.face_identity_components = get_or(d, "face_identity_components", o.face_identity_components);
  o.finger_coupling_sigma_rad = get_or(d, "finger_coupling_sigma_rad", o.finger_coupling_sigma_rad);
  o.finger_coupling_ratio = get_or(d, "finger_coupling_ratio", o.finger_coupling_ratio);
  o.log_progress = get_or(d, "log_progress", o.log_progress);
  o.nonmonotonic_steps = get_or(d, "nonmonotonic_steps", o.nonmonotonic_steps);
  o.split_keypoint_terms = get_or(d, "split_keypoint_terms", o.split_keypoint_terms);
  o.min_cost_change = get_or(d, "min_cost_change", o.min_cost_change);
  o.hand_rest_curl = get_or(d, "hand_rest_curl", o.hand_rest_curl);
  o.hand_hinge_range_fraction = get_or(d, "hand_hinge_range_fraction", o.hand_hinge_range_fraction);
  o.body_function_tolerance = get_or(d, "body_function_tolerance", o.body_function_tolerance);
  o.trust_region_radius = get_or(d, "trust_region_radius", o.trust_region_radius);
  o.warm_start_hold_identity = get_or(d, "warm_start_hold_identity", o.warm_start_hold_identity);
  o.warm_trust_region_radius = get_or(d, "warm_trust_region_radius", o.warm_trust_region_radius);
  o.warm_function_tolerance = get_or(d, "warm_function_tolerance", o.warm_function_tolerance);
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
  const FrankFitOptions o;
  py::dict d;
  d["body_sigma_m"] = o.body_sigma_m;
  d["hand_sigma_m"] = o.hand_sigma_m;
  d["face_sigma_m"] = o.face_sigma_m;
  d["loss"] = robust_loss_name(o.loss);
  d["loss_scale_sigmas"] = o.loss_scale_sigmas;
  d["seam_sigma_m"] = o.seam_sigma_m;
  d["body_pose_sigma_rad"] = o.body_pose_sigma_rad;
  d["body_pose_range_fraction"] = o.body_pose_range_fraction;
  d["hand_pose_sigma_rad"] = o.hand_pose_sigma_rad;
  d["face_pose_sigma_rad"] = o.face_pose_sigma_rad;
  d["limit_sigma_rad"] = o.limit_sigma_rad;
  d["identity_sigma"] = o.identity_sigma;
  d["expression_sigma"] = o.expression_sigma;
  d["expression_bound_weight"] = o.expression_bound_weight;
  d["rigid_iterations"] = o.rigid_iterations;
  d["body_iterations"] = o.body_iterations;
  d["parts_iterations"] = o.parts_iterations;
  d["pose_iterations"] = o.pose_iterations;
  d["all_iterations"] = o.all_iterations;
  d["function_tolerance"] = o.function_tolerance;
  d["body_function_tolerance"] = o.body_function_tolerance;
  d["min_cost_change"] = o.min_cost_change;
  d["warm_start"] = o.warm_start;
  d["warm_start_hold_identity"] = o.warm_start_hold_identity;
  d["warm_trust_region_radius"] = o.warm_trust_region_radius;
  d["warm_function_tolerance"] = o.warm_function_tolerance;
  d["closed_form_start"] = o.closed_form_start;
  d["num_threads"] = o.num_threads;
  switch (o.linear_solver) {
    case ceres::DENSE_NORMAL_CHOLESKY: d["linear_solver"] = "dense"; break;
    case ceres::SPARSE_NORMAL_CHOLESKY: d["linear_solver"] = "sparse"; break;
    case ceres::DENSE_SCHUR: d["linear_solver"] = "dense_schur"; break;
    default: throw std::logic_error("fit_option_defaults: a default linear solver that options.linear_solver cannot name");
  }
  d["trust_region_radius"] = o.trust_region_radius;
  d["face_identity_components"] = o.face_identity_components;
  d["finger_coupling_sigma_rad"] = o.finger_coupling_sigma_rad;
  d["finger_coupling_ratio"] = o.finger_coupling_ratio;
  d["hand_rest_curl"] = o.hand_rest_curl;
  d["hand_hinge_range_fraction"] = o.hand_hinge_range_fraction;
  d["log_progress"] = o.log_progress;
  d["nonmonotonic_steps"] = o.nonmonotonic_steps;
  d["split_keypoint_terms"] = o.split_keypoint_terms;
  return d;
}

/// The C++ defaults of the ICP options, by the names icp_options() reads (tested against the
/// Python IcpOptions, as fit_option_defaults()).
py::dict icp_option_defaults() {
  const IcpOptions o;
  py::dict d;
  d["searches"] = o.searches;
  d["lm_iterations"] = o.lm_iterations;
  d["start_distance_m"] = o.start_distance_m;
  d["end_distance_m"] = o.end_distance_m;
  d["max_normal_angle_deg"] = o.max_normal_angle_deg;
  d["reject_boundary"] = o.reject_boundary;
  d["max_model_points"] = o.max_model_points;
  d["reverse_points"] = o.reverse_points;
  d["reverse_voxel_m"] = o.reverse_voxel_m;
  d["sigma_m"] = o.sigma_m;
  d["loss"] = robust_loss_name(o.loss);
  d["loss_scale_sigmas"] = o.loss_scale_sigmas;
  d["body_only"] = o.body_only;
  d["hold_hands"] = o.hold_hands;
  d["part_weights"] = std::vector<double>(o.part_weights.begin(), o.part_weights.end());
  d["stop_parameter_change"] = o.stop_parameter_change;
  d["normal_neighbours"] = o.normals.neighbours;
  d["boundary_ratio"] = o.normals.boundary_ratio;
  d["crop_margin_m"] = o.preparation.crop_margin_m;
  d["plane_distance_m"] = o.preparation.plane_distance_m;
  d["max_cloud_points"] = o.preparation.max_points;
  return d;
}

IcpOptions icp_options(const py::dict& d) {
  IcpOptions o;
  static const char* known[] = {"searches", "lm_iterations", "start_distance_m", "end_distance_m",
                                "max_normal_angle_deg", "reject_boundary", "max_model_points", "sigma_m", "loss",
                                "loss_scale_sigmas", "part_weights", "stop_parameter_change", "normal_neighbours",
                                "boundary_ratio", "body_only", "crop_margin_m", "max_cloud_points", "reverse_points", "hold_hands",
                                "reverse_voxel_m", "plane_distance_m"};
  for (auto item : d) {
    const std::string k = item.first.cast<std::string>();
    bool ok = false;
    for (const char* n : known) ok = ok || k == n;
    if (!ok) throw py::value_error("icp options: unknown option \"" + k + "\"");
  }
  o.searches = get_or(d, "searches", o.searches);
  o.lm_iterations = get_or(d, "lm_iterations", o.lm_iterations);
  o.start_distance_m = get_or(d, "start_distance_m", o.start_distance_m);
  o.end_distance_m = get_or(d, "end_distance_m", o.end_distance_m);
  o.max_normal_angle_deg = get_or(d, "max_normal_angle_deg", o.max_normal_angle_deg);
  o.reject_boundary = get_or(d, "reject_boundary", o.reject_boundary);
  o.max_model_points = get_or(d, "max_model_points", o.max_model_points);
  o.sigma_m = get_or(d, "sigma_m", o.sigma_m);
  o.loss_scale_sigmas = get_or(d, "loss_scale_sigmas", o.loss_scale_sigmas);
  o.stop_parameter_change = get_or(d, "stop_parameter_change", o.stop_parameter_change);
  o.body_only = get_or(d, "body_only", o.body_only);
  o.reverse_points = get_or(d, "reverse_points", o.reverse_points);
  o.hold_hands = get_or(d, "hold_hands", o.hold_hands);
  o.preparation.crop_margin_m = get_or(d, "crop_margin_m", o.preparation.crop_margin_m);
  o.preparation.plane_distance_m = get_or(d, "plane_distance_m", o.preparation.plane_distance_m);
  o.reverse_voxel_m = get_or(d, "reverse_voxel_m", o.reverse_voxel_m);
  o.preparation.max_points = get_or(d, "max_cloud_points", o.preparation.max_points);
  o.normals.neighbours = get_or(d, "normal_neighbours", o.normals.neighbours);
  o.normals.boundary_ratio = get_or(d, "boundary_ratio", o.normals.boundary_ratio);
  if (d.contains("loss")) o.loss = robust_loss_from_name(d["loss"].cast<std::string>());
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
  out["missing_keypoints"] = missing;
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
      .def_static("fit_option_defaults", &fit_option_defaults,
                  "The C++ defaults of the scalar fit options (FrankFitOptions), by option name.")
      .def_static("icp_option_defaults", &icp_option_defaults, "The C++ defaults of the ICP options, by option name.");
}

}  // namespace tc::bindings
