// The common parameter-space prior behind pose_prior_error_function,
// identity_prior_error_function and expression_prior_error_function: one
// parameter block x (no skinning), and per component i
//     pull residual   r_i      = pull_weight_i  * (x_i - target_i)
//     limit residual  r_{n+i}  = limit_weight_i * excess_i
//         excess_i = x_i - upper_i  if x_i > upper_i,
//                    x_i - lower_i  if x_i < lower_i,   0 inside,
// so the limit cost 1/2 r^2 is a squared hinge: zero inside the bounds,
// continuously differentiable, quadratic beyond. Only components with a
// non-zero weight get a row (pull rows first, then limit rows, each in
// component order), so zero weights cost nothing in the dense LM solve.
// Analytic (one entry per row) Jacobian.
#pragma once

#include <ceres/cost_function.h>

#include "costs/row_support.h"

#include <limits>
#include <vector>

namespace tc {

struct ComponentPrior {
  double target = 0.0;
  double pull_weight = 0.0;
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  double limit_weight = 0.0;
};

class ParameterPriorErrorFunction : public ceres::CostFunction, public RowSupport {
 public:
  /// Throws std::invalid_argument: empty, negative / non-finite weights,
  /// lower > upper, NaN bounds or targets.
  explicit ParameterPriorErrorFunction(std::vector<ComponentPrior> components);

  int size() const { return static_cast<int>(components_.size()); }
  const std::vector<ComponentPrior>& components() const { return components_; }

  // Final: row_components() describes these rows, so a subclass may not compute others.
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const final;
  void row_components(int row, std::vector<int>* components) const final;

 private:
  std::vector<ComponentPrior> components_;
  std::vector<int> pull_rows_;   // component of each pull row
  std::vector<int> limit_rows_;  // component of each limit row
};

}  // namespace tc
