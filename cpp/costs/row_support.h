// What a parameter-space prior tells the solver about its rows without being evaluated: which
// components of its one parameter block each residual row depends on. The solver shows a prior
// to Ceres as row groups over only the pieces they touch (parameter_pieces.cpp, split_prior_rows);
// a prior that says this is not probed for it (docs/solver.md).
#pragma once

#include <vector>

namespace tc {

class RowSupport {
 public:
  virtual ~RowSupport() = default;
  /// Appends to `components` the block components residual row `row` depends on.
  virtual void row_components(int row, std::vector<int>* components) const = 0;
};

}  // namespace tc
