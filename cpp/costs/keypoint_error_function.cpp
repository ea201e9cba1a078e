#include "costs/keypoint_error_function.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace tc {

void KeypointRegressor::add_row(const std::vector<std::int32_t>& ids,
                                const std::vector<double>& row_weights) {
  if (ids.size() != row_weights.size()) {
    throw std::invalid_argument("regressor: ids and weights differ in length");
  }
  point_ids.insert(point_ids.end(), ids.begin(), ids.end());
  weights.insert(weights.end(), row_weights.begin(), row_weights.end());
  row_begin.push_back(static_cast<int>(point_ids.size()));
}

void KeypointRegressor::validate(int num_points) const {
  if (row_begin.empty() || row_begin.front() != 0 ||
      row_begin.back() != static_cast<int>(point_ids.size()) ||
      point_ids.size() != weights.size()) {
    throw std::invalid_argument("regressor: inconsistent CSR arrays");
  }
  // Messages are built only on failure: a fit validates its regressors every frame.
  auto where = [](int k) { return "regressor: row " + std::to_string(k) + ": "; };
  for (int k = 0; k < num_keypoints(); ++k) {
    if (row_begin[k + 1] <= row_begin[k]) throw std::invalid_argument(where(k) + "empty");
    double sum = 0.0;
    for (int e = row_begin[k]; e < row_begin[k + 1]; ++e) {
      if (point_ids[e] < 0 || point_ids[e] >= num_points) {
        throw std::invalid_argument(where(k) + "point id " + std::to_string(point_ids[e]) +
                                    " outside [0, " + std::to_string(num_points) + ")");
      }
      if (!std::isfinite(weights[e])) throw std::invalid_argument(where(k) + "non-finite weight");
      sum += weights[e];
    }
    if (std::abs(sum - 1.0) > 1e-6) {
      std::ostringstream msg;
      msg << where(k) << "weights sum to " << sum << ", not 1";
      throw std::invalid_argument(msg.str());
    }
  }
}

std::vector<std::int32_t> KeypointRegressor::support() const {
  std::vector<std::int32_t> ids = point_ids;
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

KeypointErrorFunction::KeypointErrorFunction(std::shared_ptr<const SkinnedPoints> model,
                                             KeypointRegressor regressor, Targets targets,
                                             Eigen::VectorXd confidences,
                                             KeypointErrorOptions options)
    : SkinnedErrorFunction(std::move(model)),
      regressor_(std::move(regressor)),
      targets_(std::move(targets)),
      confidences_(std::move(confidences)),
      options_(options),
      loss_scale_(options.loss_scale) {
  regressor_.validate(this->model().num_points());
  const int count = regressor_.num_keypoints();
  if (targets_.rows() != count) throw std::invalid_argument("targets: expected one row per keypoint");
  if (confidences_.size() != count) {
    throw std::invalid_argument("confidences: expected one value per keypoint");
  }
  if (!(options_.weight >= 0.0) || !std::isfinite(options_.weight)) {
    throw std::invalid_argument("options.weight: must be finite and >= 0");
  }
  if (options_.loss != RobustLoss::kNone && !(options_.loss_scale > 0.0)) {
    throw std::invalid_argument("options.loss_scale: must be > 0");
  }
  for (int k = 0; k < count; ++k) {
    const double w = confidences_[k];
    if (std::isfinite(w) && w < 0.0) {
      throw std::invalid_argument("confidences: negative value at keypoint " + std::to_string(k));
    }
    const bool present = std::isfinite(w) && w > 0.0 && targets_.row(k).allFinite();
    if (present) used_.push_back(k);
  }

  // Local points: the sorted support of the used keypoints.
  std::vector<std::int32_t> points;
  for (int k : used_) {
    for (int e = regressor_.row_begin[k]; e < regressor_.row_begin[k + 1]; ++e) {
      points.push_back(regressor_.point_ids[e]);
    }
  }
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());
  std::unordered_map<std::int32_t, int> local;
  for (std::size_t i = 0; i < points.size(); ++i) local[points[i]] = static_cast<int>(i);

  local_begin_.push_back(0);
  PositionJacobianPattern pattern;
  const bool robust = options_.loss != RobustLoss::kNone;
  for (int k : used_) {
    std::vector<int> row_columns[3];
    for (int e = regressor_.row_begin[k]; e < regressor_.row_begin[k + 1]; ++e) {
      const int l = local.at(regressor_.point_ids[e]);
      local_point_.push_back(l);
      local_weight_.push_back(regressor_.weights[e]);
      for (int c = 0; c < 3; ++c) {
        if (robust) {
          // The loss mixes the three coordinates of a keypoint.
          for (int d = 0; d < 3; ++d) row_columns[c].push_back(3 * l + d);
        } else {
          row_columns[c].push_back(3 * l + c);
        }
      }
    }
    local_begin_.push_back(static_cast<int>(local_point_.size()));
    for (int c = 0; c < 3; ++c) pattern.add_row(row_columns[c]);
  }
  set_points(std::move(points), std::move(pattern));
}

