// BENCHMARK ONLY: the keypoint cost of keypoint_error_function.h (without a
// robust loss) differentiated by Ceres' automatic differentiation through a
// templated re-implementation of FK + LBS of one tc::LbsModel. It exists so
// bench/bench_solver.cpp can report the analytic / autodiff speed ratio the
// issue asks for; the solver never uses it. Same parameter blocks as
// LbsSkinnedPoints (pose, identity, expression, translation; empty ones left
// out), same residuals as KeypointErrorFunction with RobustLoss::kNone.
#pragma once

#include <ceres/cost_function.h>

#include <memory>

#include "costs/keypoint_error_function.h"
#include "model/lbs_model.h"

namespace tc {

/// A new cost function (caller owns it). Missing keypoints are skipped as in
/// KeypointErrorFunction, so the residuals line up with its used_keypoints().
std::unique_ptr<ceres::CostFunction> make_autodiff_keypoint_cost(
    std::shared_ptr<const LbsModel> model, const KeypointRegressor& regressor,
    const KeypointErrorFunction::Targets& targets, const Eigen::VectorXd& confidences,
    double weight = 1.0);

}  // namespace tc
