// tc::SkinnedPoints for one tc::LbsModel (a body, face or hand part): the
// points are the model's vertices, the parameter blocks those of
// docs/DESIGN.md in order: "pose" (3J), "identity" (K), "expression" (E),
// "translation" (3). Empty blocks (K = 0 or E = 0) are left out.
#pragma once

#include <memory>
#include <vector>

#include "model/lbs_model.h"
#include "model/skinned_points.h"

namespace tc {

class LbsSkinnedPoints final : public SkinnedPoints {
 public:
  /// Shares the model (validated once here; throws std::invalid_argument).
  /// `threads` is handed to the skinning core (results do not depend on it).
  explicit LbsSkinnedPoints(std::shared_ptr<const LbsModel> model, int threads = 1);
  /// Takes a copy of the model.
  explicit LbsSkinnedPoints(const LbsModel& model, int threads = 1);

  int num_params() const override { return model_->num_params(); }
  const std::vector<ParameterBlock>& blocks() const override { return blocks_; }
  int num_points() const override { return model_->num_vertices(); }
  void evaluate(const double* params, const std::vector<std::int32_t>& point_ids,
                double* positions, double* jacobian) const override;

  const LbsModel& model() const { return *model_; }
  const std::shared_ptr<const LbsModel>& shared_model() const { return model_; }

 private:
  std::shared_ptr<const LbsModel> model_;
  std::vector<ParameterBlock> blocks_;
  int threads_ = 1;
};

}  // namespace tc
