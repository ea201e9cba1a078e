// The shared base of every residual that lives on posed model points
// (keypoints, seams, ...). A derived error function only states which points
// it touches and supplies its local error e(p) with de/dp; this base poses
// those points through tc::SkinnedPoints and chains
//     d e / d params = (d e / d p) (d p / d params)
// into the Jacobian blocks Ceres asks for.
//
// Parameter blocks are the model's blocks (SkinnedPoints::blocks()), all of
// them and in order, so a solver can hold any of them constant; nothing here
// assumes a particular block layout.
//
// d e / d p is sparse, in a fixed pattern (CSR over residual rows) that the
// derived class declares once: column 3 i + c of a row is coordinate c of the
// i-th entry of points(). The chain rule then costs one length-|block| axpy
// per pattern entry and requested block, instead of a dense product with the
// (3n x P) model Jacobian.
#pragma once

#include <ceres/cost_function.h>

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "model/skinned_points.h"

namespace tc {

/// Sparsity of d residuals / d positions: row r owns
/// columns[row_begin[r] .. row_begin[r + 1]); a column is 3 * local point + coordinate.
struct PositionJacobianPattern {
  std::vector<int> row_begin{0};
  std::vector<int> columns;

  int num_rows() const { return static_cast<int>(row_begin.size()) - 1; }
  int num_entries() const { return static_cast<int>(columns.size()); }
  /// Appends one row with the given columns.
  void add_row(const std::vector<int>& row_columns);
  /// A dense (rows x 3 num_points) pattern, for small error functions.
  static PositionJacobianPattern dense(int rows, int num_points);
};

class SkinnedErrorFunction : public ceres::CostFunction {
 public:
  const SkinnedPoints& model() const { return *model_; }
  const std::shared_ptr<const SkinnedPoints>& shared_model() const { return model_; }
  /// The model points this error touches (ids of SkinnedPoints, in the
  /// order the derived error function indexes them).
  const std::vector<std::int32_t>& points() const { return points_; }
  const PositionJacobianPattern& pattern() const { return pattern_; }
  /// Model block indices that are this cost's parameter blocks, in order.
  const std::vector<int>& active_blocks() const { return active_blocks_; }

  /// Per active block, which of its columns can move any of points() (1) and
  /// which cannot (0): joints outside the points' chains, blendshapes that are
  /// zero there: the model's cached column masks of points()
  /// (SkinnedPoints::column_masks); a solver uses it to give Ceres only the
  /// pieces of a block this cost depends on.
  std::vector<std::vector<char>> columns_moving() const;

  /// Ceres entry point. Blocks whose jacobian pointer is null (constant
  /// blocks) are skipped; with jacobians == nullptr no Jacobian is computed
  /// at all. Returns false (Ceres rejects the step) if the model throws.
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const final;

  /// Column ranges [begin, end) of one block, ascending and disjoint.
  using ColumnRanges = std::vector<std::pair<int, int>>;
  /// Evaluate() writing only some Jacobian columns: for active block i with
  /// jacobians[i] set, the columns in ranges[i] (the rest of that block's
  /// Jacobian is left as it was). A solver that shows Ceres pieces of a block
  /// skips the columns it holds (110 of 150 face identity components).
  bool evaluate_ranges(double const* const* parameters, double* residuals, double** jacobians,
                       const std::vector<ColumnRanges>& ranges) const;

  /// Same as Evaluate() but from the full parameter vector (num_params()
  /// entries); `jacobian` (num_residuals x P row-major) may be null.
  void evaluate_full(const double* params, double* residuals, double* jacobian) const;

 protected:
  explicit SkinnedErrorFunction(std::shared_ptr<const SkinnedPoints> model);

  /// Called once by the derived constructor: the points, the residual count
  /// and the sparsity of de/dp (pattern.num_rows() == num_residuals; every
  /// column < 3 points.size()). Throws std::invalid_argument.
  void set_points(std::vector<std::int32_t> points, PositionJacobianPattern pattern);

  /// The local error. `positions` holds points() posed, n x 3 row-major.
  /// Writes num_residuals() residuals and, when `jacobian_values` is not null,
  /// one value per pattern entry (in pattern order).
  virtual void error(const double* positions, double* residuals,
                     double* jacobian_values) const = 0;

 private:
  void evaluate_points(const double* params, double* residuals, bool with_jacobian,
                       std::vector<double>& model_jacobian, std::vector<double>& values) const;

  std::shared_ptr<const SkinnedPoints> model_;
  std::vector<std::int32_t> points_;
  PositionJacobianPattern pattern_;
  std::vector<int> active_blocks_;
};

}  // namespace tc
