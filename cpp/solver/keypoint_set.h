// One keypoint convention's detections for a frame, as the fitters of either model (Frank, Adam)
// take them: the model's regressor of that convention, the targets and their confidences.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "costs/keypoint_error_function.h"

namespace tc {

struct KeypointSet {
  std::string name;                  // e.g. "body25", "hand21_left", "face70"
  std::string group = "body";        // body, hands or face: selects stage and weight
  KeypointRegressor regressor;       // over the model's mesh vertex ids
  KeypointErrorFunction::Targets targets;  // (K, 3) metres
  Eigen::VectorXd confidences;       // (K,), 0 or NaN = missing
  std::vector<int> torso;            // keypoints used for the rigid start (body sets)
};

}  // namespace tc
