#include "model/forward_kinematics.h"

#include <algorithm>

#include "model/rotation.h"

namespace tc {

Eigen::Matrix4d KinematicState::world_transform(int joint) const {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topLeftCorner<3, 3>() = rotations[joint];
  t.topRightCorner<3, 1>() = positions[joint];
  return t;
}

KinematicState forward_kinematics(const LbsModel& model, const ModelParameters& params,
                                  bool with_derivatives, int identity_columns) {
  params.validate(model);
  const int num_joints = model.num_joints();
  const int k = model.num_identity();
  const int kd = identity_columns < 0 ? k : std::min(identity_columns, k);  // derivative columns formed

  KinematicState state;
  state.rotations.resize(num_joints);
  state.positions.resize(num_joints);
  state.rest_positions.resize(num_joints);

  // Rest joints of this identity: J = J0 + JB phi.
  for (int j = 0; j < num_joints; ++j) {
    Eigen::Vector3d rest = model.joints.row(j).transpose();
    if (k > 0) rest.noalias() += model.identity_joint_basis.middleRows<3>(3 * j) * params.identity;
    state.rest_positions[j] = rest;
  }

  state.has_derivatives = with_derivatives;
  if (with_derivatives) {
    state.pose_axes.resize(num_joints);
    state.position_identity_jacobian.resize(3 * num_joints, k);
    state.skinning_identity_offset.resize(3 * num_joints, k);
    if (kd < k) {
      state.position_identity_jacobian.rightCols(k - kd).setZero();
      state.skinning_identity_offset.rightCols(k - kd).setZero();
    }
  }

  for (int j = 0; j < num_joints; ++j) {
    const Eigen::Vector3d theta = params.pose.segment<3>(3 * j);
    Eigen::Matrix3d local_rotation;
    Eigen::Matrix3d left_jacobian;
    rotation_and_left_jacobian(theta, &local_rotation, with_derivatives ? &left_jacobian : nullptr);

    const int p = model.parents[j];
    if (p < 0) {
      state.rotations[j] = local_rotation;
      state.positions[j] = state.rest_positions[j] + params.translation;
    } else {
      const Eigen::Matrix3d& parent_rotation = state.rotations[p];
      state.rotations[j] = parent_rotation * local_rotation;
      state.positions[j] =
          state.positions[p] + parent_rotation * (state.rest_positions[j] - state.rest_positions[p]);
    }

    if (!with_derivatives) continue;
    state.pose_axes[j] = p < 0 ? left_jacobian : Eigen::Matrix3d(state.rotations[p] * left_jacobian);
    if (kd == 0) continue;
    if (kd == k) {  // every column: the same arithmetic as ever
      auto dc = state.position_identity_jacobian.middleRows<3>(3 * j);
      const auto joint_basis = model.identity_joint_basis.middleRows<3>(3 * j);
      if (p < 0) {
        dc = joint_basis;
      } else {
        dc = state.position_identity_jacobian.middleRows<3>(3 * p);
        dc.noalias() += state.rotations[p] *
                        (joint_basis - model.identity_joint_basis.middleRows<3>(3 * p));
      }
      auto offset = state.skinning_identity_offset.middleRows<3>(3 * j);
      offset = dc;
      offset.noalias() -= state.rotations[j] * joint_basis;
      continue;
    }
    auto dc = state.position_identity_jacobian.block(3 * j, 0, 3, kd);
    const auto joint_basis = model.identity_joint_basis.block(3 * j, 0, 3, kd);
    if (p < 0) {
      dc = joint_basis;
    } else {
      dc = state.position_identity_jacobian.block(3 * p, 0, 3, kd);
      dc.noalias() += state.rotations[p] * (joint_basis - model.identity_joint_basis.block(3 * p, 0, 3, kd));
    }
    auto offset = state.skinning_identity_offset.block(3 * j, 0, 3, kd);
    offset = dc;
    offset.noalias() -= state.rotations[j] * joint_basis;
  }
  return state;
}

}  // namespace tc
