#include "costs/linear_prior_error_function.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tc {

LinearPriorErrorFunction::LinearPriorErrorFunction(int block_size, std::vector<Row> rows, double weight)
    : block_size_(block_size), rows_(std::move(rows)), weight_(weight) {
  if (rows_.empty()) throw std::invalid_argument("linear prior: no rows");
  if (!(weight_ >= 0.0) || !std::isfinite(weight_)) throw std::invalid_argument("linear prior: bad weight");
  for (const Row& r : rows_) {
    for (const auto& e : r) {
      if (e.first < 0 || e.first >= block_size_) throw std::invalid_argument("linear prior: column out of range");
      if (!std::isfinite(e.second)) throw std::invalid_argument("linear prior: non-finite coefficient");
    }
  }
  set_num_residuals(static_cast<int>(rows_.size()));
  mutable_parameter_block_sizes()->push_back(block_size_);
}

bool LinearPriorErrorFunction::Evaluate(double const* const* parameters, double* residuals,
                                        double** jacobians) const {
  const double* x = parameters[0];
  double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
  if (jac != nullptr) std::fill(jac, jac + rows_.size() * block_size_, 0.0);
  for (std::size_t i = 0; i < rows_.size(); ++i) {
    double r = 0.0;
    for (const auto& e : rows_[i]) {
      r += e.second * x[e.first];
      if (jac != nullptr) jac[i * block_size_ + e.first] += weight_ * e.second;
    }
    residuals[i] = weight_ * r;
  }
  return true;
}

void LinearPriorErrorFunction::row_components(int row, std::vector<int>* components) const {
  for (const auto& entry : rows_[static_cast<std::size_t>(row)]) components->push_back(entry.first);
}

}  // namespace tc
