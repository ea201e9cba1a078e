#include "costs/seam_error_function.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tc {

SeamErrorFunction::SeamErrorFunction(std::shared_ptr<const SkinnedPoints> model,
                                     std::vector<SeamPair> pairs, double weight)
    : SkinnedErrorFunction(std::move(model)), pairs_(std::move(pairs)), weight_(weight) {
  if (!(weight >= 0.0) || !std::isfinite(weight)) {
    throw std::invalid_argument("weight: must be finite and >= 0");
  }
  std::vector<std::int32_t> points;
  for (std::size_t s = 0; s < pairs_.size(); ++s) {
    const SeamPair& p = pairs_[s];
    if (!(p.weight >= 0.0) || !std::isfinite(p.weight)) {
      throw std::invalid_argument("pairs: weight of pair " + std::to_string(s) +
                                  " must be finite and >= 0");
    }
    points.push_back(p.a);
    points.push_back(p.b);
  }
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());
  auto local = [&](std::int32_t id) {
    return static_cast<int>(std::lower_bound(points.begin(), points.end(), id) - points.begin());
  };
  PositionJacobianPattern pattern;
  for (const SeamPair& p : pairs_) {
    local_a_.push_back(local(p.a));
    local_b_.push_back(local(p.b));
    sqrt_weight_.push_back(std::sqrt(weight * p.weight));
    for (int c = 0; c < 3; ++c) pattern.add_row({3 * local_a_.back() + c, 3 * local_b_.back() + c});
  }
  set_points(std::move(points), std::move(pattern));  // validates the ids
}

void SeamErrorFunction::error(const double* positions, double* residuals,
                              double* jacobian_values) const {
  for (std::size_t s = 0; s < pairs_.size(); ++s) {
    const double* pa = positions + 3 * local_a_[s];
    const double* pb = positions + 3 * local_b_[s];
    const double w = sqrt_weight_[s];
    for (int c = 0; c < 3; ++c) residuals[3 * s + c] = w * (pa[c] - pb[c]);
    if (jacobian_values == nullptr) continue;
    for (int c = 0; c < 3; ++c) {
      jacobian_values[6 * s + 2 * c] = w;
      jacobian_values[6 * s + 2 * c + 1] = -w;
    }
  }
}

std::vector<double> SeamErrorFunction::gaps(const double* params) const {
  std::vector<double> positions(3 * points().size());
  model().evaluate(params, points(), positions.data(), nullptr);
  std::vector<double> out;
  for (std::size_t s = 0; s < pairs_.size(); ++s) {
    const double* pa = positions.data() + 3 * local_a_[s];
    const double* pb = positions.data() + 3 * local_b_[s];
    out.push_back(std::sqrt((pa[0] - pb[0]) * (pa[0] - pb[0]) + (pa[1] - pb[1]) * (pa[1] - pb[1]) +
                            (pa[2] - pb[2]) * (pa[2] - pb[2])));
  }
  return out;
}

}  // namespace tc
