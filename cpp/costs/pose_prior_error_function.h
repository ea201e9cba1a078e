// Joint-angle prior on one pose block (body pose, a hand's pose, the face
// joints): per component a soft limit [lower, upper] (squared hinge beyond
// it) plus a pull to a neutral pose. See parameter_prior.h for the residuals.
// Components that should be free (e.g. the root's global rotation) get zero
// weights.
#pragma once

#include <Eigen/Core>

#include "costs/parameter_prior.h"

namespace tc {

struct PosePriorSpec {
  Eigen::VectorXd neutral;        // (n,) target pose; empty = zeros
  Eigen::VectorXd pull_weight;    // (n,)
  Eigen::VectorXd lower, upper;   // (n,) radians; empty = unbounded
  Eigen::VectorXd limit_weight;   // (n,); empty = zeros
};

class PosePriorErrorFunction final : public ParameterPriorErrorFunction {
 public:
  /// `size` components; vectors of the spec must be empty or of that size.
  PosePriorErrorFunction(int size, const PosePriorSpec& spec);
  /// Uniform weights, same limits on every component.
  static PosePriorSpec uniform(int size, double pull_weight, double lower, double upper,
                               double limit_weight);
};

}  // namespace tc
