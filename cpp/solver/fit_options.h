// Options of the per-frame fit of Frank (METHOD.md section 3; docs/solver.md says why each
// default is what it is). Bound to Python as totalcapture.FitOptions.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <ceres/types.h>

#include "costs/joint_limit_error_function.h"
#include "costs/robust_loss.h"
#include "solver/icp_options.h"
#include "util/option_list.h"

namespace tc {

/// Joint limits per pose block (block name, one limit per joint of the block).
using PoseBlockLimits = std::vector<std::pair<std::string, std::vector<JointLimit>>>;

// Weights are inverse standard deviations: a residual of one sigma costs 1/2.
#define TC_FIT_KEYPOINT_NOISE_OPTIONS(X)                                                                   \
  X(double, body_sigma_m, 0.01, "Noise of body keypoints, metres.")                                      \
  X(double, hand_sigma_m, 0.005, "Noise of hand keypoints, metres.")                                     \
  X(double, face_sigma_m, 0.002, "Noise of face keypoints, metres.")                                     \
  X(RobustLoss, loss, RobustLoss::kCauchy, "Robust loss of the keypoint terms: none, huber or cauchy.")  \
  X(double, loss_scale_sigmas, 10.0, "Scale of that loss, in sigmas of the keypoint's group.")

#define TC_FIT_SEAM_OPTIONS(X)                                                                             \
  X(double, seam_sigma_m, 0.002, "How far a part's seam ring may open from the body's, metres.")         \
  X(int, seam_pair_step, 4, "Every k-th pair of each seam ring, weighted to keep its stiffness (1: all).")

#define TC_FIT_PRIOR_OPTIONS(X)                                                                            \
  X(double, body_pose_sigma_rad, 0.3,                                                                     \
    "Pull of body joints towards rest, radians, where no joint range applies (the root is exempt).")     \
  X(double, body_pose_range_fraction, 0.35,                                                               \
    "Body pose prior: the spread of each joint axis as this fraction of its range of motion "            \
    "(0: body_pose_sigma_rad everywhere).")                                                               \
  X(double, hand_pose_sigma_rad, 1.0, "Pull of hand joints towards a relaxed hand, radians.")            \
  X(double, hand_rest_curl, 0.3, "The relaxed hand: each joint flexed by this fraction of its range.")   \
  X(double, hand_hinge_range_fraction, 0.5,                                                               \
    "Finger hinges: off-axis spread as a fraction of the off-axis half-range (0: off).")                 \
  X(double, face_pose_sigma_rad, 0.3, "Pull of the jaw and eyes towards rest, radians.")                 \
  X(double, limit_sigma_rad, 0.1, "Softness of the joint limits, radians.")                              \
  X(double, finger_coupling_sigma_rad, 0.2,                                                               \
    "Spread of a finger's last joint about finger_coupling_ratio x its middle one, radians (0: off).")   \
  X(double, finger_coupling_ratio, 0.67, "A finger's last joint bends this times its middle one.")       \
  X(double, identity_sigma, 2.0, "Spread of the (standard normal) identity coefficients.")               \
  X(double, expression_sigma, 1.0, "Pull of the expressions towards neutral.")                           \
  X(double, expression_bound_weight, 30.0, "Weight that keeps each expression in [0, 1].")               \
  X(PoseBlockLimits, limits, {},                                                                          \
    "Joint limits (block, frames (n, 3, 3), lower (n, 3), upper (n, 3)) instead of the model's own "     \
    "(empty: the model's).")

#define TC_FIT_STAGE_OPTIONS(X)                                                                            \
  X(int, rigid_iterations, 10, "Iterations of the cold rigid stage (root rotation and translation).")    \
  X(int, body_iterations, 25, "Iterations of the cold body stage (body pose, identity, translation).")   \
  X(int, parts_iterations, 0, "Iterations of a cold hands-and-face stage on the fitted body (0: none).")  \
  X(int, pose_iterations, 8, "Iterations of the cold stage over every pose, identities held (0: none).") \
  X(int, all_iterations, 60, "Iterations of the final stage (everything the keypoints see).")            \
  X(double, function_tolerance, 1e-3, "Final stage: stop at a step that lowers the cost by less than this fraction.") \
  X(double, body_function_tolerance, 1e-4, "Body stage: the same.")                                     \
  X(double, min_cost_change, 1.0,                                                                         \
    "Every stage: also stop at a step that gains less than this (cost = 1/2 sum (r / sigma)^2).")        \
  X(double, trust_region_radius, 1e4, "LM's first trust region in the parts and final stages.")          \
  X(bool, closed_form_start, true, "Cold start: torso by Kabsch, limbs and fingers from the keypoints' bones.") \
  X(bool, fix_hand_sides, true,                                                                           \
    "Hands given on the wrong side are swapped, relabelled or left out (result input_changes).")         \
  X(int, face_identity_components, 40, "Free face identity components (-1: all).")                      \
  X(int, adam_identity_components, 20,                                                                     \
    "Adam: free identity components in a keypoint fit (-1: all); ICP frees every one.")

#define TC_FIT_WARM_START_OPTIONS(X)                                                                       \
  X(bool, warm_start, false, "Start from the given parameters (the previous frame's): tracking.")        \
  X(bool, warm_start_hold_identity, true, "A warm start keeps the identities and fits pose, expression and translation.") \
  X(double, warm_trust_region_radius, 1e4,                                                                \
    "LM's first trust region in a warm start (0.3 suits warm_loss_widen_to_median = 0).")                \
  X(double, warm_function_tolerance, 3e-3, "Warm start: stop at a step that lowers the cost by less than this fraction.") \
  X(double, warm_loss_widen_to_median, 1.5,                                                               \
    "Warm start: a keypoint loss whose median distance lies beyond its scale starts at this x the "      \
    "median, then a finish on the stated losses (0: off).")                                               \
  X(int, warm_widened_iterations, 3, "Steps of that widened first stage (0: all_iterations).")           \
  X(double, warm_finish_tolerance, 1e-3,                                                                  \
    "The finish skips a first step that would change the cost by less than this fraction (0: always steps).") \
  X(double, temporal_pose_sigma_rad, 0.2, "Warm start: each joint angle pulled to the previous frame's, radians (0: off).") \
  X(double, temporal_expression_sigma, 0.2, "Warm start: each expression pulled to the previous frame's (0: off).")

#define TC_FIT_SOLVER_OPTIONS(X)                                                                           \
  X(ceres::LinearSolverType, linear_solver, ceres::SPARSE_NORMAL_CHOLESKY,                                \
    "Linear solver: sparse (block-sparse normal equations), dense or dense_schur.")                      \
  X(bool, final_dense_schur, true, "With sparse: the cold final stage and ICP solve with dense Schur.")   \
  X(bool, split_keypoint_terms, true, "Keypoints as residual blocks grouped by their parameters (same fit, faster).") \
  X(bool, nonmonotonic_steps, false, "LM may accept uphill steps (faster, but it lost hard frames).")     \
  X(int, num_threads, 1, "Solver threads (results depend on the count).")                                \
  X(bool, log_progress, false, "Print Ceres' per-iteration log (diagnosis).")

#define TC_FIT_ICP_OPTIONS(X) X(IcpOptions, icp, {}, "ICP after the keypoint fit, when the frame has a point cloud.")

/// Every option of a per-frame fit, grouped by concern (X-lists above).
struct FrankFitOptions {
  TC_FIT_KEYPOINT_NOISE_OPTIONS(TC_DECLARE_OPTION)
  TC_FIT_SEAM_OPTIONS(TC_DECLARE_OPTION)
  TC_FIT_PRIOR_OPTIONS(TC_DECLARE_OPTION)
  TC_FIT_STAGE_OPTIONS(TC_DECLARE_OPTION)
  TC_FIT_WARM_START_OPTIONS(TC_DECLARE_OPTION)
  TC_FIT_SOLVER_OPTIONS(TC_DECLARE_OPTION)
  TC_FIT_ICP_OPTIONS(TC_DECLARE_OPTION)
};

/// Refuses options the solver cannot run with; std::invalid_argument naming the option.
void check_fit_options(const FrankFitOptions& options);

/// "dense", "sparse", "dense_schur" <-> Ceres' solver types; throws std::invalid_argument.
ceres::LinearSolverType linear_solver_from_name(const std::string& name);
const char* linear_solver_name(ceres::LinearSolverType type);

}  // namespace tc
