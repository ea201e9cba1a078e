// Fitting Adam to one frame (METHOD.md section 4): E = E_keypoints + E_prior, and E_icp with a
// cloud (solver/icp_fit.h), minimised with the same staged Levenberg-Marquardt as Frank
// (solver/fit_stages.h): no seam term, one parameterisation for body, hands and face, one
// identity. The options are Frank's (FrankFitOptions, totalcapture.FitOptions); the seam options
// and face_identity_components do not apply.
#pragma once

#include <memory>
#include <vector>

#include "model/adam_model.h"
#include "solver/fit_options.h"
#include "solver/fit_problem.h"
#include "solver/icp_fit.h"
#include "solver/keypoint_set.h"

namespace tc {

/// Adam's terms (keypoints, priors) and stages (rigid, body, [parts,] [poses,] all).
FitProblem build_adam_problem(const std::shared_ptr<const AdamModel>& model, const std::vector<KeypointSet>& sets,
                              const FrankFitOptions& options);

/// Fits one frame; hands given on the wrong side are put right first (options.fix_hand_sides).
/// Throws std::invalid_argument (bad input) and FitError (the body cannot be placed).
FrameResult fit_adam(std::shared_ptr<const AdamModel> model, const std::vector<KeypointSet>& sets,
                     const Eigen::VectorXd& initial, const FrankFitOptions& options);

/// The keypoint sets whose regressor is the model's own for their convention regress its keypoint
/// point instead (one skinned point each: the same keypoint, a fraction of the work); others stay.
void use_keypoint_points(const AdamModel& model, std::vector<KeypointSet>* sets);

/// The keypoint fit, then ICP against `cloud` (options.icp), as fit_frank_icp does for Frank.
FrameResult fit_adam_icp(std::shared_ptr<const AdamModel> model, const std::vector<KeypointSet>& sets,
                         const Eigen::VectorXd& initial, const FrankFitOptions& options, const PointCloud& cloud,
                         IcpReport* report);

}  // namespace tc
