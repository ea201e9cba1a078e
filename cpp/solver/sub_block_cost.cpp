#include "solver/sub_block_cost.h"

#include "costs/skinned_error_function.h"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <stdexcept>
#include <string>

namespace tc {
namespace {

struct Scratch {
  std::vector<double> values;
  std::vector<double> jacobian;
  std::vector<const double*> blocks;
  std::vector<double*> jacobians;
  std::vector<double> residuals;
  std::vector<std::vector<std::pair<int, int>>> ranges;
};

Scratch& thread_scratch() {
  thread_local Scratch scratch;
  return scratch;
}

/// The last full evaluation of a wrapped cost split into row groups, per thread.
struct RowGroupMemo {
  std::uint64_t id = 0;
  std::vector<double> values;  // the wrapped blocks, concatenated
  bool has_jacobian = false;
  std::vector<double> residuals, jacobian;
  std::vector<double*> blocks;  // into `jacobian`, one per wrapped block
};

RowGroupMemo& thread_memo() {
  thread_local RowGroupMemo memo;
  return memo;
}

}  // namespace

SubBlockCost::SubBlockCost(const ceres::CostFunction* cost, std::vector<std::vector<BlockPiece>> pieces)
    : cost_(cost), pieces_(std::move(pieces)) {
  if (cost_ == nullptr) throw std::invalid_argument("cost: null");
  skinned_ = dynamic_cast<const SkinnedErrorFunction*>(cost_);
  const std::vector<int>& sizes = cost_->parameter_block_sizes();
  if (pieces_.size() != sizes.size()) {
    throw std::invalid_argument("pieces: one list per block of the cost (" + std::to_string(sizes.size()) +
                                "), got " + std::to_string(pieces_.size()));
  }
  set_num_residuals(cost_->num_residuals());
  for (std::size_t i = 0; i < sizes.size(); ++i) {
    block_start_.push_back(packed_size_);
    int end = 0;
    for (const BlockPiece& p : pieces_[i]) {
      if (p.size <= 0 || p.begin < end || p.begin + p.size > sizes[i]) {
        throw std::invalid_argument("pieces of block " + std::to_string(i) + ": must be ascending, disjoint and inside it");
      }
      end = p.begin + p.size;
      mutable_parameter_block_sizes()->push_back(p.size);
    }
    packed_size_ += sizes[i];
  }
  if (parameter_block_sizes().empty()) throw std::invalid_argument("pieces: the cost would have no parameters");
}

std::uint64_t SubBlockCost::next_row_group_id() {
  static std::atomic<std::uint64_t> next{1};
  return next.fetch_add(1);
}

SubBlockCost::SubBlockCost(const ceres::CostFunction* cost, std::vector<std::vector<BlockPiece>> pieces,
                           std::vector<int> rows, std::uint64_t group_id)
    : SubBlockCost(cost, std::move(pieces)) {
  group_id_ = group_id;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (rows[i] < 0 || rows[i] >= cost_->num_residuals() || (i > 0 && rows[i] <= rows[i - 1])) {
      throw std::invalid_argument("rows: must be ascending, distinct and below the cost's " +
                                  std::to_string(cost_->num_residuals()) + " residuals");
    }
  }
  if (rows.empty()) throw std::invalid_argument("rows: none chosen");
  rows_ = std::move(rows);
  set_num_residuals(static_cast<int>(rows_.size()));
}

void SubBlockCost::set_block_values(std::vector<const double*> blocks) {
  if (blocks.size() != cost_->parameter_block_sizes().size()) {
    throw std::invalid_argument("block values: one pointer per block of the cost");
  }
  block_values_ = std::move(blocks);
}

