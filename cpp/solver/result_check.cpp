#include "solver/result_check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "solver/frank_priors.h"
#include "solver/keypoint_plausibility.h"

namespace tc {
namespace {

const char* sigma_option(const std::string& group) {
  return group == "hands" ? "hand_sigma_m" : group == "face" ? "face_sigma_m" : "body_sigma_m";
}

double sigma(const FrankFitOptions& o, const std::string& group) {
  return group == "hands" ? o.hand_sigma_m : group == "face" ? o.face_sigma_m : o.body_sigma_m;
}

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

void check_residuals(const FitModel& model, const std::vector<KeypointSet>& sets, const FrankFitOptions& o,
                     FrameResult* r) {
  for (const KeypointSet& s : sets) {
    const SetPlausibility p = judge_set(model, s);
    if (std::isfinite(p.dispersion)) r->checks["dispersion." + s.name] = p.dispersion;
    const auto it = r->keypoint_distances.find(s.name);
    if (it == r->keypoint_distances.end()) continue;
    std::vector<double> d;
    for (Eigen::Index k = 0; k < it->second.size(); ++k) {
      if (std::isfinite(it->second[k])) d.push_back(it->second[k]);
    }
    if (d.size() < 3) continue;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    const double med = d[d.size() / 2], ratio = med / sigma(o, s.group);
    r->checks["residual_sigmas." + s.name] = ratio;
    const bool scattered = s.group == "body" && std::isfinite(p.dispersion) && p.dispersion > kMaxDispersion;
    const double limit = s.group == "hands" ? kMaxHandResidualSigmas : kMaxResidualSigmas;
    if (scattered && ratio > kMaxScatteredResidualSigmas) {
      r->warnings.push_back("keypoints[" + s.name + "]: the fit misses them by " + fixed(med * 1e3, 0) + " mm (median, " +
                            fixed(ratio, 1) + " x FitOptions." + sigma_option(s.group) + ") and " +
                            layout_problem(s.name, p));
    } else if (ratio > limit) {
      r->warnings.push_back("keypoints[" + s.name + "]: the fit misses them by " + fixed(med * 1e3, 0) + " mm (median), " +
                            fixed(ratio, 0) + " x FitOptions." + sigma_option(s.group) + " (" +
                            fixed(sigma(o, s.group) * 1e3, 1) + " mm): the points do not fit a person as " + s.name +
                            " (another convention's points or layout, the wrong side, or outliers?)");
    }
  }
}

void check_identities(const FitModel& model, FrameResult* r) {
  double worst = 0.0;
  std::string at;
  for (const ParameterBlock& b : model.blocks()) {
    if (!is_identity_block(b.name)) continue;
    for (int i = 0; i < b.size; ++i) {
      const double v = std::abs(r->params[b.offset + i]);
      if (v > worst) {
        worst = v;
        at = b.name + "[" + std::to_string(i) + "]";
      }
    }
  }
  r->checks["max_identity"] = worst;
  if (worst > kMaxIdentity) {
    r->warnings.push_back(at + " = " + fixed(worst, 2) + " (in magnitude): a shape beyond " + fixed(kMaxIdentity, 0) +
                          " standard deviations of the model's people");
  }
}

void check_limits(const FitModel& model, FrameResult* r) {
  double worst = -std::numeric_limits<double>::infinity();
  std::string at;
  for (const FitModel::BlockLimits& l : model.limits) {
    const ParameterBlock& b = model.block(l.block);
    for (int j = 0; 3 * j + 2 < b.size && 3 * static_cast<std::size_t>(j) + 2 < l.lower.size(); ++j) {
      const Eigen::Vector3d theta = r->params.segment<3>(b.offset + 3 * j);
      for (int a = 0; a < 3; ++a) {
        const double v = l.axis(j, a).dot(theta);
        const double excess = std::max(l.lower[3 * j + a] - v, v - l.upper[3 * j + a]);
        if (excess > worst) {
          worst = excess;
          at = l.block + " joint " + std::to_string(j);
        }
      }
    }
  }
  if (!std::isfinite(worst)) return;
  r->checks["limit_excess_rad"] = worst;
  if (worst > kMaxLimitExcessRad) {
    r->warnings.push_back(at + " lies " + fixed(worst, 2) + " rad beyond its range of motion");
  }
}

}  // namespace

void check_result(const FitModel& model, const std::vector<KeypointSet>& sets, const FrankFitOptions& options,
                  FrameResult* result) {
  check_residuals(model, sets, options, result);
  check_identities(model, result);
  check_limits(model, result);
}

}  // namespace tc
