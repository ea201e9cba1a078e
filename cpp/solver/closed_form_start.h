// A closed-form starting pose from the keypoints (inverse kinematics by bone
// directions): the torso gives the global rotation and translation (Kabsch),
// then each limb and finger bone, parent before child, is turned so that it
// points from its joint's keypoint to its child's (twist left at zero). The
// arms, given elbow hinges in the model's joint limits, are two-bone IK: the
// upper arm twists about itself so that the elbow bends about its hinge only,
// and the hand's turn about the forearm (pronation) is the forearm's. Starting
// LM here saves iterations and avoids limbs bent the wrong way.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "model/fit_model.h"
#include "solver/keypoint_set.h"

namespace tc {

/// Writes body_pose, translation and the hand pose blocks of `params` (others
/// untouched). Returns false, leaving `params` as it was, when fewer than 3 of
/// the 4 torso joints (shoulders, hips) are seen.
bool closed_form_start(const FitModel& model, const std::vector<KeypointSet>& sets,
                       Eigen::VectorXd* params);

}  // namespace tc
