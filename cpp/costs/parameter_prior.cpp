#include "costs/parameter_prior.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tc {

ParameterPriorErrorFunction::ParameterPriorErrorFunction(std::vector<ComponentPrior> components)
    : components_(std::move(components)) {
  if (components_.empty()) throw std::invalid_argument("prior: no components");
  for (std::size_t i = 0; i < components_.size(); ++i) {
    const ComponentPrior& c = components_[i];
    auto where = [i] { return "prior: component " + std::to_string(i) + ": "; };  // only on failure
    if (!std::isfinite(c.target)) throw std::invalid_argument(where() + "non-finite target");
    if (!(c.pull_weight >= 0.0) || !std::isfinite(c.pull_weight) || !(c.limit_weight >= 0.0) ||
        !std::isfinite(c.limit_weight)) {
      throw std::invalid_argument(where() + "weights must be finite and >= 0");
    }
    if (std::isnan(c.lower) || std::isnan(c.upper) || c.lower > c.upper) {
      throw std::invalid_argument(where() + "needs lower <= upper");
    }
  }
  const int n = size();
  for (int i = 0; i < n; ++i) {
    if (components_[i].pull_weight > 0.0) pull_rows_.push_back(i);
  }
  for (int i = 0; i < n; ++i) {
    const ComponentPrior& c = components_[i];
    if (c.limit_weight > 0.0 && (std::isfinite(c.lower) || std::isfinite(c.upper))) limit_rows_.push_back(i);
  }
  if (pull_rows_.empty() && limit_rows_.empty()) {
    throw std::invalid_argument("prior: every weight is zero");
  }
  set_num_residuals(static_cast<int>(pull_rows_.size() + limit_rows_.size()));
  mutable_parameter_block_sizes()->push_back(n);
}

bool ParameterPriorErrorFunction::Evaluate(double const* const* parameters, double* residuals,
                                           double** jacobians) const {
  const double* x = parameters[0];
  const int n = size();
  const int pulls = static_cast<int>(pull_rows_.size());
  const int rows = pulls + static_cast<int>(limit_rows_.size());
  double* jac = (jacobians != nullptr) ? jacobians[0] : nullptr;
  if (jac != nullptr) std::fill(jac, jac + static_cast<std::size_t>(rows) * n, 0.0);
  for (int r = 0; r < pulls; ++r) {
    const int i = pull_rows_[r];
    const ComponentPrior& c = components_[i];
    residuals[r] = c.pull_weight * (x[i] - c.target);
    if (jac != nullptr) jac[r * n + i] = c.pull_weight;
  }
  for (int r = pulls; r < rows; ++r) {
    const int i = limit_rows_[r - pulls];
    const ComponentPrior& c = components_[i];
    double excess = 0.0;
    if (x[i] > c.upper) excess = x[i] - c.upper;
    if (x[i] < c.lower) excess = x[i] - c.lower;
    residuals[r] = c.limit_weight * excess;
    if (jac != nullptr) jac[r * n + i] = excess != 0.0 ? c.limit_weight : 0.0;
  }
  return true;
}

void ParameterPriorErrorFunction::row_components(int row, std::vector<int>* components) const {
  const int pulls = static_cast<int>(pull_rows_.size());
  components->push_back(row < pulls ? pull_rows_[row] : limit_rows_[row - pulls]);
}

}  // namespace tc
