#include "costs/joint_limit_error_function.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tc {

JointLimitErrorFunction::JointLimitErrorFunction(std::vector<JointLimit> limits, double weight)
    : limits_(std::move(limits)), weight_(weight) {
  if (limits_.empty()) throw std::invalid_argument("joint limits: no joints");
  if (!(weight_ >= 0.0) || !std::isfinite(weight_)) throw std::invalid_argument("joint limits: bad weight");
  for (const JointLimit& l : limits_) {
    if ((l.lower.array() > l.upper.array()).any()) throw std::invalid_argument("joint limits: lower > upper");
  }
  const int n = static_cast<int>(3 * limits_.size());
  set_num_residuals(n);
  mutable_parameter_block_sizes()->push_back(n);
}

bool JointLimitErrorFunction::Evaluate(double const* const* parameters, double* residuals,
                                       double** jacobians) const {
  const int n = static_cast<int>(3 * limits_.size());
  double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
  if (jac != nullptr) std::fill(jac, jac + n * n, 0.0);
  for (std::size_t j = 0; j < limits_.size(); ++j) {
    const JointLimit& l = limits_[j];
    const Eigen::Map<const Eigen::Vector3d> theta(parameters[0] + 3 * j);
    const Eigen::Vector3d u = l.frame.transpose() * theta;
    for (int c = 0; c < 3; ++c) {
      const int row = static_cast<int>(3 * j) + c;
      // Outside the range the residual grows linearly (cost quadratically); inside it is 0.
      double sign = 0.0;
      residuals[row] = 0.0;
      if (u[c] > l.upper[c]) {
        residuals[row] = weight_ * (u[c] - l.upper[c]);
        sign = 1.0;
      } else if (u[c] < l.lower[c]) {
        residuals[row] = weight_ * (u[c] - l.lower[c]);
        sign = 1.0;
      }
      if (jac != nullptr && sign != 0.0) {
        for (int k = 0; k < 3; ++k) jac[row * n + 3 * static_cast<int>(j) + k] = weight_ * l.frame(k, c);
      }
    }
  }
  return true;
}

void JointLimitErrorFunction::row_components(int row, std::vector<int>* components) const {
  const int joint = row / 3;
  for (int c = 0; c < 3; ++c) components->push_back(3 * joint + c);
}

}  // namespace tc
