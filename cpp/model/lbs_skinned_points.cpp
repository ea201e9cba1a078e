#include "model/lbs_skinned_points.h"

#include <stdexcept>

#include "model/forward_kinematics.h"
#include "model/skinning.h"

namespace tc {

LbsSkinnedPoints::LbsSkinnedPoints(std::shared_ptr<const LbsModel> model, int threads)
    : model_(std::move(model)), threads_(threads < 1 ? 1 : threads) {
  if (!model_) throw std::invalid_argument("model: null");
  model_->validate();
  const LbsModel& m = *model_;
  auto add = [this](const char* name, int offset, int size) {
    if (size > 0) blocks_.push_back(ParameterBlock{name, offset, size});
  };
  add("pose", m.pose_offset(), 3 * m.num_joints());
  add("identity", m.identity_offset(), m.num_identity());
  add("expression", m.expression_offset(), m.num_expressions());
  add("translation", m.translation_offset(), 3);
}

LbsSkinnedPoints::LbsSkinnedPoints(const LbsModel& model, int threads)
    : LbsSkinnedPoints(std::make_shared<const LbsModel>(model), threads) {}

void LbsSkinnedPoints::evaluate(const double* params, const std::vector<std::int32_t>& point_ids,
                                double* positions, double* jacobian) const {
  const LbsModel& m = *model_;
  const VertexSelection selection = VertexSelection::of(point_ids);
  validate_vertex_selection(m, selection);
  ModelParameters p;
  p.pose = Eigen::Map<const Eigen::VectorXd>(params + m.pose_offset(), 3 * m.num_joints());
  p.identity = Eigen::Map<const Eigen::VectorXd>(params + m.identity_offset(), m.num_identity());
  p.expression =
      Eigen::Map<const Eigen::VectorXd>(params + m.expression_offset(), m.num_expressions());
  p.translation = Eigen::Map<const Eigen::Vector3d>(params + m.translation_offset());
  const KinematicState state = forward_kinematics(m, p, jacobian != nullptr);
  if (jacobian != nullptr) {
    skin_vertices_with_jacobian_into(m, state, p, selection, positions, jacobian, threads_);
  } else {
    skin_vertices_into(m, state, p, selection, positions, threads_);
  }
}

}  // namespace tc
