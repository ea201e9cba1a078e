#include "model/keypoint_points.h"

#include <algorithm>
#include <map>

namespace tc {

KeypointPoint keypoint_point(const LbsModel& model, const std::int32_t* ids, const double* weights, int count) {
  const int k = model.num_identity(), e = model.num_expressions();
  std::map<int, double> omega;
  for (int r = 0; r < count; ++r) {
    for (int q = model.skin_indptr[ids[r]]; q < model.skin_indptr[ids[r] + 1]; ++q) {
      omega[model.skin_joints[q]] += weights[r] * model.skin_weights[q];
    }
  }
  KeypointPoint p;
  for (const auto& kv : omega) {
    p.joints.push_back(kv.first);
    p.omega.push_back(kv.second);
  }
  const int n = static_cast<int>(p.joints.size());
  p.rest = RowMatrixX3d::Zero(n, 3);
  p.identity = RowMatrixXd::Zero(3 * n, k);
  p.expression = RowMatrixXd::Zero(3 * n, e);
  for (int r = 0; r < count; ++r) {
    const int v = ids[r];
    for (int q = model.skin_indptr[v]; q < model.skin_indptr[v + 1]; ++q) {
      const int slot = static_cast<int>(std::lower_bound(p.joints.begin(), p.joints.end(), model.skin_joints[q]) -
                                        p.joints.begin());
      const double w = weights[r] * model.skin_weights[q];
      p.rest.row(slot) += w * model.vertices.row(v);
      if (k > 0) p.identity.middleRows<3>(3 * slot) += w * model.identity_basis.middleRows<3>(3 * v);
      if (e > 0) p.expression.middleRows<3>(3 * slot) += w * model.expression_basis.middleRows<3>(3 * v);
    }
  }
  return p;
}

void skin_keypoint_point(const LbsModel& model, const KinematicState& state, const ModelParameters& params,
                         const KeypointPoint& p, const std::vector<int>& column_of, int num_columns,
                         double* position, double* jacobian) {
  const int n = static_cast<int>(p.joints.size());
  const int k = model.num_identity(), e = model.num_expressions();
  // Each joint's term p_j = R_j a_j + ω_j t_j.
  thread_local std::vector<Eigen::Vector3d> terms;
  terms.resize(n);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (int s = 0; s < n; ++s) {
    const int j = p.joints[s];
    Eigen::Vector3d a = p.rest.row(s).transpose();
    if (k > 0) a.noalias() += p.identity.middleRows<3>(3 * s) * params.identity;
    if (e > 0) a.noalias() += p.expression.middleRows<3>(3 * s) * params.expression;
    const Eigen::Vector3d t = state.positions[j] - state.rotations[j] * state.rest_positions[j];
    terms[s] = state.rotations[j] * a + p.omega[s] * t;
    x += terms[s];
  }
  for (int c = 0; c < 3; ++c) position[c] = x[c];
  if (jacobian == nullptr) return;
  std::fill(jacobian, jacobian + 3 * num_columns, 0.0);
  double* rows[3] = {jacobian, jacobian + num_columns, jacobian + 2 * num_columns};
  // Pose: the subtree sums of every joint above the keypoint's joints, deepest first.
  const int nj = model.num_joints();
  thread_local std::vector<Eigen::Vector3d> subtree;
  thread_local std::vector<double> weight;
  thread_local std::vector<char> touched;
  subtree.assign(nj, Eigen::Vector3d::Zero());
  weight.assign(nj, 0.0);
  touched.assign(nj, 0);
  for (int s = 0; s < n; ++s) {
    subtree[p.joints[s]] += terms[s];
    weight[p.joints[s]] += p.omega[s];
    touched[p.joints[s]] = 1;
  }
  for (int j = p.joints.back(); j >= 0; --j) {
    if (!touched[j]) continue;
    const Eigen::Vector3d a = subtree[j] - weight[j] * state.positions[j];
    const Eigen::Matrix3d& w_axes = state.pose_axes[j];
    for (int c = 0; c < 3; ++c) {
      const int col = column_of[model.pose_offset() + 3 * j + c];
      if (col < 0) continue;
      rows[0][col] = a[2] * w_axes(1, c) - a[1] * w_axes(2, c);
      rows[1][col] = a[0] * w_axes(2, c) - a[2] * w_axes(0, c);
      rows[2][col] = a[1] * w_axes(0, c) - a[0] * w_axes(1, c);
    }
    const int parent = model.parents[j];
    if (parent >= 0) {
      subtree[parent] += subtree[j];
      weight[parent] += weight[j];
      touched[parent] = 1;
    }
  }
  // Identity: Σ_j (R_j A_j + ω_j D_j); expression: Σ_j R_j F_j; translation: Σ ω_j.
  for (int q = 0; q < k; ++q) {
    const int col = column_of[model.identity_offset() + q];
    if (col < 0) continue;
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (int s = 0; s < n; ++s) {
      const int j = p.joints[s];
      d.noalias() += state.rotations[j] * p.identity.block<3, 1>(3 * s, q);
      d += p.omega[s] * state.skinning_identity_offset.block<3, 1>(3 * j, q);
    }
    for (int r = 0; r < 3; ++r) rows[r][col] = d[r];
  }
  for (int q = 0; q < e; ++q) {
    const int col = column_of[model.expression_offset() + q];
    if (col < 0) continue;
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (int s = 0; s < n; ++s) d.noalias() += state.rotations[p.joints[s]] * p.expression.block<3, 1>(3 * s, q);
    for (int r = 0; r < 3; ++r) rows[r][col] = d[r];
  }
  double omega = 0.0;
  for (double w : p.omega) omega += w;
  for (int r = 0; r < 3; ++r) {
    const int col = column_of[model.translation_offset() + r];
    if (col >= 0) rows[r][col] = omega;
  }
}

}  // namespace tc
