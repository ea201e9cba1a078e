// Identity prior: the coefficients are standard normal, so the residual is
// weight * phi (cost 1/2 weight^2 |phi|^2, the negative log-density for
// weight = 1). See parameter_prior.h.
#pragma once

#include "costs/parameter_prior.h"

namespace tc {

class IdentityPriorErrorFunction final : public ParameterPriorErrorFunction {
 public:
  IdentityPriorErrorFunction(int size, double weight);
};

}  // namespace tc