bool SubBlockCost::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  Scratch& s = thread_scratch();
  const std::vector<int>& sizes = cost_->parameter_block_sizes();
  const int rows = cost_->num_residuals();  // of the wrapped cost
  s.blocks.resize(sizes.size());
  // The wrapped cost's blocks: the solver's own vector when Ceres' values of the pieces match it
  // (set_block_values), else the pieces with zeros elsewhere (they cannot change its value).
  bool shared = !block_values_.empty();
  int k = 0;
  for (std::size_t i = 0; i < sizes.size() && shared; ++i) {
    for (const BlockPiece& p : pieces_[i]) {
      shared = shared && std::memcmp(block_values_[i] + p.begin, parameters[k], sizeof(double) * static_cast<std::size_t>(p.size)) == 0;
      ++k;
    }
  }
  if (shared) {
    for (std::size_t i = 0; i < sizes.size(); ++i) s.blocks[i] = block_values_[i];
  } else {
    s.values.assign(packed_size_, 0.0);
    k = 0;
    for (std::size_t i = 0; i < sizes.size(); ++i) {
      double* block = s.values.data() + block_start_[i];
      s.blocks[i] = block;
      for (const BlockPiece& p : pieces_[i]) {
        std::memcpy(block + p.begin, parameters[k++], sizeof(double) * static_cast<std::size_t>(p.size));
      }
    }
  }
  // The column ranges Ceres wants Jacobians for, per wrapped block (neighbouring pieces merged).
  s.ranges.resize(sizes.size());
  bool any_jacobian = false;
  k = 0;
  for (std::size_t i = 0; i < sizes.size(); ++i) {
    s.ranges[i].clear();
    for (const BlockPiece& p : pieces_[i]) {
      if (jacobians != nullptr && jacobians[k] != nullptr) {
        any_jacobian = true;
        if (!s.ranges[i].empty() && s.ranges[i].back().second == p.begin) {
          s.ranges[i].back().second = p.begin + p.size;
        } else {
          s.ranges[i].emplace_back(p.begin, p.begin + p.size);
        }
      }
      ++k;
    }
  }
  s.jacobians.assign(sizes.size(), nullptr);
  if (any_jacobian) {
    s.jacobian.resize(static_cast<std::size_t>(rows) * packed_size_);
    for (std::size_t i = 0; i < sizes.size(); ++i) {
      if (!s.ranges[i].empty()) s.jacobians[i] = s.jacobian.data() + static_cast<std::size_t>(rows) * block_start_[i];
    }
  }
  double* all_residuals = residuals;
  if (!rows_.empty()) {
    s.residuals.resize(rows);
    all_residuals = s.residuals.data();
  }
  double** wrapped_jacobians = any_jacobian ? s.jacobians.data() : nullptr;
  const double* jacobian_base = s.jacobian.data();  // the wrapped blocks' Jacobians, packed
  if (group_id_ != 0 && skinned_ == nullptr) {
    // One row group of a split prior: the whole prior is evaluated once per point and thread.
    RowGroupMemo& m = thread_memo();
    bool hit = m.id == group_id_ && (m.has_jacobian || !any_jacobian);
    for (std::size_t i = 0, at = 0; i < sizes.size() && hit; at += sizes[i], ++i) {
      hit = std::memcmp(m.values.data() + at, s.blocks[i], sizeof(double) * static_cast<std::size_t>(sizes[i])) == 0;
    }
    if (!hit) {
      m.id = 0;
      m.values.clear();
      for (std::size_t i = 0; i < sizes.size(); ++i) m.values.insert(m.values.end(), s.blocks[i], s.blocks[i] + sizes[i]);
      m.residuals.resize(rows);
      m.has_jacobian = any_jacobian;
      if (any_jacobian) {
        m.jacobian.resize(static_cast<std::size_t>(rows) * packed_size_);
        m.blocks.resize(sizes.size());
        for (std::size_t i = 0; i < sizes.size(); ++i) m.blocks[i] = m.jacobian.data() + static_cast<std::size_t>(rows) * block_start_[i];
      }
      if (!cost_->Evaluate(s.blocks.data(), m.residuals.data(), any_jacobian ? m.blocks.data() : nullptr)) return false;
      m.id = group_id_;
    }
    all_residuals = m.residuals.data();
    jacobian_base = m.jacobian.data();
  } else {
    const bool ok = skinned_ != nullptr && any_jacobian
                        ? skinned_->evaluate_ranges(s.blocks.data(), all_residuals, wrapped_jacobians, s.ranges)
                        : cost_->Evaluate(s.blocks.data(), all_residuals, wrapped_jacobians);
    if (!ok) return false;
  }
  for (std::size_t r = 0; r < rows_.size(); ++r) residuals[r] = all_residuals[rows_[r]];
  if (!any_jacobian) return true;
  const std::size_t shown_rows = rows_.empty() ? static_cast<std::size_t>(rows) : rows_.size();
  k = 0;
  for (std::size_t i = 0; i < sizes.size(); ++i) {
    for (const BlockPiece& p : pieces_[i]) {
      double* dst = jacobians[k++];
      if (dst == nullptr) continue;
      const double* src = jacobian_base + static_cast<std::size_t>(rows) * block_start_[i];
      for (std::size_t r = 0; r < shown_rows; ++r) {
        const std::size_t from = rows_.empty() ? r : static_cast<std::size_t>(rows_[r]);
        std::memcpy(dst + r * p.size, src + from * sizes[i] + p.begin, sizeof(double) * static_cast<std::size_t>(p.size));
      }
    }
  }
  return true;
}

}  // namespace tc
