// _core.track_frame: one frame of a tracked sequence (solver/track_frame.h) for Python's tracker.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>
#include <vector>

#include "bindings/bindings.h"
#include "bindings/frank_conversions.h"
#include "bindings/numpy_input.h"
#include "solver/track_frame.h"

namespace tc::bindings {
namespace {

double number(const py::dict& d, const char* key, const std::string& where, double fallback) {
  if (!d.contains(key)) return fallback;
  const double v = d[key].cast<double>();
  if (!std::isfinite(v)) throw py::value_error(where + "." + key + ": must be finite");
  return v;
}

/// {R (3, 3), t (3,), fx, fy, cx, cy, skew?}.
PinholeCamera pinhole_camera(py::handle h, const std::string& where) {
  if (!py::isinstance<py::dict>(h)) throw py::type_error(where + ": expected a dict {R, t, fx, fy, cx, cy, skew}");
  const py::dict d = h.cast<py::dict>();
  for (const char* key : {"R", "t", "fx", "fy", "cx", "cy"}) {
    if (!d.contains(key)) throw py::value_error(where + ": missing '" + key + "'");
  }
  PinholeCamera c;
  const Float64Array r = to_float64(d["R"], where + ".R");
  const Float64Array t = to_float64(d["t"], where + ".t");
  require_shape(r, {3, 3}, where + ".R");
  require_shape(t, {3}, where + ".t");
  require_finite(r, where + ".R");
  require_finite(t, where + ".t");
  for (int i = 0; i < 3; ++i) {
    c.translation[i] = t.data()[i];
    for (int j = 0; j < 3; ++j) c.rotation(i, j) = r.data()[3 * i + j];
  }
  c.fx = number(d, "fx", where, 0.0);
  c.fy = number(d, "fy", where, 0.0);
  c.cx = number(d, "cx", where, 0.0);
  c.cy = number(d, "cy", where, 0.0);
  c.skew = number(d, "skew", where, 0.0);
  return c;
}

/// {cameras: [camera dicts], vertices (M,), camera (M,), targets (M, 2)}.
FlowObservations flow_observations(py::handle h) {
  FlowObservations flow;
  if (h.is_none()) return flow;
  if (!py::isinstance<py::dict>(h)) throw py::type_error("flow: expected a dict {cameras, vertices, camera, targets}");
  const py::dict d = h.cast<py::dict>();
  for (const char* key : {"cameras", "vertices", "camera", "targets"}) {
    if (!d.contains(key)) throw py::value_error(std::string("flow: missing '") + key + "'");
  }
  int i = 0;
  for (py::handle c : d["cameras"].cast<py::sequence>()) flow.cameras.push_back(pinhole_camera(c, "flow.cameras[" + std::to_string(i++) + "]"));
  const Int32Array vertices = to_int32(d["vertices"], "flow.vertices");
  const Int32Array camera = to_int32(d["camera"], "flow.camera");
  const Float64Array targets = to_float64(d["targets"], "flow.targets");
  if (vertices.ndim() != 1) throw py::value_error("flow.vertices: expected a 1-D array, got " + shape_text(vertices));
  const py::ssize_t m = vertices.shape(0);
  require_shape(camera, {m}, "flow.camera");
  require_shape(targets, {m, 2}, "flow.targets");
  require_finite(targets, "flow.targets");
  for (py::ssize_t k = 0; k < m; ++k) {
    FlowPair p;
    p.point = vertices.data()[k];
    p.camera = camera.data()[k];
    if (p.camera < 0 || p.camera >= static_cast<int>(flow.cameras.size())) {
      throw py::value_error("flow.camera: " + std::to_string(p.camera) + " is not an index of flow.cameras");
    }
    p.target = Eigen::Vector2d(targets.data()[2 * k], targets.data()[2 * k + 1]);
    flow.pairs.push_back(p);
  }
  return flow;
}

py::dict flow_report_dict(const FlowReport& r) {
  py::dict d;
  d["pairs"] = r.pairs;
  d["start_px"] = r.start_px;
  d["final_px"] = r.final_px;
  return d;
}

}  // namespace

void bind_track(py::module_& m) {
  m.def("track_frame",
        [](std::shared_ptr<FrankModel> model, py::list sets, py::handle previous, py::object before_previous,
           double seconds_since_previous, double seconds_before_previous, bool hold_identity, py::object flow,
           const FrankFitOptions& options, const TrackOptions& track, py::object cloud) {
          std::vector<FrankKeypointSet> ks;
          for (auto item : sets) ks.push_back(keypoint_set(item.cast<py::dict>(), model->num_points()));
          TrackInput input;
          const Float64Array prev = param_vector(*model, previous);
          input.previous = Eigen::Map<const Eigen::VectorXd>(prev.data(), prev.size());
          if (!before_previous.is_none()) {
            const Float64Array before = param_vector(*model, before_previous);
            input.before_previous = Eigen::Map<const Eigen::VectorXd>(before.data(), before.size());
          }
          input.seconds_since_previous = seconds_since_previous;
          input.seconds_before_previous = seconds_before_previous;
          input.hold_identity = hold_identity;
          input.flow = flow_observations(flow);
          PointCloud pc;
          const bool with_cloud = !cloud.is_none();
          if (with_cloud) pc = point_cloud(cloud.cast<py::dict>());
          FrameResult r;
          IcpReport icp;
          FlowReport flow_report;
          {
            py::gil_scoped_release release;
            r = track_frame(model, ks, input, options, track, with_cloud ? &pc : nullptr, &icp, &flow_report);
          }
          py::dict out = result_dict(r);
          out["flow"] = flow_report_dict(flow_report);
          if (with_cloud) out["icp"] = icp_report_dict(icp);
          return out;
        },
        py::arg("model"), py::arg("keypoint_sets"), py::arg("previous"), py::arg("before_previous") = py::none(),
        py::arg("seconds_since_previous") = 1.0 / 30.0, py::arg("seconds_before_previous") = 1.0 / 30.0,
        py::arg("hold_identity") = true, py::arg("flow") = py::none(), py::arg("options") = FrankFitOptions(),
        py::arg("track") = TrackOptions(), py::arg("cloud") = py::none(),
        "Track one frame (solver/track_frame.h): the keypoint fit warm-started from `previous`, with the flow "
        "targets of every view ({cameras: [{R, t, fx, fy, cx, cy, skew}], vertices, camera, targets (ideal "
        "pinhole pixels)}), the constant-velocity pull from `before_previous` and, with `cloud`, ICP. Raises "
        "FitError when the body cannot be placed.");
}

}  // namespace tc::bindings
