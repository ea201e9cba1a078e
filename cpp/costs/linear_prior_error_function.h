// A prior that is linear in one parameter block: residual = weight * A x,
// with A a small sparse matrix given as rows of (column, value). Used for
// couplings such as "a finger's last joint bends about 2/3 as much as its
// middle joint", the way real fingers move.
#pragma once

#include <utility>
#include <vector>

#include <ceres/cost_function.h>

#include "costs/row_support.h"

namespace tc {

class LinearPriorErrorFunction final : public ceres::CostFunction, public RowSupport {
 public:
  using Row = std::vector<std::pair<int, double>>;
  LinearPriorErrorFunction(int block_size, std::vector<Row> rows, double weight);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;
  void row_components(int row, std::vector<int>* components) const override;

 private:
  int block_size_;
  std::vector<Row> rows_;
  double weight_;
};

}  // namespace tc
