// Expression prior for ARKit-style units (0 = neutral, 1 = full): a pull to
// 0 with `weight` and a squared-hinge soft bound keeping every coefficient in
// [0, 1] with `bound_weight`. See parameter_prior.h.
#pragma once

#include "costs/parameter_prior.h"

namespace tc {

class ExpressionPriorErrorFunction final : public ParameterPriorErrorFunction {
 public:
  ExpressionPriorErrorFunction(int size, double weight, double bound_weight,
                               double lower = 0.0, double upper = 1.0);
};

}  // namespace tc
