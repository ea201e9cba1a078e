#include "solver/sub_block_cost.h"

#include "costs/skinned_error_function.h"
#include "util/scratch_buffer.h"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

namespace tc {

/// Per-thread buffers of one evaluation, reused across evaluations.
struct SubBlockCost::Scratch {
  std::vector<double> values;
  std::vector<double> jacobian;
  std::vector<const double*> blocks;
  std::vector<double*> jacobians;
  std::vector<double> residuals;
  std::vector<std::vector<std::pair<int, int>>> ranges;
};

namespace {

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

// Called per residual block and evaluation: the steps only compare and copy, no allocation once warm.
bool SubBlockCost::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  thread_local Scratch s;
  gather_blocks(parameters, &s);
  const bool any_jacobian = wanted_ranges(jacobians, &s);
  point_jacobians(any_jacobian, &s);
  const double* all_residuals = nullptr;  // every row of the wrapped cost
  const double* jacobian_base = nullptr;  // the wrapped blocks' Jacobians, packed
  const bool ok = group_id_ != 0 && skinned_ == nullptr
                      ? evaluate_row_group(s, any_jacobian, &all_residuals, &jacobian_base)
                      : evaluate_wrapped(residuals, any_jacobian, &s, &all_residuals, &jacobian_base);
  if (!ok) return false;
  for (std::size_t r = 0; r < rows_.size(); ++r) residuals[r] = all_residuals[rows_[r]];
  if (any_jacobian) copy_jacobians(jacobian_base, jacobians);
  return true;
}

bool SubBlockCost::shows_block_values(double const* const* parameters) const {
  if (block_values_.empty()) return false;
  int k = 0;
  for (std::size_t i = 0; i < pieces_.size(); ++i) {
    for (const BlockPiece& p : pieces_[i]) {
      if (std::memcmp(block_values_[i] + p.begin, parameters[k], sizeof(double) * static_cast<std::size_t>(p.size)) != 0) {
        return false;
      }
      ++k;
    }
  }
  return true;
}

void SubBlockCost::gather_blocks(double const* const* parameters, Scratch* s) const {
  const std::size_t n = cost_->parameter_block_sizes().size();
  s->blocks.resize(n);
  if (shows_block_values(parameters)) {
    for (std::size_t i = 0; i < n; ++i) s->blocks[i] = block_values_[i];
    return;
  }
  s->values.assign(packed_size_, 0.0);
  int k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double* block = s->values.data() + block_start_[i];
    s->blocks[i] = block;
    for (const BlockPiece& p : pieces_[i]) {
      std::memcpy(block + p.begin, parameters[k++], sizeof(double) * static_cast<std::size_t>(p.size));
    }
  }
}

bool SubBlockCost::wanted_ranges(double** jacobians, Scratch* s) const {
  s->ranges.resize(pieces_.size());
  bool any_jacobian = false;
  int k = 0;
  for (std::size_t i = 0; i < pieces_.size(); ++i) {
    std::vector<std::pair<int, int>>& ranges = s->ranges[i];
    ranges.clear();
    for (const BlockPiece& p : pieces_[i]) {
      if (jacobians != nullptr && jacobians[k] != nullptr) {
        any_jacobian = true;
        if (!ranges.empty() && ranges.back().second == p.begin) {
          ranges.back().second = p.begin + p.size;
        } else {
          ranges.emplace_back(p.begin, p.begin + p.size);
        }
      }
      ++k;
    }
  }
  return any_jacobian;
}

void SubBlockCost::point_jacobians(bool any_jacobian, Scratch* s) const {
  const std::size_t rows = static_cast<std::size_t>(cost_->num_residuals());
  s->jacobians.assign(pieces_.size(), nullptr);
  if (!any_jacobian) return;
  scratch_data(s->jacobian, rows * packed_size_);  // only the wanted ranges are written, and read back
  for (std::size_t i = 0; i < pieces_.size(); ++i) {
    if (!s->ranges[i].empty()) s->jacobians[i] = s->jacobian.data() + rows * block_start_[i];
  }
}

bool SubBlockCost::evaluate_wrapped(double* residuals, bool any_jacobian, Scratch* s, const double** all_residuals,
                                    const double** jacobian_base) const {
  double* out = residuals;
  if (!rows_.empty()) {
    s->residuals.resize(cost_->num_residuals());
    out = s->residuals.data();
  }
  double** wrapped_jacobians = any_jacobian ? s->jacobians.data() : nullptr;
  const bool ok = skinned_ != nullptr && any_jacobian
                      ? skinned_->evaluate_ranges(s->blocks.data(), out, wrapped_jacobians, s->ranges)
                      : cost_->Evaluate(s->blocks.data(), out, wrapped_jacobians);
  *all_residuals = out;
  *jacobian_base = s->jacobian.data();
  return ok;
}

bool SubBlockCost::evaluate_row_group(const Scratch& s, bool any_jacobian, const double** all_residuals,
                                      const double** jacobian_base) const {
  const std::vector<int>& sizes = cost_->parameter_block_sizes();
  const std::size_t rows = static_cast<std::size_t>(cost_->num_residuals());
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
      m.jacobian.resize(rows * packed_size_);
      m.blocks.resize(sizes.size());
      for (std::size_t i = 0; i < sizes.size(); ++i) m.blocks[i] = m.jacobian.data() + rows * block_start_[i];
    }
    if (!cost_->Evaluate(s.blocks.data(), m.residuals.data(), any_jacobian ? m.blocks.data() : nullptr)) return false;
    m.id = group_id_;
  }
  *all_residuals = m.residuals.data();
  *jacobian_base = m.jacobian.data();
  return true;
}

void SubBlockCost::copy_jacobians(const double* jacobian_base, double** jacobians) const {
  const std::vector<int>& sizes = cost_->parameter_block_sizes();
  const std::size_t rows = static_cast<std::size_t>(cost_->num_residuals());
  const std::size_t shown_rows = rows_.empty() ? rows : rows_.size();
  int k = 0;
  for (std::size_t i = 0; i < sizes.size(); ++i) {
    for (const BlockPiece& p : pieces_[i]) {
      double* dst = jacobians[k++];
      if (dst == nullptr) continue;
      const double* src = jacobian_base + rows * block_start_[i];
      for (std::size_t r = 0; r < shown_rows; ++r) {
        const std::size_t from = rows_.empty() ? r : static_cast<std::size_t>(rows_[r]);
        std::memcpy(dst + r * p.size, src + from * sizes[i] + p.begin, sizeof(double) * static_cast<std::size_t>(p.size));
      }
    }
  }
}

}  // namespace tc
