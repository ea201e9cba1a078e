// A fitted frame judged against what its data's noise allows: a result far outside it carries a
// warning (FrameResult::warnings; Python puts it in the fit file and the capture's summaries), so
// a wrong answer is never a silent one:
//   * residuals: a set whose median keypoint distance lies beyond kMaxResidualSigmas of its
//     group's noise (FitOptions.body_sigma_m / hand_sigma_m / face_sigma_m), or beyond
//     kMaxScatteredResidualSigmas for a body set whose bones also disagree with each other (its
//     dispersion, solver/keypoint_plausibility.h): the points are not in the convention's layout;
//   * parameters: an identity coefficient (standard normal) beyond kMaxIdentity, or a joint
//     beyond its range of motion by more than kMaxLimitExcessRad: a body no person has.
// bench/bench_checks.py reports good data against these thresholds (FrameResult::checks).
#pragma once

#include <string>
#include <vector>

#include "model/fit_model.h"
#include "solver/fit_options.h"
#include "solver/frame_solver.h"
#include "solver/keypoint_set.h"

namespace tc {

// Real captures reach 6.4 sigmas (pose2sim body) and 14.3 (webcam hands, FitOptions.hand_sigma_m
// 5 mm); a misread body layout 10-40. A body set whose bones also scatter (webcam bodies reach
// dispersion 0.58, but then fit within 2.2 sigmas) is flagged from 5 sigmas.
constexpr double kMaxResidualSigmas = 15.0;
constexpr double kMaxHandResidualSigmas = 25.0;
constexpr double kMaxScatteredResidualSigmas = 5.0;
constexpr double kMaxIdentity = 8.0;          // 4 x FitOptions.identity_sigma; real captures reach 5.5
constexpr double kMaxLimitExcessRad = 1.0;    // real captures reach 0.48

/// Fills result->checks ("residual_sigmas.<set>", "dispersion.<set>", "max_identity",
/// "limit_excess_rad"; fit_frank adds "check_seconds", the thread CPU time of its checks) and
/// appends a warning to result->warnings for each measure beyond its threshold.
void check_result(const FitModel& model, const std::vector<KeypointSet>& sets, const FrankFitOptions& options,
                  FrameResult* result);

}  // namespace tc
