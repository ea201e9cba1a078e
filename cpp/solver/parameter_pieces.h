// Cutting the model's parameter blocks into the pieces Ceres sees, and showing every term of a
// frame only the pieces it depends on (docs/solver.md, "pieces"). Every piece is wholly free or
// wholly held in each stage, and no piece spans columns that different terms use: a face
// landmark then spans the spine and neck, not the legs, and the normal equations stay small.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <ceres/cost_function.h>

#include "costs/keypoint_error_function.h"
#include "model/skinned_points.h"
#include "solver/block_range.h"
#include "solver/sub_block_cost.h"

namespace tc {

/// Components [begin, begin + size) of model block `block`: one Ceres parameter block.
struct Piece {
  int block = 0;
  int begin = 0;
  int size = 0;
};

/// One cost of the frame, with what the stages need to know about it.
struct SolverTerm {
  std::string name;
  std::shared_ptr<ceres::CostFunction> cost;
  std::vector<int> blocks;  // model block indices, in the cost's parameter order
  std::vector<int> rows;    // the rows of `cost` this term shows Ceres (empty: all)
  // What Ceres sees: the cost over the pieces it depends on (indices into the pieces list).
  std::unique_ptr<SubBlockCost> ceres_cost;
  std::vector<int> pieces;
  KeypointErrorFunction* keypoints = nullptr;  // `cost`, for a keypoint term (stage loss scales)
};

/// Cuts the model's blocks at the edges of `cuts` (the ranges stages free or the rigid start
/// rotates) and between columns different terms depend on, and wraps every term over its pieces.
/// A term no column moves gets no pieces and no Ceres cost (it stays out of every stage).
std::vector<Piece> make_pieces(const SkinnedPoints& model, const std::vector<BlockRange>& cuts,
                               std::vector<SolverTerm>* terms);

/// Splits each prior (a one-block cost not on model points) into one residual block per group of
/// rows that constrain the same pieces: as one block, Ceres would multiply all its pieces out
/// against each other. A prior implementing RowSupport names each row's components; for any
/// other, its Jacobian at three probes tells. A row that shows none keeps every piece.
void split_prior_rows(const SkinnedPoints& model, const std::vector<Piece>& pieces, std::vector<SolverTerm>* terms);

}  // namespace tc