void KeypointErrorFunction::set_loss_scale_multiplier(double multiplier) {
  if (!(multiplier > 0.0) || !std::isfinite(multiplier)) {
    throw std::invalid_argument("loss scale multiplier: must be finite and > 0");
  }
  loss_scale_ = options_.loss_scale * multiplier;
}

void KeypointErrorFunction::error(const double* positions, double* residuals,
                                  double* jacobian_values) const {
  const bool robust = options_.loss != RobustLoss::kNone;
  double* value = jacobian_values;
  for (std::size_t a = 0; a < used_.size(); ++a) {
    const int k = used_[a];
    double x[3] = {0.0, 0.0, 0.0};
    for (int e = local_begin_[a]; e < local_begin_[a + 1]; ++e) {
      const double* p = positions + 3 * local_point_[e];
      const double w = local_weight_[e];
      x[0] += w * p[0];
      x[1] += w * p[1];
      x[2] += w * p[2];
    }
    double err[3];
    for (int c = 0; c < 3; ++c) err[c] = x[c] - targets_(k, c);
    const double sqrt_weight = std::sqrt(options_.weight * confidences_[k]);
    const double s = err[0] * err[0] + err[1] * err[1] + err[2] * err[2];
    const RobustFactors rf = robust ? robust_factors(options_.loss, loss_scale_, s)
                                    : RobustFactors{s, 1.0, 0.0};
    const double scale = sqrt_weight * rf.f;
    for (int c = 0; c < 3; ++c) residuals[3 * a + c] = scale * err[c];
    if (value == nullptr) continue;

    if (!robust) {
      for (int c = 0; c < 3; ++c) {
        for (int e = local_begin_[a]; e < local_begin_[a + 1]; ++e) *value++ = scale * local_weight_[e];
      }
      continue;
    }
    // d e'_c / d p_i,d = scale * w_i * (delta_cd + h n_c n_d).
    double mix[3][3];
    const double hs = s > 0.0 ? rf.h / s : 0.0;  // h n n^T = (h / s) e e^T
    for (int c = 0; c < 3; ++c) {
      for (int d = 0; d < 3; ++d) mix[c][d] = scale * ((c == d ? 1.0 : 0.0) + hs * err[c] * err[d]);
    }
    for (int c = 0; c < 3; ++c) {
      for (int e = local_begin_[a]; e < local_begin_[a + 1]; ++e) {
        const double w = local_weight_[e];
        for (int d = 0; d < 3; ++d) *value++ = w * mix[c][d];
      }
    }
  }
}

KeypointErrorFunction::Targets KeypointErrorFunction::model_keypoints(const double* params) const {
  const std::vector<std::int32_t> ids = regressor_.point_ids;
  std::vector<double> positions(3 * ids.size());
  model().evaluate(params, ids, positions.data(), nullptr);
  Targets out = Targets::Zero(num_keypoints(), 3);
  for (int k = 0; k < num_keypoints(); ++k) {
    for (int e = regressor_.row_begin[k]; e < regressor_.row_begin[k + 1]; ++e) {
      for (int c = 0; c < 3; ++c) out(k, c) += regressor_.weights[e] * positions[3 * e + c];
    }
  }
  return out;
}

std::vector<int> KeypointErrorFunction::local_points(int a) const {
  if (a < 0 || a >= static_cast<int>(used_.size())) throw std::out_of_range("local_points: no used keypoint " + std::to_string(a));
  return std::vector<int>(local_point_.begin() + local_begin_[a], local_point_.begin() + local_begin_[a + 1]);
}

Eigen::VectorXd KeypointErrorFunction::distances(const double* params) const {
  return distances(model_keypoints(params));
}

Eigen::VectorXd KeypointErrorFunction::distances(const Targets& x) const {
  Eigen::VectorXd out = Eigen::VectorXd::Constant(num_keypoints(), std::nan(""));
  for (int k : used_) out[k] = (x.row(k) - targets_.row(k)).norm();
  return out;
}

}  // namespace tc
