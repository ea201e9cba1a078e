#include "costs/temporal_points_error_function.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tc {
namespace {

void check_coefficients(const std::vector<double>& c, double weight) {
  if (c.size() < 2) throw std::invalid_argument("coefficients: at least 2 (one per frame)");
  for (double v : c) {
    if (!std::isfinite(v)) throw std::invalid_argument("coefficients: must be finite");
  }
  if (!(weight >= 0.0) || !std::isfinite(weight)) throw std::invalid_argument("weight: must be finite and >= 0");
}

}  // namespace

TemporalPointsErrorFunction::TemporalPointsErrorFunction(std::shared_ptr<const SkinnedPoints> model,
                                                         KeypointRegressor points, std::vector<double> coefficients,
                                                         double weight, std::vector<int> fixed_blocks,
                                                         std::vector<double> fixed_values)
    : model_(std::move(model)), points_(std::move(points)), coefficients_(std::move(coefficients)),
      sqrt_weight_(std::sqrt(weight)), fixed_values_(std::move(fixed_values)) {
  if (!model_) throw std::invalid_argument("model: null");
  check_coefficients(coefficients_, weight);
  points_.validate(model_->num_points());
  support_ = points_.support();
  for (std::int32_t id : points_.point_ids) {
    row_local_.push_back(static_cast<int>(std::lower_bound(support_.begin(), support_.end(), id) - support_.begin()));
  }
  if (!fixed_blocks.empty() && static_cast<int>(fixed_values_.size()) != model_->num_params()) {
    throw std::invalid_argument("fixed_values: expected a full parameter vector");
  }
  fixed_values_.resize(model_->num_params(), 0.0);
  for (int b : model_->blocks_moving(support_)) {
    if (std::find(fixed_blocks.begin(), fixed_blocks.end(), b) == fixed_blocks.end()) blocks_.push_back(b);
  }
  set_num_residuals(3 * points_.num_keypoints());
  for (std::size_t k = 0; k < coefficients_.size(); ++k) {
    for (int b : blocks_) mutable_parameter_block_sizes()->push_back(model_->blocks()[b].size);
  }
}

bool TemporalPointsErrorFunction::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const std::vector<ParameterBlock>& blocks = model_->blocks();
  const int nb = static_cast<int>(blocks_.size());
  const int rows = points_.num_keypoints();
  const int n = static_cast<int>(support_.size());
  std::fill(residuals, residuals + 3 * rows, 0.0);
  std::vector<double> params = fixed_values_, positions(3 * n), jac;
  for (int k = 0; k < num_frames(); ++k) {
    // The frame's asked-for columns: the blocks Ceres wants a Jacobian of.
    std::vector<int> columns, column_block;
    for (int i = 0; i < nb; ++i) {
      const ParameterBlock& b = blocks[blocks_[i]];
      std::copy(parameters[k * nb + i], parameters[k * nb + i] + b.size, params.begin() + b.offset);
      if (jacobians == nullptr || jacobians[k * nb + i] == nullptr) continue;
      for (int c = 0; c < b.size; ++c) {
        columns.push_back(b.offset + c);
        column_block.push_back(i);
      }
    }
    jac.assign(3 * static_cast<std::size_t>(n) * columns.size(), 0.0);
    try {
      model_->evaluate_columns(params.data(), support_, columns, positions.data(), columns.empty() ? nullptr : jac.data());
    } catch (const std::exception&) {
      return false;
    }
    const double ck = sqrt_weight_ * coefficients_[k];
    for (int r = 0; r < rows; ++r) {
      for (int e = points_.row_begin[r]; e < points_.row_begin[r + 1]; ++e) {
        const double w = ck * points_.weights[e];
        for (int c = 0; c < 3; ++c) residuals[3 * r + c] += w * positions[3 * row_local_[e] + c];
      }
    }
    if (columns.empty()) continue;
    // Zero this frame's asked-for blocks, then add each row's regressed columns.
    for (int i = 0; i < nb; ++i) {
      if (jacobians[k * nb + i] != nullptr) std::fill(jacobians[k * nb + i], jacobians[k * nb + i] + 3 * rows * blocks[blocks_[i]].size, 0.0);
    }
    const std::size_t m = columns.size();
    for (int r = 0; r < rows; ++r) {
      for (int e = points_.row_begin[r]; e < points_.row_begin[r + 1]; ++e) {
        const double w = ck * points_.weights[e];
        for (int c = 0; c < 3; ++c) {
          const double* src = jac.data() + (3 * static_cast<std::size_t>(row_local_[e]) + c) * m;
          for (std::size_t j = 0; j < m; ++j) {
            const int i = column_block[j];
            const ParameterBlock& b = blocks[blocks_[i]];
            jacobians[k * nb + i][(3 * r + c) * b.size + (columns[j] - b.offset)] += w * src[j];
          }
        }
      }
    }
  }
  return true;
}

TemporalParameterErrorFunction::TemporalParameterErrorFunction(int size, std::vector<double> coefficients, double weight)
    : size_(size), coefficients_(std::move(coefficients)), sqrt_weight_(std::sqrt(weight)) {
  if (size_ < 1) throw std::invalid_argument("size: must be >= 1");
  check_coefficients(coefficients_, weight);
  set_num_residuals(size_);
  for (std::size_t k = 0; k < coefficients_.size(); ++k) mutable_parameter_block_sizes()->push_back(size_);
}

bool TemporalParameterErrorFunction::Evaluate(double const* const* parameters, double* residuals,
                                              double** jacobians) const {
  std::fill(residuals, residuals + size_, 0.0);
  for (std::size_t k = 0; k < coefficients_.size(); ++k) {
    const double ck = sqrt_weight_ * coefficients_[k];
    for (int i = 0; i < size_; ++i) residuals[i] += ck * parameters[k][i];
    if (jacobians == nullptr || jacobians[k] == nullptr) continue;
    std::fill(jacobians[k], jacobians[k] + size_ * size_, 0.0);
    for (int i = 0; i < size_; ++i) jacobians[k][i * size_ + i] = ck;
  }
  return true;
}

}  // namespace tc
