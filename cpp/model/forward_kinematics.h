// Forward kinematics of the joint tree (docs/DESIGN.md, "FK"), and the
// per-joint quantities the analytic Jacobians of skinning are built from.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "model/lbs_model.h"

namespace tc {

/// World state of every joint for one set of parameters.
struct KinematicState {
  // Always filled (one entry per joint).
  std::vector<Eigen::Matrix3d> rotations;       // R_j, world orientation of joint frame j
  std::vector<Eigen::Vector3d> positions;       // c_j, world position of joint j
  std::vector<Eigen::Vector3d> rest_positions;  // J_j = J0_j + JB_j phi (identity applied)

  // Filled only when derivatives were requested.
  bool has_derivatives = false;
  /// W_j = R_parent(j) J_l(theta_j) (W_0 = J_l(theta_0)): a point p rigidly
  /// attached below joint j moves as dp/dtheta_j = -[p - c_j]_x W_j.
  std::vector<Eigen::Matrix3d> pose_axes;
  /// dc_j/dphi, (3J, K) row-major: rows 3j..3j+2 belong to joint j.
  RowMatrixXd position_identity_jacobian;
  /// D_j = dc_j/dphi - R_j JB_j, (3J, K): the identity derivative of the
  /// translation part of joint j's skinning transform.
  RowMatrixXd skinning_identity_offset;

  /// 4x4 world transform of joint frame j: [R_j c_j; 0 1].
  Eigen::Matrix4d world_transform(int joint) const;
};

/// Runs forward kinematics. Uses params.pose, params.identity and
/// params.translation (the expression does not move joints). Validates the
/// parameters (std::invalid_argument naming the field). With derivatives,
/// `identity_columns` (>= 0) forms the identity derivatives of only the first
/// that many components (the others are zero): a fit that holds the identity,
/// or frees its first components, does not pay for the rest.
KinematicState forward_kinematics(const LbsModel& model, const ModelParameters& params,
                                  bool with_derivatives, int identity_columns = -1);

}  // namespace tc
