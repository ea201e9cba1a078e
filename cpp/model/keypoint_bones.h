// The bones of each keypoint convention: pairs of keypoints whose distance no pose changes, so
// that a frame's points can be judged by the body's own proportions (solver/keypoint_plausibility).
// A bone joins a rig joint's keypoint and its child's (upper arm, forearm, a phalanx; a fingertip
// rides on its finger's last joint), or two children of one joint (the hips, a hand's finger
// roots). Its length is the model's at the mean identity; its spread, the length's standard
// deviation over identities (standard normal coefficients), from the identity Jacobian at rest.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace tc {

class FitModel;
class FrankModel;

/// Keypoint index pairs of a convention from its per-keypoint joints ("" none, "tip:<finger>")
/// and the rig: `parent_of(joint)` is the joint's parent name ("" for a root). `side` is the
/// hand of the fingertips ("l" or "r").
std::vector<std::pair<int, int>> bone_pairs(const std::vector<std::string>& keypoint_joints, const std::string& side,
                                            const std::vector<std::pair<std::string, std::string>>& parents);

/// Joint -> parent pairs of a joint tree (`parents[j]` < 0 for a root).
std::vector<std::pair<std::string, std::string>> tree_parents(const std::vector<std::string>& names,
                                                              const Eigen::VectorXi& parents);

/// Fills every convention's bones, bone lengths and spreads and rest keypoints over the rig
/// `parents` (joint -> parent names); the models call it at the end of finalize().
void measure_convention_bones(FitModel* model, const std::vector<std::pair<std::string, std::string>>& parents);

/// Frank's: the rig is the body's and both hands' joint trees.
void measure_convention_bones(FrankModel* model);

}  // namespace tc
