// The one interface the cost layer needs from a model: pose a chosen set of
// points (mesh vertices of a part, of the stitched Frank model, or of Adam)
// and differentiate them with respect to the model's parameter vector.
//
// Residual blocks (cpp/costs/*_error_function) only supply their local error
// and its derivative with respect to the points they touch; one shared base
// chains that through SkinnedPoints::evaluate (skinning and the joint tree).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tc {

/// A named, contiguous range of the parameter vector (e.g. "body_pose").
/// Ceres sees each block as its own parameter block, so a solver stage can
/// hold blocks constant.
struct ParameterBlock {
  std::string name;
  int offset = 0;
  int size = 0;
};

class SkinnedPoints {
 public:
  virtual ~SkinnedPoints() = default;

  /// Length P of the full parameter vector; blocks() tile [0, P) in order.
  virtual int num_params() const = 0;
  virtual const std::vector<ParameterBlock>& blocks() const = 0;
  /// Number of addressable points (vertices); ids are 0..num_points()-1.
  virtual int num_points() const = 0;

  /// Positions of `point_ids` (n x 3 row-major into `positions`) and, when
  /// `jacobian` is not null, d position / d params as (3n x P) row-major
  /// (row 3i + c is d p_i[c] / d params; every entry written). `params` has
  /// num_params() entries. Thread-safe (no mutable state); throws
  /// std::invalid_argument naming the argument on bad ids.
  virtual void evaluate(const double* params, const std::vector<std::int32_t>& point_ids,
                        double* positions, double* jacobian) const = 0;

  /// As evaluate(), but the Jacobian holds only `columns` (ascending indices
  /// into the parameter vector): (3n x columns.size()) row-major. Costs skip
  /// the columns of blocks that cannot move their points, and a solver that
  /// holds most of a block (40 of 150 face identity components free) pays
  /// only for the free ones. The default runs one full evaluate() and gathers
  /// the asked-for columns; models override it to do less work.
  virtual void evaluate_columns(const double* params, const std::vector<std::int32_t>& point_ids,
                                const std::vector<int>& columns, double* positions,
                                double* jacobian) const;

  /// Indices of the blocks that can move any of `point_ids` (sorted). A cost
  /// on those points only needs these blocks, which keeps the problem sparse
  /// (a face landmark does not depend on the fingers). Default: every block.
  virtual std::vector<int> blocks_moving(const std::vector<std::int32_t>& point_ids) const {
    (void)point_ids;
    std::vector<int> all(blocks().size());
    for (std::size_t b = 0; b < all.size(); ++b) all[b] = static_cast<int>(b);
    return all;
  }

  /// One bit per column of the parameter vector for a point: the columns that can move it.
  using ColumnMask = std::vector<std::uint64_t>;
  /// The column masks of `point_ids`: the Jacobian's entries that are zero at two generic
  /// parameter vectors are its structural zeros (joints outside a point's chain, blendshapes that
  /// vanish there). Each point's mask is computed once and kept (thread-safe), so per-frame costs
  /// can ask for it freely. The model must not change afterwards.
  std::vector<const ColumnMask*> column_masks(const std::vector<std::int32_t>& point_ids) const;

 private:
  struct MaskCache;
  static std::shared_ptr<MaskCache> new_mask_cache();
  // Shared by copies (they are the same model).
  std::shared_ptr<MaskCache> mask_cache_ = new_mask_cache();
};

}  // namespace tc
