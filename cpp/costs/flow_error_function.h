// Optical-flow term of tracking (METHOD.md 5): a model point p seen in camera c at the previous
// frame should project, at this frame, where the image motion took it: the flow target y, in
// pixels of the camera's ideal pinhole image (the lens distortion is taken off the target, not
// put into the residual). Per pair, with x = R_c p + t_c and the pinhole projection
//     u = (f_x x_0 / x_2 + s x_1 / x_2 + c_x,  f_y x_1 / x_2 + c_y),
// e = u - y (pixels), s = |e|^2, r = sqrt(w) f(s) e with the robust factor f of robust_loss.h
// (one 2-D group per pair), so Ceres minimises sum w rho(s) / 2, and
//     de/dp = sqrt(w) f (I + h n n^T) du/dx R_c,
//     du/dx = [[f_x / x_2, s / x_2, -(f_x x_0 + s x_1) / x_2^2], [0, f_y / x_2, -f_y x_1 / x_2^2]].
// A point at or behind the camera's plane (x_2 <= 1 mm) gives zero residuals and derivatives.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "costs/robust_loss.h"
#include "costs/skinned_error_function.h"
#include "render/pinhole_camera.h"

namespace tc {

struct FlowPair {
  std::int32_t point = 0;        // model point id
  int camera = 0;                // index into the term's cameras
  Eigen::Vector2d target = Eigen::Vector2d::Zero();  // ideal pinhole pixels
  double weight = 1.0;           // per pixel^2
};

class FlowErrorFunction final : public SkinnedErrorFunction {
 public:
  /// Throws std::invalid_argument: bad ids or camera indices, non-finite targets or cameras,
  /// negative weights, loss_scale <= 0 with a robust loss (pixels).
  FlowErrorFunction(std::shared_ptr<const SkinnedPoints> model, std::vector<PinholeCamera> cameras,
                    std::vector<FlowPair> pairs, RobustLoss loss = RobustLoss::kNone, double loss_scale = 1.0);

  const std::vector<FlowPair>& pairs() const { return pairs_; }
  const std::vector<PinholeCamera>& cameras() const { return cameras_; }
  /// |u - y| per pair (pixels) at the full parameter vector (NaN behind the camera).
  std::vector<double> distances(const double* params) const;

 protected:
  void error(const double* positions, double* residuals, double* jacobian_values) const override;

 private:
  std::vector<PinholeCamera> cameras_;
  std::vector<FlowPair> pairs_;
  std::vector<int> local_;  // pair -> index into points()
  RobustLoss loss_;
  double loss_scale_;
};

/// The pinhole projection of world point p in `camera`, and whether it lies in front of it.
bool project(const PinholeCamera& camera, const Eigen::Vector3d& p, Eigen::Vector2d* pixel);

}  // namespace tc
