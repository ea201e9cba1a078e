// What Frank's and Adam's per-frame fits share (docs/solver.md): one keypoint term per
// convention weighted by its group's noise, the stages (rigid, body, [parts,] [poses,] all; a warm
// start's widened stage and finish), the solver options and the cold start (unseen hands relaxed,
// then the closed-form start). A model's own terms (Frank's seams) come on top; the stages only
// need to know which blocks are the body's and which terms to leave out of the body stages.
#pragma once

#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "model/fit_model.h"
#include "solver/fit_options.h"
#include "solver/frame_solver.h"
#include "solver/keypoint_set.h"

namespace tc {

/// The terms that stages treat apart, by name.
struct TermRoles {
  std::string rigid_term;              // the body set whose torso places the body (rigid start)
  std::vector<int> rigid_keypoints;
  std::vector<std::string> limbs;      // hands and face keypoints: not in the cold body stages
  std::vector<std::string> seams;
  std::vector<std::string> riding_seams;  // rings skinned exactly like the body's (the hands')
};

/// The blocks of the body: the body stage frees them on the body's keypoints, and the final stage
/// keeps them free whether a keypoint sees them or not. Frank: translation, body_pose,
/// body_identity; Adam: translation, body_pose, identity (its one shape).
struct BodyBlocks {
  std::vector<std::string> names;
  bool contains(const std::string& block) const;
};

/// One keypoint term per convention, weighted by its group's noise; the body set with torso
/// keypoints places the body, the hands and face sets are the limbs.
void add_keypoint_terms(const std::vector<KeypointSet>& sets, const FrankFitOptions& options, FrameTerms* terms,
                        TermRoles* roles);

/// The blocks some seen hand or face keypoint depends on; the parts no keypoint sees stay where they are
/// (the rest pose, or the warm start): their priors alone would only spend iterations.
std::set<int> seen_part_blocks(const FitModel& model, const std::vector<KeypointSet>& sets);

std::vector<SolverStage> make_stages(const FitModel& model, const FrankFitOptions& options, const TermRoles& roles,
                                     const std::set<int>& seen_blocks, const BodyBlocks& body);

SolverOptions solver_options(const FrankFitOptions& options, const TermRoles& roles);

/// A cold fit's start: unseen hands held relaxed (the prior's own pose, not flat), then the
/// closed-form start of the limbs and fingers.
Eigen::VectorXd cold_start(const FitModel& model, const std::vector<KeypointSet>& sets,
                           const std::set<int>& seen_blocks, const FrankFitOptions& options, Eigen::VectorXd start);

}  // namespace tc
