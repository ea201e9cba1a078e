// Fitting the stitched model Frank to one frame of 3D keypoints
// (METHOD.md section 3): E = E_keypoints + E_seam + E_prior, minimised with
// staged Levenberg-Marquardt. This file only assembles terms and stages for
// Frank's parameter blocks; the solving is FrameSolver's.
#pragma once

#include <memory>
#include <set>
#include <string>
#include <vector>

#include "costs/joint_limit_error_function.h"
#include "costs/keypoint_error_function.h"
#include "model/frank_model.h"
#include "solver/frame_solver.h"

namespace tc {

/// One keypoint convention's detections for this frame.
struct FrankKeypointSet {
  std::string name;                  // e.g. "body25", "hand21_left", "face70"
  std::string group = "body";        // body, hands or face: selects stage and weight
  KeypointRegressor regressor;       // over unified vertex ids
  KeypointErrorFunction::Targets targets;  // (K, 3) metres
  Eigen::VectorXd confidences;       // (K,), 0 or NaN = missing
  std::vector<int> torso;            // keypoints used for the rigid start (body sets)
};

/// Weights are inverse standard deviations: a residual of one sigma costs 1/2.
struct FrankFitOptions {
  double body_sigma_m = 0.01;      // keypoint noise, per group
  double hand_sigma_m = 0.005;
  double face_sigma_m = 0.002;
  RobustLoss loss = RobustLoss::kCauchy;
  double loss_scale_sigmas = 10.0;  // robust loss scale in units of the group's sigma
  double seam_sigma_m = 0.002;  // stiffer seams slow LM down a lot
  int seam_pair_step = 4;       // use every k-th pair of each seam ring, weighted to keep its stiffness (1: all)
  double body_pose_sigma_rad = 0.3;   // pull towards the rest pose (root rotation exempt); 1.5 left flat valleys that cost LM 3x the iterations
  double body_pose_range_fraction = 0.35;  // body pose prior: spread per joint axis as a fraction of its range (0: uniform body_pose_sigma_rad)
  double hand_pose_sigma_rad = 1.0;
  double face_pose_sigma_rad = 0.3;
  double limit_sigma_rad = 0.1;       // how soft the joint limits are (0.02: LM crawled along the walls)
  double finger_coupling_sigma_rad = 0.2;  // DIP ~ ratio * PIP flexion (0: off)
  double finger_coupling_ratio = 0.67;
  double identity_sigma = 2.0;        // identities are standard normal; a looser prior lets the keypoints speak
  double expression_sigma = 1.0;
  double expression_bound_weight = 30.0;  // expressions kept in [0, 1] (100 made LM crawl)
  int rigid_iterations = 10, body_iterations = 25, parts_iterations = 0,  // 0: no separate hands+face stage (it did not help)
      pose_iterations = 8,  // every pose with the identities held, before the final stage (0: none)
      all_iterations = 60;
  double function_tolerance = 1e-3;        // final stage: relative cost change to stop at (1e-4: 20% more time, same accuracy)
  double body_function_tolerance = 1e-4;   // body stage
  double min_cost_change = 1.0;            // every stage: also stop when a step gains less (cost = 1/2 sum (r/sigma)^2)
  double hand_rest_curl = 0.3;             // the hand pose prior pulls to this fraction of each joint's flexion range
  double hand_hinge_range_fraction = 0.5;  // finger hinges: off-axis spread, as a fraction of the off-axis half-range
  double trust_region_radius = 1e4;        // LM's first trust region in the parts and final stages
  bool fix_hand_sides = true;  // hands given on the wrong side are swapped, relabelled or left out (hand_sides.h)
  int face_identity_components = 40;  // free face identity components (-1: all)
  bool warm_start = false;
  // Tracking (METHOD.md 5): a warm start keeps the person's identities (body, face, hands) from
  // the previous frame and fits only pose, expression and translation.
  bool warm_start_hold_identity = true;
  // LM's first trust region in a warm start. 1e4 suits the widened losses below; with the widening
  // off (warm_loss_widen_to_median = 0) use 0.3: parts that moved sit past the loss's convex
  // range, and long first steps there were rejected (12 warm pairs: 13.9 ms at 0.3, 18.9 at 1e4).
  double warm_trust_region_radius = 1e4;
  double warm_function_tolerance = 3e-3;   // warm start: relative cost change to stop at (1e-4 crept on for 15 more
                                           // iterations along the spine/hip valley for 0.02 mm)
  // Warm start: the first stage widens the scale of each keypoint loss whose median keypoint
  // distance at the start lies beyond it, to this times that median (0: off); then a stage on the
  // stated losses finishes. Since the last frame a part moves as a whole, by tens of its sigmas
  // (the face, at 2 mm, by centimetres): outside the robust loss's convex range, where LM takes
  // short steps (long ones are rejected).
  double warm_loss_widen_to_median = 1.5;
  int warm_widened_iterations = 3;  // the widened stage's steps (0: all_iterations); the finish refines
  // The finish does not take a first step that would change the cost by less than this fraction
  // of it: the widened fit already sits at the stated losses' minimum within that (0: it always
  // steps). Saves the accepted step's Jacobian, 0.4 ms; keypoints within 0.02 mm.
  double warm_finish_tolerance = 1e-3;
  // Warm start: each joint angle (the root's too) and expression is also pulled to the previous
  // frame's value with this spread (0: off; add_temporal_priors). Keypoints cannot see how a bend splits along the
  // spine; without the pull LM crawled along that valley and the expressions flickered.
  double temporal_pose_sigma_rad = 0.2;
  double temporal_expression_sigma = 0.2;
  bool closed_form_start = true;  // limbs and fingers from the keypoints' bone directions (cold start)
  int num_threads = 1;
  bool log_progress = false;  // Ceres prints each iteration (for diagnosis)
  // Off: non-monotonic LM saved 15-20% time, but on hard frames it wandered uphill and Ceres then
  // stopped on the function tolerance of a rejected step (fingertips 55 mm off on one frame in 20).
  bool nonmonotonic_steps = false;
  bool split_keypoint_terms = true;  // SolverOptions::split_keypoint_terms
  // The problem is block sparse (hands, face and body blocks meet only through the body).
  ceres::LinearSolverType linear_solver = ceres::SPARSE_NORMAL_CHOLESKY;
  // With the sparse solver, the cold final stage (and ICP after it) solves with DENSE_SCHUR: the
  // free identities make its normal equations nearly dense (false: linear_solver everywhere).
  bool final_dense_schur = true;
  // Joint limits of each pose block (block name, one limit per joint).
  std::vector<std::pair<std::string, std::vector<JointLimit>>> limits;
};

/// Frank's terms (keypoints, seams, priors) and stages (rigid, body, [parts,]
/// all) for these keypoints; the last stage is the full refinement.
struct FrankProblem {
  FrameTerms terms;
  SolverOptions solver;
  std::set<int> seen_blocks;  // model blocks some seen keypoint depends on (the rest are held)
};
FrankProblem build_frank_problem(const std::shared_ptr<const FrankModel>& model,
                                 const std::vector<FrankKeypointSet>& sets, const FrankFitOptions& options);

FrameResult fit_frank(std::shared_ptr<const FrankModel> model, const std::vector<FrankKeypointSet>& sets,
                      const Eigen::VectorXd& initial, const FrankFitOptions& options);

/// Tracking's temporal smoothness (METHOD.md 5), added to every warm start: each *_pose block and
/// the expressions are pulled to `previous` (the previous frame's parameters) with the spreads
/// temporal_pose_sigma_rad / temporal_expression_sigma, as priors "temporal_<block>". The data
/// decide where they can see; where they cannot (how a bend splits along the spine, which of two
/// similar expression units moved) the fit stays where it was instead of drifting with the noise.
void add_temporal_priors(const FrankModel& model, const Eigen::VectorXd& previous, const FrankFitOptions& options,
                         FrameTerms* terms);

}  // namespace tc
