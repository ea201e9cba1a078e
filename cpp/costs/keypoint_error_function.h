// Keypoints regressed from model points, compared with observed 3D targets.
//
// Keypoint k is x_k = sum_i J_ki p_i (a sparse regressor row, rows sum to 1)
// with target y_k (metres) and confidence w_k >= 0. With e_k = x_k - y_k its
// cost is
//     1/2 * weight * w_k * rho(|e_k|^2)
// (rho from robust_loss.h, scale in metres, so the loss threshold does not
// depend on the confidence). Missing keypoints (w_k == 0, or a non-finite
// target or confidence) get no residuals and no model evaluation.
//
// Why the robust loss is applied here and not through a ceres::LossFunction:
// Ceres robustifies a whole residual block, so a per-keypoint loss through
// Ceres would need one residual block (and one skinning pass) per keypoint.
// Doing it inside the error function (robust_loss.h) lets one model
// evaluation serve all keypoints of the group, each with its own loss.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "costs/robust_loss.h"
#include "costs/skinned_error_function.h"

namespace tc {

/// Sparse keypoint regressor, CSR over keypoints.
struct KeypointRegressor {
  std::vector<int> row_begin{0};
  std::vector<std::int32_t> point_ids;
  std::vector<double> weights;

  int num_keypoints() const { return static_cast<int>(row_begin.size()) - 1; }
  void add_row(const std::vector<std::int32_t>& ids, const std::vector<double>& row_weights);
  /// Throws std::invalid_argument: ids outside [0, num_points), empty rows,
  /// non-finite weights, rows not summing to 1 (within 1e-6).
  void validate(int num_points) const;
  /// All distinct point ids, sorted.
  std::vector<std::int32_t> support() const;
};

struct KeypointErrorOptions {
  double weight = 1.0;
  RobustLoss loss = RobustLoss::kNone;
  double loss_scale = 0.05;  // metres
};

class KeypointErrorFunction final : public SkinnedErrorFunction {
 public:
  using Targets = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

  /// `targets` (K x 3) and `confidences` (K) for the regressor's K rows.
  KeypointErrorFunction(std::shared_ptr<const SkinnedPoints> model, KeypointRegressor regressor,
                        Targets targets, Eigen::VectorXd confidences,
                        KeypointErrorOptions options = {});

  int num_keypoints() const { return regressor_.num_keypoints(); }
  /// Keypoints that get residuals (3 each, in this order).
  const std::vector<int>& used_keypoints() const { return used_; }
  int num_missing() const { return num_keypoints() - static_cast<int>(used_.size()); }
  const KeypointRegressor& regressor() const { return regressor_; }
  const Targets& targets() const { return targets_; }
  const Eigen::VectorXd& confidences() const { return confidences_; }
  const KeypointErrorOptions& options() const { return options_; }
  /// The robust loss's scale is options().loss_scale times this (1 at construction). A solver
  /// stage may widen it for a few steps (SolverStage::widen_loss_to_median); cost functions are
  /// made per fit, so this is never shared between fits.
  void set_loss_scale_multiplier(double multiplier);
  /// Indices into points() that the a-th used keypoint (used_keypoints()[a]) is regressed from.
  std::vector<int> local_points(int a) const;

  /// Model keypoints x_k for every keypoint (missing ones too), K x 3, at
  /// the full parameter vector.
  Targets model_keypoints(const double* params) const;
  /// |x_k - y_k| in metres per keypoint; NaN for missing keypoints.
  Eigen::VectorXd distances(const double* params) const;
  /// The same from model keypoints already evaluated (model_keypoints()).
  Eigen::VectorXd distances(const Targets& model_keypoints) const;

 protected:
  void error(const double* positions, double* residuals, double* jacobian_values) const override;

 private:
  KeypointRegressor regressor_;
  Targets targets_;
  Eigen::VectorXd confidences_;
  KeypointErrorOptions options_;
  double loss_scale_;  // options_.loss_scale x the stage's multiplier
  std::vector<int> used_;
  // Regressor entries of the used keypoints with local point indices.
  std::vector<int> local_begin_;
  std::vector<int> local_point_;
  std::vector<double> local_weight_;
};

}  // namespace tc
