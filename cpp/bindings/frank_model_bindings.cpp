// _core.FrankModel: the stitched model's forward and Jacobian for Python
// (the fitter itself stays in C++; this serves tests, checks and tools).
#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/bindings.h"
#include "bindings/frank_conversions.h"
#include "bindings/numpy_input.h"
#include "model/frank_model.h"
#include "solver/closed_form_start.h"
#include "solver/frank_fit.h"
#include "solver/icp_fit.h"
#include "solver/keypoint_plausibility.h"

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
  require_indices(a, 0, model.num_points(), "point_ids");
  out.assign(a.data(), a.data() + a.size());
  return out;
}

// Keypoints are metres: anything beyond this is no position on Earth, and its squares overflow
// the solver's costs.
constexpr double kMaxCoordinate = 1e6;

const std::vector<std::string> kSetKeys = {"name", "group", "indptr", "ids", "weights", "targets", "confidences", "torso"};
const std::vector<std::string> kCloudKeys = {"points", "normals", "sensor_centres", "sensor_index"};

}  // namespace

Float64Array param_vector(const FitModel& model, py::handle params, const std::string& name) {
  Float64Array p = to_float64(params, name);
  require_shape(p, {model.num_params()}, name);
  require_finite(p, name);
  return p;
}

/// keypoint_sets[i] as the core's set, every field checked against the model: a convention the
/// model knows must have its number of keypoints and its group (the solver reads the convention's
/// joint table by keypoint index).
KeypointSet keypoint_set(const FitModel& model, py::handle item, const std::string& at, int num_points) {
  const py::dict d = to_dict(item, at);
  refuse_unknown_keys(d, kSetKeys, at);
  KeypointSet s;
  s.name = to_string(required_key(d, "name", at), at + ".name");
  s.group = d.contains("group") ? to_string(d["group"], at + ".group") : "body";
  if (s.group != "body" && s.group != "hands" && s.group != "face") {
    throw py::value_error(at + ".group: expected body, hands or face, got \"" + s.group + "\"");
  }
  const std::string where = "keypoints[" + s.name + "]";
  const Int32Array indptr = to_int32(required_key(d, "indptr", at), where + ".indptr");
  const Int32Array ids = to_int32(required_key(d, "ids", at), where + ".ids");
  const Float64Array w = to_float64(required_key(d, "weights", at), where + ".weights");
  const Float64Array targets = to_float64(required_key(d, "targets", at), where + ".targets");
  const Float64Array conf = to_float64(required_key(d, "confidences", at), where + ".confidences");
  require_shape(indptr, {-1}, where + ".indptr", "(K + 1,)");
  require_shape(ids, {-1}, where + ".ids", "(nnz,)");
  require_shape(w, {ids.size()}, where + ".weights");
  if (indptr.size() < 1) throw py::value_error(where + ".indptr: expected K + 1 >= 1 entries, got none");
  const py::ssize_t k = indptr.size() - 1;
  if (const FitModel::KeypointConvention* conv = model.convention(s.name)) {
    const py::ssize_t expected = static_cast<py::ssize_t>(conv->indptr.size()) - 1;
    if (k != expected) {
      throw py::value_error(where + ": the model's " + s.name + " has " + std::to_string(expected) + " keypoints, got " +
                            std::to_string(k) + " (indptr of " + std::to_string(indptr.size()) + " entries)");
    }
    if (conv->group != s.group) {
      throw py::value_error(at + ".group: " + s.name + " is a " + conv->group + " convention, got \"" + s.group + "\"");
    }
  }
  require_shape(targets, {k, 3}, where + ".targets");
  require_shape(conf, {k}, where + ".confidences");
  require_finite_or_nan(targets, where + ".targets", kMaxCoordinate);
  require_within(conf, 0.0, 1.0, true, where + ".confidences");
  require_finite(w, where + ".weights");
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
  if (d.contains("torso") && !d["torso"].is_none()) {
    const Int32Array torso = to_int32(d["torso"], where + ".torso");
    require_shape(torso, {-1}, where + ".torso", "(n,)");
    require_indices(torso, 0, k, where + ".torso");
    s.torso.assign(torso.data(), torso.data() + torso.size());
  }
  return s;
}

/// The keypoint sets of a frame, each checked, no convention twice.
std::vector<KeypointSet> keypoint_sets(const FitModel& model, py::handle sets, const std::string& where,
                                       int num_points) {
  std::vector<KeypointSet> out;
  if (num_points < 0) num_points = model.num_points();
  const py::sequence list = to_sequence(sets, where);
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string at = where + "[" + std::to_string(i) + "]";
    out.push_back(keypoint_set(model, list[i], at, num_points));
    for (std::size_t j = 0; j + 1 < out.size(); ++j) {
      if (out[j].name == out.back().name) {
        throw py::value_error(at + ".name: \"" + out.back().name + "\" is given twice (also " + where + "[" +
                              std::to_string(j) + "])");
      }
    }
  }
  return out;
}

