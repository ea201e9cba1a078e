// A cost shown to Ceres over pieces of the model's parameter blocks.
//
// FrameSolver cuts each model block into pieces (the joints of a pose block,
// the free and held ranges of the stages) and gives each cost only the pieces
// that can move it: a face landmark then spans the joints of the spine and
// neck, not all 22 of the body, and Ceres' normal equations shrink to match.
// The wrapped cost still sees whole blocks: pieces it does not depend on are
// passed as zeros (they cannot change its value), and its block Jacobians are
// copied, column range by column range, into the pieces Ceres asks for.
// A wrapped SkinnedErrorFunction computes only the columns of the pieces
// whose Jacobians Ceres asks for (held pieces and columns outside every
// piece are skipped). Optionally only some of its residual rows are shown (a prior over a whole
// pose block split into one residual block per joint it constrains).
#pragma once

#include <ceres/cost_function.h>

#include <cstdint>
#include <vector>

namespace tc {

class SkinnedErrorFunction;

/// Components [begin, begin + size) of one block of the wrapped cost.
struct BlockPiece {
  int begin = 0;
  int size = 0;
};

class SubBlockCost final : public ceres::CostFunction {
 public:
  /// `pieces[i]`: the pieces of the wrapped cost's block i that Ceres sees,
  /// ascending and disjoint (may be empty); Ceres' parameter blocks are all of
  /// them, block after block. The wrapped cost must outlive this one.
  SubBlockCost(const ceres::CostFunction* cost, std::vector<std::vector<BlockPiece>> pieces);
  /// Only the wrapped cost's residuals `rows` (ascending, distinct), in that order. The row
  /// groups of one wrapped cost share a `group_id` (unique, e.g. from next_row_group_id()): they
  /// are evaluated one after another at the same point, so the first evaluates the wrapped cost
  /// and the others reuse that (per thread; 0: no reuse). The wrapped cost must then be a pure
  /// function of its parameters (the priors are). Where Ceres reorders residual blocks (Schur
  /// solvers) or splits them over threads, fewer evaluations are shared; results stay the same.
  SubBlockCost(const ceres::CostFunction* cost, std::vector<std::vector<BlockPiece>> pieces, std::vector<int> rows,
               std::uint64_t group_id = 0);
  static std::uint64_t next_row_group_id();

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

  /// Where the wrapped cost's whole blocks live in the solver's parameter vector. With an
  /// evaluation callback on the problem, Ceres copies each evaluation point there first; the
  /// wrapped cost is then evaluated on those blocks (every residual block of an evaluation sees
  /// the same full vector, so the model's kinematics cache serves them all) whenever Ceres'
  /// values of the shown pieces match them, and on the pieces alone (others zero) otherwise.
  void set_block_values(std::vector<const double*> blocks);

 private:
  struct Scratch;  // per-thread buffers of one evaluation
  // Whether Ceres' values of every shown piece equal the solver's vector (set_block_values).
  bool shows_block_values(double const* const* parameters) const;
  // The wrapped cost's whole blocks: the solver's vector when it is shown, else the pieces with zeros.
  void gather_blocks(double const* const* parameters, Scratch* s) const;
  // The column ranges Ceres wants per wrapped block (neighbouring pieces merged); false: none.
  bool wanted_ranges(double** jacobians, Scratch* s) const;
  // The wrapped cost's block Jacobians, packed, where some of their columns are wanted.
  void point_jacobians(bool any_jacobian, Scratch* s) const;
  // The wrapped cost at the gathered blocks (a skinned one over the wanted ranges only).
  bool evaluate_wrapped(double* residuals, bool any_jacobian, Scratch* s, const double** all_residuals,
                        const double** jacobian_base) const;
  // One row group of a split prior: the whole prior, evaluated once per point and thread.
  bool evaluate_row_group(const Scratch& s, bool any_jacobian, const double** all_residuals,
                          const double** jacobian_base) const;
  // The shown rows of the wanted pieces' columns, into Ceres' Jacobians.
  void copy_jacobians(const double* jacobian_base, double** jacobians) const;

  const ceres::CostFunction* cost_;
  const SkinnedErrorFunction* skinned_ = nullptr;  // cost_, when it is one
  std::vector<std::vector<BlockPiece>> pieces_;
  std::vector<int> rows_;  // empty: every row
  std::uint64_t group_id_ = 0;
  std::vector<const double*> block_values_;  // empty: not set
  std::vector<int> block_start_;  // offset of each wrapped block in one packed vector
  int packed_size_ = 0;
};

}  // namespace tc
