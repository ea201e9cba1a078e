// Python <-> C++ conversions shared by the bindings that fit Frank or Adam (fit, track): keypoint sets,
// clouds, parameter vectors and results. Errors are ValueErrors naming the argument.
#pragma once

#include <pybind11/pybind11.h>

#include <string>
#include <vector>

#include "bindings/numpy_input.h"
#include "model/fit_model.h"
#include "pointcloud/point_cloud.h"
#include "solver/frame_solver.h"
#include "solver/frank_fit.h"
#include "solver/icp_fit.h"

namespace tc::bindings {

/// A full parameter vector of `model`, checked (size, finite); errors name `name`.
Float64Array param_vector(const FitModel& model, py::handle params, const std::string& name = "params");
/// {name, group?, indptr, ids, weights, targets (K, 3), confidences (K,), torso?}, every field
/// checked against the model: a convention it knows must have its keypoint count and group (the
/// solver reads the convention's tables by keypoint index); targets finite or NaN within 1e6 m,
/// confidences in [0, 1] or NaN, torso indices in range, regressor ids below `num_points`, no
/// other key. `at` names the set.
KeypointSet keypoint_set(const FitModel& model, py::handle item, const std::string& at, int num_points);
/// A list of such sets, no convention twice; `where` names the argument. `num_points` -1: the
/// model's num_points() (Adam's regressors take mesh vertices only: num_mesh_vertices()).
std::vector<KeypointSet> keypoint_sets(const FitModel& model, py::handle sets,
                                       const std::string& where = "keypoint_sets", int num_points = -1);
/// {points (N, 3), normals?, sensor_centres?, sensor_index?}, no other key.
PointCloud point_cloud(py::handle d);
py::dict icp_report_dict(const IcpReport& r);
py::dict result_dict(const FrameResult& r);

}  // namespace tc::bindings
