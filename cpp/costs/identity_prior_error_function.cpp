#include "costs/identity_prior_error_function.h"

#include <stdexcept>

namespace tc {
namespace {

std::vector<ComponentPrior> identity_components(int size, double weight) {
  if (size <= 0) throw std::invalid_argument("identity prior: size must be > 0");
  std::vector<ComponentPrior> out(size);
  for (ComponentPrior& c : out) c.pull_weight = weight;
  return out;
}

}  // namespace

IdentityPriorErrorFunction::IdentityPriorErrorFunction(int size, double weight)
    : ParameterPriorErrorFunction(identity_components(size, weight)) {}

}  // namespace tc
