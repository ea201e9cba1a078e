// A per-frame fit's problem, for either model (Frank, Adam): its terms, its solver options and
// stages, and the blocks some seen keypoint depends on.
#pragma once

#include <set>

#include "solver/frame_solver.h"

namespace tc {

struct FitProblem {
  FrameTerms terms;
  SolverOptions solver;
  std::set<int> seen_blocks;  // model blocks some seen keypoint depends on (the rest are held)
};

}  // namespace tc
