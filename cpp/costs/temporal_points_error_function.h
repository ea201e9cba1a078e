// Smoothness of model points over consecutive frames (tracking's offline refinement, METHOD.md
// 5; momentum's sequence solver): for points x_i (keypoints regressed from model points, or
// single vertices) at frames t, t+1, ..., t+K-1 and finite-difference coefficients c
// (acceleration [1, -2, 1], jerk [-1, 3, -3, 1]), per point and coordinate
//     r_i = sqrt(w) sum_k c_k x_i(theta_{t+k}),
// so a residual of one sigma of the difference costs 1/2 with w = 1 / sigma^2. The parameter
// blocks are the model blocks that move the points, once per frame, frame after frame, except
// the `fixed` ones (a held identity, the same at every frame), whose values are given.
#pragma once

#include <ceres/cost_function.h>

#include <memory>
#include <vector>

#include "costs/keypoint_error_function.h"
#include "model/skinned_points.h"

namespace tc {

class TemporalPointsErrorFunction final : public ceres::CostFunction {
 public:
  /// `points`: one regressor row per point (a vertex is a row with one id of weight 1);
  /// `fixed_blocks` take their values from `fixed_values` (a full parameter vector).
  /// Throws std::invalid_argument: fewer than 2 coefficients, bad rows, weight < 0.
  TemporalPointsErrorFunction(std::shared_ptr<const SkinnedPoints> model, KeypointRegressor points,
                              std::vector<double> coefficients, double weight, std::vector<int> fixed_blocks = {},
                              std::vector<double> fixed_values = {});

  int num_frames() const { return static_cast<int>(coefficients_.size()); }
  /// The model blocks of each frame, in the cost's parameter order (num_frames() times these).
  const std::vector<int>& frame_blocks() const { return blocks_; }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  std::shared_ptr<const SkinnedPoints> model_;
  KeypointRegressor points_;
  std::vector<std::int32_t> support_;   // model points the rows read
  std::vector<int> row_local_;          // per regressor entry: index into support_
  std::vector<double> coefficients_;
  double sqrt_weight_;
  std::vector<int> blocks_;
  std::vector<double> fixed_values_;  // full vector: the fixed blocks' values (others unused)
};

/// The same on parameters: r = sqrt(w) sum_k c_k x_k over K equal-sized blocks (one model block
/// at consecutive frames), per component.
class TemporalParameterErrorFunction final : public ceres::CostFunction {
 public:
  TemporalParameterErrorFunction(int size, std::vector<double> coefficients, double weight);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  int size_;
  std::vector<double> coefficients_;
  double sqrt_weight_;
};

}  // namespace tc
