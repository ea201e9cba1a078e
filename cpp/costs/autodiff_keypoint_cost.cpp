// BENCHMARK ONLY (see the header).
#include "costs/autodiff_keypoint_cost.h"

#include <ceres/dynamic_autodiff_cost_function.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <cmath>
#include <unordered_map>
#include <vector>

namespace tc {
namespace {

constexpr int kStride = 8;

struct AutodiffKeypointFunctor {
  std::shared_ptr<const LbsModel> model;
  std::vector<std::int32_t> points;      // local point -> vertex id
  std::vector<int> kp_begin;             // per used keypoint, into kp_point / kp_weight
  std::vector<int> kp_point;             // local point index
  std::vector<double> kp_weight;
  std::vector<double> target;            // 3 per used keypoint
  std::vector<double> sqrt_weight;       // per used keypoint
  int identity_block = -1, expression_block = -1, translation_block = -1;

  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    const LbsModel& m = *model;
    const int num_joints = m.num_joints();
    const int k = m.num_identity();
    const int e = m.num_expressions();
    const T* pose = parameters[0];
    const T* identity = identity_block >= 0 ? parameters[identity_block] : nullptr;
    const T* expression = expression_block >= 0 ? parameters[expression_block] : nullptr;
    const T* translation = parameters[translation_block];

    // Rest joints, then FK: world rotations (column-major 3x3) and positions.
    std::vector<T> rest_joint(3 * num_joints), rot(9 * num_joints), pos(3 * num_joints);
    for (int j = 0; j < num_joints; ++j) {
      for (int c = 0; c < 3; ++c) {
        T v(m.joints(j, c));
        for (int q = 0; q < k; ++q) v += m.identity_joint_basis(3 * j + c, q) * identity[q];
        rest_joint[3 * j + c] = v;
      }
    }
    for (int j = 0; j < num_joints; ++j) {
      T local[9];
      ceres::AngleAxisToRotationMatrix(pose + 3 * j, local);  // column-major
      const int p = m.parents[j];
      T* r = rot.data() + 9 * j;
      if (p < 0) {
        std::copy(local, local + 9, r);
        for (int c = 0; c < 3; ++c) pos[3 * j + c] = rest_joint[3 * j + c] + translation[c];
        continue;
      }
      const T* rp = rot.data() + 9 * p;
      for (int row = 0; row < 3; ++row) {
        for (int col = 0; col < 3; ++col) {
          T s = rp[0 * 3 + row] * local[col * 3 + 0];
          s += rp[1 * 3 + row] * local[col * 3 + 1];
          s += rp[2 * 3 + row] * local[col * 3 + 2];
          r[col * 3 + row] = s;
        }
      }
      T d[3];
      for (int c = 0; c < 3; ++c) d[c] = rest_joint[3 * j + c] - rest_joint[3 * p + c];
      for (int row = 0; row < 3; ++row) {
        pos[3 * j + row] = pos[3 * p + row] + rp[row] * d[0] + rp[3 + row] * d[1] + rp[6 + row] * d[2];
      }
    }

    // Skin the local points.
    std::vector<T> posed(3 * points.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      const int v = points[i];
      T rest[3];
      for (int c = 0; c < 3; ++c) {
        T x(m.vertices(v, c));
        for (int q = 0; q < k; ++q) x += m.identity_basis(3 * v + c, q) * identity[q];
        for (int q = 0; q < e; ++q) x += m.expression_basis(3 * v + c, q) * expression[q];
        rest[c] = x;
      }
      T out[3] = {T(0.0), T(0.0), T(0.0)};
      for (int s = m.skin_indptr[v]; s < m.skin_indptr[v + 1]; ++s) {
        const int j = m.skin_joints[s];
        const double w = m.skin_weights[s];
        const T* r = rot.data() + 9 * j;
        T d[3];
        for (int c = 0; c < 3; ++c) d[c] = rest[c] - rest_joint[3 * j + c];
        for (int row = 0; row < 3; ++row) {
          out[row] += w * (r[row] * d[0] + r[3 + row] * d[1] + r[6 + row] * d[2] + pos[3 * j + row]);
        }
      }
      for (int c = 0; c < 3; ++c) posed[3 * i + c] = out[c];
    }

    // Regress and compare.
    for (std::size_t a = 0; a + 1 < kp_begin.size(); ++a) {
      for (int c = 0; c < 3; ++c) {
        T x(0.0);
        for (int q = kp_begin[a]; q < kp_begin[a + 1]; ++q) x += kp_weight[q] * posed[3 * kp_point[q] + c];
        residuals[3 * a + c] = sqrt_weight[a] * (x - target[3 * a + c]);
      }
    }
    return true;
  }
};

}  // namespace

std::unique_ptr<ceres::CostFunction> make_autodiff_keypoint_cost(
    std::shared_ptr<const LbsModel> model, const KeypointRegressor& regressor,
    const KeypointErrorFunction::Targets& targets, const Eigen::VectorXd& confidences,
    double weight) {
  regressor.validate(model->num_vertices());
  auto* functor = new AutodiffKeypointFunctor;
  functor->model = model;
  std::vector<int> used;
  for (int k = 0; k < regressor.num_keypoints(); ++k) {
    const double w = confidences[k];
    if (std::isfinite(w) && w > 0.0 && targets.row(k).allFinite()) used.push_back(k);
  }
  std::unordered_map<std::int32_t, int> local;
  functor->kp_begin.push_back(0);
  for (int k : used) {
    for (int q = regressor.row_begin[k]; q < regressor.row_begin[k + 1]; ++q) {
      const std::int32_t id = regressor.point_ids[q];
      auto it = local.find(id);
      if (it == local.end()) {
        it = local.emplace(id, static_cast<int>(functor->points.size())).first;
        functor->points.push_back(id);
      }
      functor->kp_point.push_back(it->second);
      functor->kp_weight.push_back(regressor.weights[q]);
    }
    functor->kp_begin.push_back(static_cast<int>(functor->kp_point.size()));
    for (int c = 0; c < 3; ++c) functor->target.push_back(targets(k, c));
    functor->sqrt_weight.push_back(std::sqrt(weight * confidences[k]));
  }

  auto cost = std::make_unique<ceres::DynamicAutoDiffCostFunction<AutodiffKeypointFunctor, kStride>>(
      functor, ceres::TAKE_OWNERSHIP);
  int index = 0;
  cost->AddParameterBlock(3 * model->num_joints());
  ++index;
  if (model->num_identity() > 0) {
    cost->AddParameterBlock(model->num_identity());
    functor->identity_block = index++;
  }
  if (model->num_expressions() > 0) {
    cost->AddParameterBlock(model->num_expressions());
    functor->expression_block = index++;
  }
  cost->AddParameterBlock(3);
  functor->translation_block = index;
  cost->SetNumResiduals(3 * static_cast<int>(used.size()));
  return cost;
}

}  // namespace tc
