#include "costs/skinned_error_function.h"
#include "util/scratch_buffer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <sstream>
#include <stdexcept>

namespace tc {
namespace {

/// Per-thread scratch reused across calls: the model Jacobian of a few
/// hundred points is hundreds of kB, which malloc would hand out fresh (and
/// page-fault) on every evaluation.
struct Scratch {
  std::vector<double> params;
  std::vector<double> positions;
  std::vector<double> model_jacobian;
  std::vector<double> values;
  std::vector<double> row;  // one residual row's Jacobian over the compact columns
  std::vector<int> wanted_blocks;
  std::vector<int> columns;
  std::vector<std::vector<std::pair<int, int>>> all_ranges;
};

Scratch& thread_scratch() {
  thread_local Scratch scratch;
  return scratch;
}

/// dst[0..n) += a * src[0..n).
inline void axpy(double* dst, const double* src, double a, int n) {
  for (int i = 0; i < n; ++i) dst[i] += a * src[i];
}

}  // namespace

void PositionJacobianPattern::add_row(const std::vector<int>& row_columns) {
  columns.insert(columns.end(), row_columns.begin(), row_columns.end());
  row_begin.push_back(static_cast<int>(columns.size()));
}

PositionJacobianPattern PositionJacobianPattern::dense(int rows, int num_points) {
  PositionJacobianPattern p;
  std::vector<int> all(3 * static_cast<std::size_t>(num_points));
  for (std::size_t c = 0; c < all.size(); ++c) all[c] = static_cast<int>(c);
  for (int r = 0; r < rows; ++r) p.add_row(all);
  return p;
}

SkinnedErrorFunction::SkinnedErrorFunction(std::shared_ptr<const SkinnedPoints> model)
    : model_(std::move(model)) {
  if (!model_) throw std::invalid_argument("model: null");
  int expected_offset = 0;
  for (const ParameterBlock& b : model_->blocks()) {
    if (b.size <= 0 || b.offset != expected_offset) {
      throw std::invalid_argument("model: parameter block '" + b.name +
                                  "' is empty or does not follow the previous block");
    }
    expected_offset += b.size;
  }
  if (expected_offset != model_->num_params()) {
    throw std::invalid_argument("model: parameter blocks do not cover num_params()");
  }
}

void SkinnedErrorFunction::set_points(std::vector<std::int32_t> points,
                                      PositionJacobianPattern pattern) {
  const int limit = 3 * static_cast<int>(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (points[i] < 0 || points[i] >= model_->num_points()) {
      std::ostringstream msg;
      msg << "points: id " << points[i] << " at position " << i << " is outside [0, "
          << model_->num_points() << ")";
      throw std::invalid_argument(msg.str());
    }
  }
  if (pattern.row_begin.empty() || pattern.row_begin.front() != 0 ||
      pattern.row_begin.back() != pattern.num_entries()) {
    throw std::invalid_argument("pattern: row_begin must start at 0 and end at the entry count");
  }
  for (int r = 0; r < pattern.num_rows(); ++r) {
    if (pattern.row_begin[r + 1] < pattern.row_begin[r]) {
      throw std::invalid_argument("pattern: row_begin must not decrease");
    }
  }
  for (int c : pattern.columns) {
    if (c < 0 || c >= limit) throw std::invalid_argument("pattern: column outside 3 * points");
  }
  points_ = std::move(points);
  pattern_ = std::move(pattern);
  set_num_residuals(pattern_.num_rows());
  // Only the blocks that move these points are parameters of this cost.
  active_blocks_ = model_->blocks_moving(points_);
  mutable_parameter_block_sizes()->clear();
  for (int b : active_blocks_) {
    mutable_parameter_block_sizes()->push_back(model_->blocks()[b].size);
  }
}

void SkinnedErrorFunction::evaluate_points(const double* params, double* residuals,
                                           bool with_jacobian, std::vector<double>& model_jacobian,
                                           std::vector<double>& values) const {
  Scratch& s = thread_scratch();
  const std::size_t n = points_.size();
  s.positions.resize(3 * n);
  if (with_jacobian) {
    model_jacobian.resize(3 * n * static_cast<std::size_t>(model_->num_params()));
    values.resize(pattern_.columns.size());
  }
  model_->evaluate(params, points_, s.positions.data(),
                   with_jacobian ? model_jacobian.data() : nullptr);
  error(s.positions.data(), residuals, with_jacobian ? values.data() : nullptr);
}

bool SkinnedErrorFunction::Evaluate(double const* const* parameters, double* residuals,
                                    double** jacobians) const {
  Scratch& s = thread_scratch();
  s.all_ranges.resize(active_blocks_.size());
  for (std::size_t i = 0; i < active_blocks_.size(); ++i) {
    s.all_ranges[i].assign(1, {0, model_->blocks()[active_blocks_[i]].size});
  }
  return evaluate_ranges(parameters, residuals, jacobians, s.all_ranges);
}

bool SkinnedErrorFunction::evaluate_ranges(double const* const* parameters, double* residuals, double** jacobians,
                                           const std::vector<ColumnRanges>& ranges) const {
  try {
    Scratch& s = thread_scratch();
    const std::vector<ParameterBlock>& blocks = model_->blocks();
    const int num_params = model_->num_params();
    if (ranges.size() != active_blocks_.size()) throw std::invalid_argument("ranges: one list per active block");
    // Blocks outside active_blocks_ cannot move these points: any finite value will do.
    s.params.assign(num_params, 0.0);
    for (std::size_t i = 0; i < active_blocks_.size(); ++i) {
      const ParameterBlock& blk = blocks[active_blocks_[i]];
      std::memcpy(s.params.data() + blk.offset, parameters[i], sizeof(double) * static_cast<std::size_t>(blk.size));
    }
    // Only the columns asked for: constant blocks get a null pointer from Ceres, and a solver
    // passes only the ranges it shows (in a stage that holds the body, the face and hand terms
    // skip the body's columns entirely).
    std::vector<int>& wanted = s.wanted_blocks;  // positions in active_blocks_
    std::vector<int>& columns = s.columns;       // model parameter indices, ascending
    wanted.clear();
    columns.clear();
    if (jacobians != nullptr) {
      for (std::size_t i = 0; i < active_blocks_.size(); ++i) {
        if (jacobians[i] == nullptr || ranges[i].empty()) continue;
        wanted.push_back(static_cast<int>(i));
        const ParameterBlock& blk = blocks[active_blocks_[i]];
        for (const auto& r : ranges[i]) {
          if (r.first < 0 || r.second > blk.size || r.first >= r.second) throw std::invalid_argument("ranges: outside the block");
          for (int c = r.first; c < r.second; ++c) columns.push_back(blk.offset + c);
        }
      }
    }
    const bool with_jacobian = !columns.empty();
    const int num_compact = static_cast<int>(columns.size());
    const std::size_t n = points_.size();
    scratch_data(s.positions, 3 * n);  // evaluate_columns writes every position and Jacobian entry
    if (with_jacobian) {
      scratch_data(s.model_jacobian, 3 * n * static_cast<std::size_t>(num_compact));
      s.values.resize(pattern_.columns.size());
    }
    model_->evaluate_columns(s.params.data(), points_, columns, s.positions.data(),
                             with_jacobian ? s.model_jacobian.data() : nullptr);
    error(s.positions.data(), residuals, with_jacobian ? s.values.data() : nullptr);
    if (!with_jacobian) return true;

    // Chain rule, a row at a time over all compact columns (one long multiply-add per entry,
    // not one per range: the ranges are often a few columns wide),
    //   row[c] = sum_e value_e * dp[col_e, c],
    // then copied out range by range: J_b[r, range] = row[offset of the range ..].
    const int rows = pattern_.num_rows();
    const double* dp = s.model_jacobian.data();
    std::vector<double>& row = s.row;
    row.resize(num_compact);
    for (int r = 0; r < rows; ++r) {
      std::fill(row.begin(), row.end(), 0.0);
      for (int e = pattern_.row_begin[r]; e < pattern_.row_begin[r + 1]; ++e) {
        const double v = s.values[e];
        if (v == 0.0) continue;
        axpy(row.data(), dp + static_cast<std::size_t>(pattern_.columns[e]) * num_compact, v, num_compact);
      }
      int offset = 0;
      for (int i : wanted) {
        double* jb = jacobians[i] + static_cast<std::size_t>(r) * blocks[active_blocks_[i]].size;
        for (const auto& range : ranges[i]) {
          const int width = range.second - range.first;
          std::copy(row.data() + offset, row.data() + offset + width, jb + range.first);
          offset += width;
        }
      }
    }
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

std::vector<std::vector<char>> SkinnedErrorFunction::columns_moving() const {
  const std::vector<ParameterBlock>& blocks = model_->blocks();
  SkinnedPoints::ColumnMask any((static_cast<std::size_t>(model_->num_params()) + 63) / 64, 0);
  for (const SkinnedPoints::ColumnMask* mask : model_->column_masks(points_)) {
    for (std::size_t w = 0; w < any.size(); ++w) any[w] |= (*mask)[w];
  }
  std::vector<std::vector<char>> used(active_blocks_.size());
  for (std::size_t i = 0; i < active_blocks_.size(); ++i) {
    const ParameterBlock& blk = blocks[active_blocks_[i]];
    used[i].resize(blk.size);
    for (int k = 0; k < blk.size; ++k) {
      const int c = blk.offset + k;
      used[i][k] = static_cast<char>((any[static_cast<std::size_t>(c) / 64] >> (c % 64)) & 1u);
    }
  }
  return used;
}

void SkinnedErrorFunction::evaluate_full(const double* params, double* residuals,
                                         double* jacobian) const {
  std::vector<double> model_jacobian;
  std::vector<double> values;
  evaluate_points(params, residuals, jacobian != nullptr, model_jacobian, values);
  if (jacobian == nullptr) return;
  const int rows = pattern_.num_rows();
  const int num_params = model_->num_params();
  std::fill(jacobian, jacobian + static_cast<std::size_t>(rows) * num_params, 0.0);
  for (int r = 0; r < rows; ++r) {
    for (int e = pattern_.row_begin[r]; e < pattern_.row_begin[r + 1]; ++e) {
      axpy(jacobian + static_cast<std::size_t>(r) * num_params,
           model_jacobian.data() + static_cast<std::size_t>(pattern_.columns[e]) * num_params,
           values[e], num_params);
    }
  }
}

}  // namespace tc
