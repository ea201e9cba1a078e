// One frame's fit for either model: Frank's (fit_frank, with seams) or Adam's (fit_adam), then ICP
// when a cloud is given.
#pragma once

#include <memory>
#include <vector>

#include "model/fit_model.h"
#include "pointcloud/point_cloud.h"
#include "solver/fit_options.h"
#include "solver/frame_solver.h"
#include "solver/icp_fit.h"
#include "solver/keypoint_set.h"

namespace tc {

/// `cloud` null: keypoints only. Throws std::invalid_argument for a model that is neither.
FrameResult fit_model(const std::shared_ptr<const FitModel>& model, const std::vector<KeypointSet>& sets,
                      const Eigen::VectorXd& initial, const FrankFitOptions& options, const PointCloud* cloud,
                      IcpReport* report);

}  // namespace tc
