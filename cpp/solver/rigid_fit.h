// Weighted Kabsch: the rotation that best turns one point set onto another
// about their weighted centroids. Shared by the solver's rigid start and the
// closed-form start (torso, hands).
#pragma once

#include <vector>

#include <Eigen/Core>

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

}  // namespace tc
