#include "solver/start_check.h"

#include <cmath>
#include <sstream>

#include "solver/frank_priors.h"

namespace tc {
namespace {

std::string entry(const ParameterBlock& b, int i) { return b.name + "[" + std::to_string(i) + "]"; }

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// The mean of the seen keypoints, or false when none is seen.
bool seen_centroid(const std::vector<KeypointSet>& sets, Eigen::Vector3d* centroid) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  for (const KeypointSet& s : sets) {
    for (Eigen::Index k = 0; k < s.targets.rows(); ++k) {
      if (k < s.confidences.size() && s.confidences[k] > 0 && s.targets.row(k).allFinite()) {
        sum += s.targets.row(k).transpose();
        ++n;
      }
    }
  }
  if (n == 0) return false;
  *centroid = sum / n;
  return true;
}

std::string block_problem(const ParameterBlock& b, const Eigen::VectorXd& x) {
  const auto v = x.segment(b.offset, b.size);
  for (int i = 0; i < b.size; ++i) {
    if (!std::isfinite(v[i])) return entry(b, i) + " is " + number(v[i]);
  }
  if (b.name.size() > 5 && b.name.compare(b.name.size() - 5, 5, "_pose") == 0) {
    for (int j = 0; j + 2 < b.size; j += 3) {
      const double angle = v.segment<3>(j).norm();
      if (angle > 2 * M_PI) return b.name + " joint " + std::to_string(j / 3) + " is turned by " + number(angle) + " rad";
    }
  } else if (is_identity_block(b.name)) {
    for (int i = 0; i < b.size; ++i) {
      if (std::abs(v[i]) > kMaxStartIdentity) {
        return entry(b, i) + " = " + number(v[i]) + " lies beyond " + number(kMaxStartIdentity) + " standard deviations";
      }
    }
  } else if (b.name == "expression") {
    for (int i = 0; i < b.size; ++i) {
      if (v[i] < -1.0 || v[i] > 2.0) return entry(b, i) + " = " + number(v[i]) + " lies far outside [0, 1]";
    }
  }
  return "";
}

}  // namespace

std::string start_problem(const FitModel& model, const std::vector<KeypointSet>& sets,
                          const Eigen::VectorXd& params, bool warm) {
  if (params.size() != model.num_params()) {
    return "expected " + std::to_string(model.num_params()) + " parameters, got " + std::to_string(params.size());
  }
  for (const ParameterBlock& b : model.blocks()) {
    const std::string problem = block_problem(b, params);
    if (!problem.empty()) return problem;
  }
  Eigen::Vector3d centroid;
  if (warm && seen_centroid(sets, &centroid)) {
    const ParameterBlock& t = model.block("translation");
    const Eigen::Vector3d root = model.skeleton().joints.row(0).transpose() + params.segment<3>(t.offset);
    const double d = (root - centroid).norm();
    if (d > kMaxStartOffsetM) return "the body's root lies " + number(d) + " m from the keypoints";
  }
  return "";
}

FitStart checked_start(const FitModel& model, const std::vector<KeypointSet>& sets,
                       const Eigen::VectorXd& initial, const FrankFitOptions& options) {
  FitStart start{initial, options, {}};
  const std::string problem = start_problem(model, sets, initial, options.warm_start);
  if (problem.empty()) return start;
  if (initial.size() != model.num_params()) throw std::invalid_argument("initial: " + problem);
  // A cold start's parameters are the caller's own (not a previous fit): NaN there is an error.
  if (!options.warm_start && !initial.allFinite()) throw std::invalid_argument("initial: non-finite parameter: " + problem);
  start.initial = Eigen::VectorXd::Zero(model.num_params());
  start.options.warm_start = false;
  start.warnings.push_back("initial: " + problem + (options.warm_start ? "; a cold start was fitted instead of the warm start"
                                                                       : "; the fit started from the rest pose instead"));
  return start;
}

}  // namespace tc
