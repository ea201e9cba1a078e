// _core.track_frame: one frame of a tracked sequence (solver/track_frame.h) for Python's tracker.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>
#include <vector>

#include "bindings/bindings.h"
#include "bindings/camera_input.h"
#include "bindings/frank_conversions.h"
#include "bindings/numpy_input.h"
#include "solver/sequence_refine.h"
#include "solver/track_frame.h"

namespace tc::bindings {
namespace {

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
  for (py::handle c : d["cameras"].cast<py::sequence>()) flow.cameras.push_back(pinhole_view(c, "flow.cameras[" + std::to_string(i++) + "]").camera);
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

py::dict refine_report_dict(const RefineReport& r) {
  py::dict d;
  d["iterations"] = r.iterations;
  d["initial_cost"] = r.initial_cost;
  d["final_cost"] = r.final_cost;
  d["seconds"] = r.seconds;
  d["residual_blocks"] = r.residual_blocks;
  d["parameters"] = r.parameters;
  d["termination"] = r.termination;
  return d;
}

}  // namespace

void bind_track(py::module_& m) {
  m.def("refine_window",
        [](std::shared_ptr<FrankModel> model, py::list frames, py::handle identity, double seconds_per_frame,
           const FrankFitOptions& options, const TrackOptions& track) {
          std::vector<RefineFrame> window;
          int t = 0;
          for (py::handle item : frames) {
            const std::string where = "frames[" + std::to_string(t++) + "]";
            if (!py::isinstance<py::dict>(item)) throw py::type_error(where + ": expected a dict {keypoint_sets, flow, start}");
            const py::dict d = item.cast<py::dict>();
            if (!d.contains("keypoint_sets") || !d.contains("start")) throw py::value_error(where + ": needs keypoint_sets and start");
            RefineFrame f;
            f.sets = keypoint_sets(*model, d["keypoint_sets"], where + ".keypoint_sets");
            if (d.contains("flow")) f.flow = flow_observations(d["flow"]);
            const Float64Array start = param_vector(*model, d["start"]);
            f.start = Eigen::Map<const Eigen::VectorXd>(start.data(), start.size());
            if (d.contains("seen_at")) {
              const Float64Array seen = param_vector(*model, d["seen_at"]);
              f.seen_at = Eigen::Map<const Eigen::VectorXd>(seen.data(), seen.size());
            }
            window.push_back(std::move(f));
          }
          const Float64Array id = param_vector(*model, identity);
          const Eigen::VectorXd x_id = Eigen::Map<const Eigen::VectorXd>(id.data(), id.size());
          std::vector<Eigen::VectorXd> out;
          RefineReport report;
          {
            py::gil_scoped_release release;
            out = refine_window(model, window, x_id, seconds_per_frame, options, track, &report);
          }
          py::list params;
          for (const Eigen::VectorXd& x : out) params.append(py::array_t<double>(x.size(), x.data()));
          return py::make_tuple(params, refine_report_dict(report));
        },
        py::arg("model").none(false), py::arg("frames"), py::arg("identity"), py::arg("seconds_per_frame"),
        py::arg("options") = FrankFitOptions(), py::arg("track") = TrackOptions(),
        "Refine a window of consecutive tracked frames of one person (solver/sequence_refine.h): frames are "
        "dicts {keypoint_sets, flow (as track_frame's), start, seen_at (optional: the parameters the flow's vertices "
        "were seen at, the tracked frame before; default start)}; returns (per-frame parameters, report).");

  m.def("track_frame",
        [](std::shared_ptr<FrankModel> model, py::list sets, py::handle previous, py::object before_previous,
           double seconds_since_previous, double seconds_before_previous, bool hold_identity, py::object flow,
           const FrankFitOptions& options, const TrackOptions& track, py::object cloud) {
          const std::vector<FrankKeypointSet> ks = keypoint_sets(*model, sets);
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
          if (with_cloud) pc = point_cloud(cloud);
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
        py::arg("model").none(false), py::arg("keypoint_sets"), py::arg("previous"), py::arg("before_previous") = py::none(),
        py::arg("seconds_since_previous") = 1.0 / 30.0, py::arg("seconds_before_previous") = 1.0 / 30.0,
        py::arg("hold_identity") = true, py::arg("flow") = py::none(), py::arg("options") = FrankFitOptions(),
        py::arg("track") = TrackOptions(), py::arg("cloud") = py::none(),
        "Track one frame (solver/track_frame.h): the keypoint fit warm-started from `previous`, with the flow "
        "targets of every view ({cameras: [{R, t, fx, fy, cx, cy, skew, width, height}], vertices, camera, targets (ideal "
        "pinhole pixels)}), the constant-velocity pull from `before_previous` and, with `cloud`, ICP. Raises "
        "FitError when the body cannot be placed.");
}

}  // namespace tc::bindings
