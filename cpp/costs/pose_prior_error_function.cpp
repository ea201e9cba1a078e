#include "costs/pose_prior_error_function.h"

#include <stdexcept>
#include <string>

namespace tc {
namespace {

std::vector<ComponentPrior> pose_components(int size, const PosePriorSpec& spec) {
  if (size <= 0) throw std::invalid_argument("pose prior: size must be > 0");
  auto check = [size](const Eigen::VectorXd& v, const char* name) {
    if (v.size() != 0 && v.size() != size) {
      throw std::invalid_argument(std::string("pose prior: ") + name + ": expected " +
                                  std::to_string(size) + " values, got " + std::to_string(v.size()));
    }
  };
  check(spec.neutral, "neutral");
  check(spec.pull_weight, "pull_weight");
  check(spec.lower, "lower");
  check(spec.upper, "upper");
  check(spec.limit_weight, "limit_weight");
  std::vector<ComponentPrior> out(size);
  for (int i = 0; i < size; ++i) {
    if (spec.neutral.size()) out[i].target = spec.neutral[i];
    if (spec.pull_weight.size()) out[i].pull_weight = spec.pull_weight[i];
    if (spec.lower.size()) out[i].lower = spec.lower[i];
    if (spec.upper.size()) out[i].upper = spec.upper[i];
    if (spec.limit_weight.size()) out[i].limit_weight = spec.limit_weight[i];
  }
  return out;
}

}  // namespace

PosePriorErrorFunction::PosePriorErrorFunction(int size, const PosePriorSpec& spec)
    : ParameterPriorErrorFunction(pose_components(size, spec)) {}

PosePriorSpec PosePriorErrorFunction::uniform(int size, double pull_weight, double lower,
                                              double upper, double limit_weight) {
  PosePriorSpec s;
  s.neutral = Eigen::VectorXd::Zero(size);
  s.pull_weight = Eigen::VectorXd::Constant(size, pull_weight);
  s.lower = Eigen::VectorXd::Constant(size, lower);
  s.upper = Eigen::VectorXd::Constant(size, upper);
  s.limit_weight = Eigen::VectorXd::Constant(size, limit_weight);
  return s;
}

}  // namespace tc
