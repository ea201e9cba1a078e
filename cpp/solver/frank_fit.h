// Fitting the stitched model Frank to one frame of 3D keypoints (METHOD.md section 3):
// E = E_keypoints + E_seam + E_prior, minimised with staged Levenberg-Marquardt. This file
// assembles the keypoint and seam terms and the stages for Frank's parameter blocks; the priors
// are frank_priors', the solving is FrameSolver's.
#pragma once

#include <memory>
#include <set>
#include <string>
#include <vector>

#include "costs/joint_limit_error_function.h"
#include "costs/keypoint_error_function.h"
#include "model/frank_model.h"
#include "solver/fit_options.h"
#include "solver/frame_solver.h"
#include "solver/fit_problem.h"
#include "solver/frank_priors.h"
#include "solver/keypoint_set.h"

namespace tc {

/// One keypoint convention's detections for this frame (solver/keypoint_set.h).
using FrankKeypointSet = KeypointSet;

/// Frank's terms (keypoints, seams, priors) and stages (rigid, body, [parts,]
/// all) for these keypoints; the last stage is the full refinement.
using FrankProblem = FitProblem;
FrankProblem build_frank_problem(const std::shared_ptr<const FrankModel>& model,
                                 const std::vector<FrankKeypointSet>& sets, const FrankFitOptions& options);

/// `extra`: more terms on top of Frank's own (tracking's flow and acceleration priors). A warm
/// start from implausible parameters becomes a cold start (solver/start_check.h, a result
/// warning); a fit that diverges to non-finite parameters is a FitError, never a result.
FrameResult fit_frank(std::shared_ptr<const FrankModel> model, const std::vector<FrankKeypointSet>& sets,
                      const Eigen::VectorXd& initial, const FrankFitOptions& options, const FrameTerms& extra = {});

/// `to` gets `from`'s skinned terms and priors appended (its keypoint terms are Frank's own).
void append_terms(const FrameTerms& from, FrameTerms* to);

/// FitError when any parameter of `result` is not finite.
void require_finite_result(const FrameResult& result);

}  // namespace tc
