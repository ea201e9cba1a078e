// ICP data term (METHOD.md E_icp): a model point p and the plane of its
// corresponding cloud point y with normal n. Residual per pair
//     r = sqrt(w) f(s) n^T (p - y),   s = (n^T (p - y))^2,
// with the robust factor f of robust_loss.h (one scalar group per pair), so
// Ceres minimises sum w rho(s) / 2. de/dp = sqrt(w) f (1 + h) n^T.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "costs/robust_loss.h"
#include "costs/skinned_error_function.h"

namespace tc {

struct PlanePair {
  std::int32_t point = 0;     // model point id
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit
  double weight = 1.0;
};

class PointToPlaneErrorFunction final : public SkinnedErrorFunction {
 public:
  /// Throws std::invalid_argument: bad ids, non-finite targets or normals,
  /// non-unit normals, negative weights, loss_scale <= 0 with a robust loss.
  PointToPlaneErrorFunction(std::shared_ptr<const SkinnedPoints> model, std::vector<PlanePair> pairs,
                            RobustLoss loss = RobustLoss::kNone, double loss_scale = 1.0);

  const std::vector<PlanePair>& pairs() const { return pairs_; }
  /// |n^T (p - y)| per pair (metres) at the full parameter vector.
  std::vector<double> distances(const double* params) const;

 protected:
  void error(const double* positions, double* residuals, double* jacobian_values) const override;

 private:
  std::vector<PlanePair> pairs_;
  std::vector<int> local_;
  RobustLoss loss_;
  double loss_scale_;
};

}  // namespace tc