PointCloud point_cloud(py::handle value) {
  const py::dict d = to_dict(value, "cloud");
  refuse_unknown_keys(d, kCloudKeys, "cloud");
  PointCloud c;
  const Float64Array pts = to_float64(required_key(d, "points", "cloud"), "cloud.points");
  require_shape(pts, {-1, 3}, "cloud.points", "(N, 3)");
  require_finite_or_nan(pts, "cloud.points", kMaxCoordinate);
  const py::ssize_t n = pts.shape(0);
  c.points = Eigen::Map<const RowMatrixX3d>(pts.data(), n, 3);
  if (d.contains("normals") && !d["normals"].is_none()) {
    const Float64Array nr = to_float64(d["normals"], "cloud.normals");
    require_shape(nr, {n, 3}, "cloud.normals");
    c.normals = Eigen::Map<const RowMatrixX3d>(nr.data(), n, 3);
  }
  if (d.contains("sensor_centres") && !d["sensor_centres"].is_none()) {
    const Float64Array sc = to_float64(d["sensor_centres"], "cloud.sensor_centres");
    require_shape(sc, {-1, 3}, "cloud.sensor_centres", "(S, 3)");
    require_finite_or_nan(sc, "cloud.sensor_centres", kMaxCoordinate);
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
  out["warnings"] = r.warnings;
  py::dict checks;
  for (const auto& kv : r.checks) checks[py::str(kv.first)] = kv.second;
  out["checks"] = checks;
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

void bind_frank_model(py::module_& m) {
  py::register_exception<FitError>(m, "FitError", PyExc_ValueError);
  py::class_<FrankModel, std::shared_ptr<FrankModel>>(m, "FrankModel", "The stitched body + face + hands model (C++).")
      .def_static("load", [](py::handle path) {
        const std::string file = to_path(path, "path");
        py::gil_scoped_release release;
        return load_frank_model(file);
      }, py::arg("path"), "Read a stitched .tcm file; raises ModelFileError naming file and field.")
      .def_property_readonly("num_params", &FrankModel::num_params)
      .def_property_readonly("num_points", &FrankModel::num_points)
      .def_property_readonly("num_unified", &FrankModel::num_unified)
      .def_property_readonly("num_sources", &FrankModel::num_sources)
      .def("source_offset", [](const FrankModel& s, py::handle part) {
        const int p = to_int(part, "part");
        if (p < 0 || p >= FrankModel::kNumParts) {
          throw py::value_error("part: expected 0..3 (body, face, left_hand, right_hand), got " + std::to_string(p));
        }
        return s.source_offset(p);
      }, py::arg("part"), "First stacked source id of part 0..3 (body, face, left_hand, right_hand).")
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
      .def("fit", [](std::shared_ptr<FrankModel> self, py::handle sets, py::handle initial, py::handle options_arg,
                     py::object cloud) {
        const std::vector<FrankKeypointSet> ks = keypoint_sets(*self, sets);
        const FrankFitOptions options = options_arg.is_none() ? FrankFitOptions()
                                        : to_instance<FrankFitOptions>(options_arg, "options", "FitOptions");
        try {
          check_fit_options(options);
        } catch (const std::invalid_argument& e) {
          throw py::value_error(e.what());
        }
        // A warm start may come from any parameters (the fit falls back to a cold start from
        // non-finite or implausible ones, with a warning); a cold start's must be finite.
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
          r = with_cloud ? fit_frank_icp(self, ks, x0, options, pc, &report) : fit_frank(self, ks, x0, options);
        }
        py::dict out = result_dict(r);
        if (with_cloud) out["icp"] = icp_report_dict(report);
        return out;
      }, py::arg("keypoint_sets"), py::arg("initial"), py::arg("options") = py::none(),
         py::arg("cloud") = py::none(),
         "Fit one frame (see totalcapture.fit_frame); with `cloud` ({points, normals?, sensor_centres?, "
         "sensor_index?}) the keypoint fit is followed by ICP (options.icp). Raises FitError when the body "
         "cannot be placed.")
      .def("keypoint_plausibility", [](std::shared_ptr<FrankModel> self, py::handle sets) {
        const std::vector<FrankKeypointSet> ks = keypoint_sets(*self, sets);
        py::dict out;
        for (const FrankKeypointSet& s : ks) {
          const SetPlausibility p = judge_set(*self, s);
          py::dict d;
          d["bones"] = p.bones;
          d["scale"] = p.scale;
          d["dispersion"] = p.dispersion;
          d["spread_scale"] = p.spread_scale;
          d["stray"] = p.stray;
          d["worst"] = p.worst;
          d["problem"] = set_problem(s.name, s.group, p);
          d["better_layout"] = p.better_layout;
          d["layout_judged"] = p.bones >= kMinLayoutBones;
          d["layout_warning"] = layout_warning(s.name, p);
          d["layout_problem"] = std::isfinite(p.dispersion) && p.dispersion > kMaxDispersion ? "keypoints[" + s.name + "]: " + layout_problem(s.name, p) : std::string();
          out[py::str(s.name)] = d;
        }
        return out;
      }, py::arg("keypoint_sets"),
         "What each set's points say about themselves (solver/keypoint_plausibility.h): seen bones, scale against "
         "the model (median observed / model bone length), dispersion (median |log ratio - log scale|), the "
         "spread's scale when there are too few bones, stray keypoints, the bones furthest off, the problem a "
         "fit would be refused for (empty: none), and what a dispersion beyond kMaxDispersion would say "
         "(judged over a capture's frames); NaN: not judged.")
      .def("closed_form_start", [](std::shared_ptr<FrankModel> self, py::handle sets) -> py::object {
        const std::vector<FrankKeypointSet> ks = keypoint_sets(*self, sets);
        Eigen::VectorXd x = Eigen::VectorXd::Zero(self->num_params());
        if (!closed_form_start(*self, ks, &x)) return py::none();
        return py::array_t<double>(x.size(), x.data());
      }, py::arg("keypoint_sets"),
         "The cold fit's starting parameters from the keypoints (solver/closed_form_start.h), or None "
         "when the torso is not seen.");
}

}  // namespace tc::bindings
