#include "costs/flow_error_function.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace tc {
namespace {

constexpr double kMinDepth = 1e-3;  // metres: nearer or behind the camera's plane, no residual

void check_camera(const PinholeCamera& c, std::size_t i) {
  const bool finite = c.rotation.allFinite() && c.translation.allFinite() && std::isfinite(c.fx) &&
                      std::isfinite(c.fy) && std::isfinite(c.cx) && std::isfinite(c.cy) && std::isfinite(c.skew);
  if (!finite || !(c.fx > 0) || !(c.fy > 0)) {
    throw std::invalid_argument("cameras[" + std::to_string(i) + "]: non-finite, or focal lengths not > 0");
  }
  if ((c.rotation.transpose() * c.rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6) {
    throw std::invalid_argument("cameras[" + std::to_string(i) + "]: rotation is not orthonormal");
  }
}

}  // namespace

bool project(const PinholeCamera& c, const Eigen::Vector3d& p, Eigen::Vector2d* pixel) {
  const Eigen::Vector3d x = c.rotation * p + c.translation;
  if (!(x[2] > kMinDepth)) return false;
  (*pixel)[0] = c.fx * x[0] / x[2] + c.skew * x[1] / x[2] + c.cx;
  (*pixel)[1] = c.fy * x[1] / x[2] + c.cy;
  return true;
}

FlowErrorFunction::FlowErrorFunction(std::shared_ptr<const SkinnedPoints> model, std::vector<PinholeCamera> cameras,
                                     std::vector<FlowPair> pairs, RobustLoss loss, double loss_scale)
    : SkinnedErrorFunction(std::move(model)),
      cameras_(std::move(cameras)),
      pairs_(std::move(pairs)),
      loss_(loss),
      loss_scale_(loss_scale) {
  if (loss_ != RobustLoss::kNone && !(loss_scale_ > 0.0 && std::isfinite(loss_scale_))) {
    throw std::invalid_argument("loss_scale: must be finite and > 0 (pixels)");
  }
  for (std::size_t i = 0; i < cameras_.size(); ++i) check_camera(cameras_[i], i);
  std::vector<std::int32_t> points;
  for (std::size_t i = 0; i < pairs_.size(); ++i) {
    const FlowPair& p = pairs_[i];
    auto where = [i] { return "pairs[" + std::to_string(i) + "]"; };  // built only on failure
    if (p.camera < 0 || p.camera >= static_cast<int>(cameras_.size())) throw std::invalid_argument(where() + ": camera out of range");
    if (!p.target.allFinite()) throw std::invalid_argument(where() + ": non-finite target");
    if (!(p.weight >= 0.0) || !std::isfinite(p.weight)) throw std::invalid_argument(where() + ": weight must be finite and >= 0");
    points.push_back(p.point);
  }
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());
  PositionJacobianPattern pattern;
  for (const FlowPair& p : pairs_) {
    const int l = static_cast<int>(std::lower_bound(points.begin(), points.end(), p.point) - points.begin());
    local_.push_back(l);
    pattern.add_row({3 * l, 3 * l + 1, 3 * l + 2});
    pattern.add_row({3 * l, 3 * l + 1, 3 * l + 2});
  }
  set_points(std::move(points), std::move(pattern));  // validates the ids
}

void FlowErrorFunction::error(const double* positions, double* residuals, double* jacobian_values) const {
  const bool robust = loss_ != RobustLoss::kNone;
  for (std::size_t i = 0; i < pairs_.size(); ++i) {
    const FlowPair& p = pairs_[i];
    const PinholeCamera& c = cameras_[p.camera];
    const Eigen::Vector3d x = c.rotation * Eigen::Map<const Eigen::Vector3d>(positions + 3 * local_[i]) + c.translation;
    double* r = residuals + 2 * i;
    double* value = jacobian_values == nullptr ? nullptr : jacobian_values + 6 * i;
    if (!(x[2] > kMinDepth)) {
      r[0] = r[1] = 0.0;
      if (value != nullptr) std::fill(value, value + 6, 0.0);
      continue;
    }
    const double iz = 1.0 / x[2];
    const double e[2] = {c.fx * x[0] * iz + c.skew * x[1] * iz + c.cx - p.target[0], c.fy * x[1] * iz + c.cy - p.target[1]};
    const double s = e[0] * e[0] + e[1] * e[1];
    const RobustFactors rf = robust ? robust_factors(loss_, loss_scale_, s) : RobustFactors{s, 1.0, 0.0};
    const double scale = std::sqrt(p.weight) * rf.f;
    r[0] = scale * e[0];
    r[1] = scale * e[1];
    if (value == nullptr) continue;
    // du/dx (2 x 3), then the robust mix (2 x 2), then R.
    Eigen::Matrix<double, 2, 3> du;
    du << c.fx * iz, c.skew * iz, -(c.fx * x[0] + c.skew * x[1]) * iz * iz, 0.0, c.fy * iz, -c.fy * x[1] * iz * iz;
    Eigen::Matrix2d mix = Eigen::Matrix2d::Identity();
    if (robust && s > 0.0) {
      const double hs = rf.h / s;  // h n n^T = (h / s) e e^T
      mix(0, 0) += hs * e[0] * e[0];
      mix(0, 1) += hs * e[0] * e[1];
      mix(1, 0) += hs * e[1] * e[0];
      mix(1, 1) += hs * e[1] * e[1];
    }
    const Eigen::Matrix<double, 2, 3> d = scale * mix * du * c.rotation;
    for (int row = 0; row < 2; ++row) {
      for (int col = 0; col < 3; ++col) value[3 * row + col] = d(row, col);
    }
  }
}

std::vector<double> FlowErrorFunction::distances(const double* params) const {
  std::vector<double> positions(3 * points().size());
  model().evaluate(params, points(), positions.data(), nullptr);
  std::vector<double> out;
  out.reserve(pairs_.size());
  for (std::size_t i = 0; i < pairs_.size(); ++i) {
    Eigen::Vector2d u;
    const bool front = project(cameras_[pairs_[i].camera], Eigen::Map<const Eigen::Vector3d>(positions.data() + 3 * local_[i]), &u);
    out.push_back(front ? (u - pairs_[i].target).norm() : std::numeric_limits<double>::quiet_NaN());
  }
  return out;
}

}  // namespace tc
