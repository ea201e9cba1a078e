#include "costs/point_to_plane_error_function.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tc {

PointToPlaneErrorFunction::PointToPlaneErrorFunction(std::shared_ptr<const SkinnedPoints> model,
                                                     std::vector<PlanePair> pairs, RobustLoss loss,
                                                     double loss_scale)
    : SkinnedErrorFunction(std::move(model)), pairs_(std::move(pairs)), loss_(loss), loss_scale_(loss_scale) {
  if (loss_ != RobustLoss::kNone && !(loss_scale_ > 0.0 && std::isfinite(loss_scale_))) {
    throw std::invalid_argument("loss_scale: must be finite and > 0");
  }
  std::vector<std::int32_t> points;
  for (std::size_t i = 0; i < pairs_.size(); ++i) {
    const PlanePair& p = pairs_[i];
    auto where = [i] { return "pairs[" + std::to_string(i) + "]"; };  // built only on failure
    if (!p.target.allFinite() || !p.normal.allFinite()) throw std::invalid_argument(where() + ": non-finite target or normal");
    if (std::abs(p.normal.norm() - 1.0) > 1e-6) throw std::invalid_argument(where() + ": normal is not unit length");
    if (!(p.weight >= 0.0) || !std::isfinite(p.weight)) throw std::invalid_argument(where() + ": weight must be finite and >= 0");
    points.push_back(p.point);
  }
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());
  PositionJacobianPattern pattern;
  for (const PlanePair& p : pairs_) {
    const int l = static_cast<int>(std::lower_bound(points.begin(), points.end(), p.point) - points.begin());
    local_.push_back(l);
    pattern.add_row({3 * l, 3 * l + 1, 3 * l + 2});
  }
  set_points(std::move(points), std::move(pattern));  // validates the ids
}

void PointToPlaneErrorFunction::error(const double* positions, double* residuals,
                                      double* jacobian_values) const {
  for (std::size_t i = 0; i < pairs_.size(); ++i) {
    const PlanePair& p = pairs_[i];
    const double* x = positions + 3 * local_[i];
    const double e = p.normal[0] * (x[0] - p.target[0]) + p.normal[1] * (x[1] - p.target[1]) +
                     p.normal[2] * (x[2] - p.target[2]);
    const RobustFactors rf = loss_ == RobustLoss::kNone ? RobustFactors{e * e, 1.0, 0.0}
                                                        : robust_factors(loss_, loss_scale_, e * e);
    const double sw = std::sqrt(p.weight);
    residuals[i] = sw * rf.f * e;
    if (jacobian_values == nullptr) continue;
    const double g = sw * rf.f * (1.0 + rf.h);
    for (int c = 0; c < 3; ++c) jacobian_values[3 * i + c] = g * p.normal[c];
  }
}

std::vector<double> PointToPlaneErrorFunction::distances(const double* params) const {
  std::vector<double> positions(3 * points().size());
  model().evaluate(params, points(), positions.data(), nullptr);
  std::vector<double> out;
  out.reserve(pairs_.size());
  for (std::size_t i = 0; i < pairs_.size(); ++i) {
    const double* x = positions.data() + 3 * local_[i];
    const PlanePair& p = pairs_[i];
    out.push_back(std::abs(p.normal.dot(Eigen::Vector3d(x[0], x[1], x[2]) - p.target)));
  }
  return out;
}

}  // namespace tc
