// Keypoints of one keypoint term grouped into residual blocks. Ceres forms the normal equations
// block by block at about rows x columns^2 / 2 each, so one block over a whole convention pays
// for every column any of its keypoints depends on (BODY_25's nose and ears move with the face's
// shape columns; each finger would pay for the other four). Keypoints with the same columns
// share a group; groups merge while that is cheaper.
#pragma once

#include <vector>

#include "costs/keypoint_error_function.h"

namespace tc {

/// The used keypoints of `cost` (indices) in groups, each to become one residual block; sorted,
/// deterministic, and cached per thread by the present keypoints and their columns.
std::vector<std::vector<int>> group_keypoints(const KeypointErrorFunction& cost);

}  // namespace tc
