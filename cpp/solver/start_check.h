// The parameters a fit starts from, checked: a warm start from non-finite or implausible
// parameters (a previous frame gone wrong, or a caller's garbage) would be solved from there and
// return nonsense, so it falls back to a cold start from the rest pose, with a warning.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "model/fit_model.h"
#include "solver/fit_options.h"
#include "solver/keypoint_set.h"

namespace tc {

/// Why `params` are no plausible start for these keypoints (empty: they are): a non-finite value,
/// a joint turned by more than a full turn, an identity coefficient beyond
/// kMaxStartIdentity standard deviations, an expression far outside [0, 1], or a root further
/// than kMaxStartOffsetM from the seen keypoints (a warm start's only: a cold start places the
/// body from the keypoints).
std::string start_problem(const FitModel& model, const std::vector<KeypointSet>& sets,
                          const Eigen::VectorXd& params, bool warm);

constexpr double kMaxStartIdentity = 10.0;
constexpr double kMaxStartOffsetM = 5.0;

/// The start and options a fit runs with: `initial` and `options` as given when the start is
/// plausible; otherwise the rest pose, a cold start, and a warning naming the problem.
struct FitStart {
  Eigen::VectorXd initial;
  FrankFitOptions options;
  std::vector<std::string> warnings;
};
FitStart checked_start(const FitModel& model, const std::vector<KeypointSet>& sets,
                       const Eigen::VectorXd& initial, const FrankFitOptions& options);

}  // namespace tc
