// Seams: pairs of points of one model that should coincide (for the
// stitched model, a body vertex and the part vertex that replaces it).
// Residual of pair s: sqrt(weight * w_s) (p_a - p_b), 3 per pair.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "costs/skinned_error_function.h"

namespace tc {

struct SeamPair {
  std::int32_t a = 0;
  std::int32_t b = 0;
  double weight = 1.0;
};

class SeamErrorFunction final : public SkinnedErrorFunction {
 public:
  /// Throws std::invalid_argument on bad ids or a negative / non-finite weight.
  SeamErrorFunction(std::shared_ptr<const SkinnedPoints> model, std::vector<SeamPair> pairs,
                    double weight = 1.0);

  const std::vector<SeamPair>& pairs() const { return pairs_; }
  double weight() const { return weight_; }
  /// |p_a - p_b| per pair, metres, at the full parameter vector.
  std::vector<double> gaps(const double* params) const;

 protected:
  void error(const double* positions, double* residuals, double* jacobian_values) const override;

 private:
  std::vector<SeamPair> pairs_;
  std::vector<int> local_a_, local_b_;
  std::vector<double> sqrt_weight_;
  double weight_;
};

}  // namespace tc
