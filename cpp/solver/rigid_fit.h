// Weighted Kabsch: the rotation that best turns one point set onto another about their weighted
// centroids; and the solver's rigid start, which applies it to a model's root rotation and
// translation from one keypoint term. The closed-form start uses fit_rigid too (torso, hands).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "costs/keypoint_error_function.h"
#include "model/skinned_points.h"
#include "solver/block_range.h"

namespace tc {

struct RigidFit {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // proper rotation (det +1)
  Eigen::Vector3d source_centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d target_centroid = Eigen::Vector3d::Zero();
  /// Translation of the best fit x -> R x + t.
  Eigen::Vector3d translation() const { return target_centroid - rotation * source_centroid; }
};

/// R minimising sum_i w_i |R (s_i - s_mean) - (t_i - t_mean)|^2, with weighted means.
RigidFit fit_rigid(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target,
                   const std::vector<double>& weights);

/// Closed-form rigid alignment (weighted Kabsch) of `term`'s keypoints `keypoints` (empty = all):
/// updates the 3 rotation components (global rotation, composed on the left) and the translation
/// block of `params`. Too few of the chosen keypoints seen: every seen keypoint of the term.
/// Returns the number of keypoints used; throws FitError below min_keypoints.
int rigid_align(const SkinnedPoints& model, const KeypointErrorFunction& term, const std::vector<int>& keypoints,
                const BlockRange& rotation, const std::string& translation_block, int min_keypoints,
                Eigen::VectorXd* params);

}  // namespace tc
