// Python <-> C++ conversions shared by the bindings that fit Frank (fit, track): keypoint sets,
// clouds, parameter vectors and results. Errors are ValueErrors naming the argument.
#pragma once

#include <pybind11/pybind11.h>

#include "bindings/numpy_input.h"
#include "model/frank_model.h"
#include "pointcloud/point_cloud.h"
#include "solver/frame_solver.h"
#include "solver/frank_fit.h"
#include "solver/icp_fit.h"

namespace tc::bindings {

/// A full parameter vector of `model`, checked (size, finite).
Float64Array param_vector(const FrankModel& model, py::handle params);
/// {name, group?, indptr, ids, weights, targets (K, 3), confidences (K,), torso?}.
FrankKeypointSet keypoint_set(const py::dict& d, int num_points);
/// {points (N, 3), normals?, sensor_centres?, sensor_index?}.
PointCloud point_cloud(const py::dict& d);
py::dict icp_report_dict(const IcpReport& r);
py::dict result_dict(const FrameResult& r);

}  // namespace tc::bindings
