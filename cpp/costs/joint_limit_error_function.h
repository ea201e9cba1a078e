// Soft joint limits in a per-joint frame: for joint j of a pose block with
// angle-axis theta_j, u = L_j^T theta_j must lie in [lower_j, upper_j]
// (componentwise). Each component outside its range gives the residual
// weight * (distance outside), i.e. a squared hinge in the cost. Frames let a
// finger's "curl towards the palm" be one component (model/joint_limits.py).
#pragma once

#include <vector>

#include <ceres/cost_function.h>
#include <Eigen/Core>

#include "costs/row_support.h"

namespace tc {

struct JointLimit {
  Eigen::Matrix3d frame = Eigen::Matrix3d::Identity();  // columns: the limit axes
  Eigen::Vector3d lower = Eigen::Vector3d::Constant(-1e9);
  Eigen::Vector3d upper = Eigen::Vector3d::Constant(1e9);
};

class JointLimitErrorFunction final : public ceres::CostFunction, public RowSupport {
 public:
  /// One limit per joint of a pose block of 3 * limits.size() parameters.
  JointLimitErrorFunction(std::vector<JointLimit> limits, double weight);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;
  /// Row 3 j + c (limit axis c of joint j) depends on that joint's three components.
  void row_components(int row, std::vector<int>* components) const override;

 private:
  std::vector<JointLimit> limits_;
  double weight_;
};

}  // namespace tc
