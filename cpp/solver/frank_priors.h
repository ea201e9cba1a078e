// The priors of a per-frame fit (METHOD.md section 3, E_prior), Frank's and Adam's alike (the
// same pose blocks): weak pulls of the poses, soft joint limits, finger coupling and hinges,
// standard-normal identities, expressions kept in [0, 1]; and tracking's temporal pull to the
// previous frame (METHOD.md 5). docs/solver.md says why each is shaped as it is.
#pragma once

#include <string>

#include <Eigen/Core>

#include "model/fit_model.h"
#include "solver/fit_options.h"
#include "solver/frame_solver.h"

namespace tc {

/// Every prior of a per-frame fit, appended to terms->priors in a fixed order.
void add_frank_priors(const FitModel& model, const FrankFitOptions& options, FrameTerms* terms);

/// Tracking's temporal smoothness, added to every warm start: each *_pose block and the
/// expressions are pulled to `previous` (the previous frame's parameters) with the spreads
/// temporal_pose_sigma_rad / temporal_expression_sigma, as priors "temporal_<block>". Where the
/// data cannot tell (how a bend splits along the spine) the fit stays where it was.
void add_temporal_priors(const FitModel& model, const Eigen::VectorXd& previous, const FrankFitOptions& options,
                         FrameTerms* terms);

/// A relaxed hand: every joint of `block` flexed by `curl` of its range along the flexion axis
/// (the first axis of the joint-limit frame in the model file), as angle-axis. Joints without
/// finite flexion bounds, and models without limits, stay at 0.
Eigen::VectorXd relaxed_hand(const FitModel& model, const std::string& block, double curl);

/// The identity blocks (Frank's body, face and hand identities, Adam's one): held by warm starts
/// and by the poses stage.
bool is_identity_block(const std::string& name);

}  // namespace tc
