// Forward kinematics: a hand-computed chain and the derivative quantities.
#include <cmath>
#include <random>

#include "model/forward_kinematics.h"
#include "model/rotation.h"
#include "random_model.h"
#include "test_harness.h"

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Two joints: root at the origin, child one metre along +X; one vertex at
/// (2, 0, 0) fully bound to the child.
tc::LbsModel two_joint_chain() {
  tc::LbsModel m;
  m.vertices.resize(1, 3);
  m.vertices << 2, 0, 0;
  m.faces.resize(0, 3);
  m.parents.resize(2);
  m.parents << -1, 0;
  m.joints.resize(2, 3);
  m.joints << 0, 0, 0, 1, 0, 0;
  m.skin_indptr.resize(2);
  m.skin_indptr << 0, 1;
  m.skin_joints.resize(1);
  m.skin_joints << 1;
  m.skin_weights.resize(1);
  m.skin_weights << 1.0;
  m.identity_basis.resize(3, 1);
  m.identity_basis << 0, 0, 0;
  m.identity_joint_basis.resize(6, 1);
  m.identity_joint_basis << 0, 0, 0, 1, 0, 0;  // identity lengthens the bone along X
  m.expression_basis.resize(3, 0);
  m.validate();
  return m;
}

TC_TEST(two_joint_chain_matches_hand_computation) {
  const tc::LbsModel m = two_joint_chain();
  tc::ModelParameters p = tc::ModelParameters::zeros(m);
  p.pose << 0, 0, kPi / 2, 0, 0, kPi / 2;  // root and child each turn 90 degrees about Z
  p.translation << 1, 2, 3;
  const tc::KinematicState s = tc::forward_kinematics(m, p, false);
  // R0 = Rz(90): c0 = t. R1 = Rz(180): c1 = c0 + Rz(90) (1,0,0) = (1, 3, 3).
  TC_CHECK_LE((s.positions[0] - Eigen::Vector3d(1, 2, 3)).norm(), 1e-15);
  TC_CHECK_LE((s.positions[1] - Eigen::Vector3d(1, 3, 3)).norm(), 1e-15);
  Eigen::Matrix3d rz180;
  rz180 << -1, 0, 0, 0, -1, 0, 0, 0, 1;
  TC_CHECK_LE((s.rotations[1] - rz180).cwiseAbs().maxCoeff(), 1e-15);
  const Eigen::Matrix4d t1 = s.world_transform(1);
  TC_CHECK_LE((t1.topLeftCorner<3, 3>() - rz180).cwiseAbs().maxCoeff(), 1e-15);
  TC_CHECK_LE((t1.topRightCorner<3, 1>() - Eigen::Vector3d(1, 3, 3)).norm(), 1e-15);
  TC_CHECK(t1(3, 3) == 1.0 && t1(3, 0) == 0.0);

  // Identity phi = 0.5 lengthens the bone to 1.5: c1 = (1, 2, 3) + Rz(90) (1.5, 0, 0).
  p.identity << 0.5;
  const tc::KinematicState s2 = tc::forward_kinematics(m, p, true);
  TC_CHECK_LE((s2.positions[1] - Eigen::Vector3d(1, 3.5, 3)).norm(), 1e-15);
  // dc1/dphi = Rz(90) (1, 0, 0) = (0, 1, 0).
  TC_CHECK_LE((s2.position_identity_jacobian.middleRows<3>(3).col(0) - Eigen::Vector3d(0, 1, 0)).norm(),
              1e-15);
}

TC_TEST(rest_pose_puts_joints_at_rest_positions_plus_translation) {
  const tc::LbsModel m = tc_test::make_random_model({}, 3);
  std::mt19937 rng(1);
  tc::ModelParameters p = tc_test::random_parameters(m, 0.0, rng);
  const tc::KinematicState s = tc::forward_kinematics(m, p, false);
  for (int j = 0; j < m.num_joints(); ++j) {
    const Eigen::Vector3d rest =
        m.joints.row(j).transpose() + m.identity_joint_basis.middleRows<3>(3 * j) * p.identity;
    TC_CHECK_LE((s.positions[j] - rest - p.translation).norm(), 1e-15);
    TC_CHECK(s.rotations[j] == Eigen::Matrix3d::Identity());
  }
}

TC_TEST(pose_axes_give_joint_position_derivatives) {
  // For a joint d below joint a: dc_d/dtheta_a = -[c_d - c_a]_x W_a.
  const tc::LbsModel m = tc_test::make_random_model({}, 5);
  std::mt19937 rng(2);
  const double h = 1e-6;
  for (double scale : {1e-7, 0.6, 1.5}) {
    const tc::ModelParameters p = tc_test::random_parameters(m, scale, rng);
    const tc::KinematicState s = tc::forward_kinematics(m, p, true);
    for (int d = 0; d < m.num_joints(); ++d) {
      for (int a = d; a >= 0; a = m.parents[a]) {
        const Eigen::Matrix3d analytic = -tc::skew(s.positions[d] - s.positions[a]) * s.pose_axes[a];
        for (int c = 0; c < 3; ++c) {
          tc::ModelParameters plus = p, minus = p;
          plus.pose[3 * a + c] += h;
          minus.pose[3 * a + c] -= h;
          const Eigen::Vector3d numeric = (tc::forward_kinematics(m, plus, false).positions[d] -
                                           tc::forward_kinematics(m, minus, false).positions[d]) /
                                          (2 * h);
          TC_CHECK_LE((numeric - analytic.col(c)).norm(), 1e-6 * std::max(numeric.norm(), 1e-3));
        }
      }
    }
  }
}

TC_TEST(identity_derivatives_of_joint_positions_match_finite_differences) {
  const tc::LbsModel m = tc_test::make_random_model({}, 11);
  std::mt19937 rng(4);
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.8, rng);
  const tc::KinematicState s = tc::forward_kinematics(m, p, true);
  const double h = 1e-5;
  for (int k = 0; k < m.num_identity(); ++k) {
    tc::ModelParameters plus = p, minus = p;
    plus.identity[k] += h;
    minus.identity[k] -= h;
    const tc::KinematicState sp = tc::forward_kinematics(m, plus, false);
    const tc::KinematicState sm = tc::forward_kinematics(m, minus, false);
    for (int j = 0; j < m.num_joints(); ++j) {
      const Eigen::Vector3d numeric = (sp.positions[j] - sm.positions[j]) / (2 * h);
      const Eigen::Vector3d analytic = s.position_identity_jacobian.middleRows<3>(3 * j).col(k);
      TC_CHECK_LE((numeric - analytic).norm(), 1e-9);
    }
  }
}

TC_TEST(forward_kinematics_rejects_bad_parameters) {
  const tc::LbsModel m = tc_test::make_random_model({}, 3);
  tc::ModelParameters p = tc::ModelParameters::zeros(m);
  p.pose.resize(3 * m.num_joints() - 3);
  TC_CHECK_THROWS(tc::forward_kinematics(m, p, false), std::invalid_argument, "pose: expected 24");
  p = tc::ModelParameters::zeros(m);
  p.identity[2] = std::nan("");
  TC_CHECK_THROWS(tc::forward_kinematics(m, p, false), std::invalid_argument, "identity: ");
  p = tc::ModelParameters::zeros(m);
  p.translation[1] = INFINITY;
  TC_CHECK_THROWS(tc::forward_kinematics(m, p, false), std::invalid_argument, "translation: ");
  p = tc::ModelParameters::zeros(m);
  p.expression.resize(1);
  TC_CHECK_THROWS(tc::forward_kinematics(m, p, false), std::invalid_argument, "expression: ");
}

}  // namespace
