#include "costs/expression_prior_error_function.h"

#include <stdexcept>

namespace tc {
namespace {

std::vector<ComponentPrior> expression_components(int size, double weight, double bound_weight,
                                                  double lower, double upper) {
  if (size <= 0) throw std::invalid_argument("expression prior: size must be > 0");
  std::vector<ComponentPrior> out(size);
  for (ComponentPrior& c : out) {
    c.pull_weight = weight;
    c.lower = lower;
    c.upper = upper;
    c.limit_weight = bound_weight;
  }
  return out;
}

}  // namespace

ExpressionPriorErrorFunction::ExpressionPriorErrorFunction(int size, double weight,
                                                           double bound_weight, double lower,
                                                           double upper)
    : ParameterPriorErrorFunction(expression_components(size, weight, bound_weight, lower, upper)) {}

}  // namespace tc
