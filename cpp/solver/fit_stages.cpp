#include "solver/fit_stages.h"

#include <algorithm>
#include <stdexcept>

#include "solver/closed_form_start.h"
#include "solver/frank_priors.h"

namespace tc {
namespace {

double sigma_of(const FrankFitOptions& o, const std::string& group) {
  if (group == "body") return o.body_sigma_m;
  if (group == "hands") return o.hand_sigma_m;
  if (group == "face") return o.face_sigma_m;
  throw std::invalid_argument("keypoint group: expected body, hands or face, got \"" + group + "\"");
}

/// The terms `names` have no weight in `stage`.
void leave_out(SolverStage* stage, const std::vector<std::string>& names) {
  for (const std::string& t : names) stage->weight_multipliers[t] = 0.0;
}

/// The leading components of an identity block a keypoint fit frees: Frank's face up to
/// face_identity_components (the prior keeps the components beyond those that 70 landmarks can
/// tell apart at the mean), Adam's one identity up to adam_identity_components (its later
/// components are the clothes' and hair's finer shapes, which keypoints do not see); all of others.
int free_components(const ParameterBlock& b, const FrankFitOptions& o) {
  const int limit = b.name == "face_identity" ? o.face_identity_components
                    : b.name == "identity"    ? o.adam_identity_components
                                              : -1;
  return limit >= 0 && limit < b.size ? limit : b.size;
}

/// Block `b` freed, an identity only up to its free_components.
void free_block(const ParameterBlock& b, const FrankFitOptions& o, SolverStage* stage) {
  const int n = free_components(b, o);
  if (n == b.size) {
    stage->free.push_back(BlockRange{b.name});
  } else if (n > 0) {
    stage->free.push_back(BlockRange{b.name, 0, n});
  }
}

bool seen(const FitModel& model, const ParameterBlock& b, const std::set<int>& seen_blocks) {
  return seen_blocks.count(static_cast<int>(&b - model.blocks().data())) > 0;
}

/// Cold: the root rotation and translation, from the rigid start, on the body's keypoints.
SolverStage rigid_stage(const FrankFitOptions& o, const TermRoles& roles) {
  SolverStage rigid;
  rigid.name = "rigid";
  rigid.free = {BlockRange{"body_pose", 0, 3}, BlockRange{"translation"}};
  rigid.max_iterations = o.rigid_iterations;
  rigid.function_tolerance = 1e-5;
  rigid.cold_start_only = true;
  leave_out(&rigid, roles.limbs);
  leave_out(&rigid, roles.seams);
  return rigid;
}

/// Cold: the body's pose, shape and translation on the body's keypoints.
SolverStage body_stage(const FitModel& model, const FrankFitOptions& o, const TermRoles& roles,
                       const BodyBlocks& blocks) {
  SolverStage body;
  body.name = "body";
  for (const char* name : {"body_pose", "body_identity", "identity", "translation"}) {  // Frank's order
    if (blocks.contains(name)) free_block(model.block(name), o, &body);
  }
  body.max_iterations = o.body_iterations;
  body.function_tolerance = o.body_function_tolerance;
  body.cold_start_only = true;
  leave_out(&body, roles.limbs);
  leave_out(&body, roles.seams);
  return body;
}

/// Cold, optional: the seen hands and face on the fitted body (small, well-conditioned problems).
SolverStage parts_stage(const FitModel& model, const FrankFitOptions& o, const std::set<int>& seen_blocks,
                        const BodyBlocks& body) {
  SolverStage parts;
  parts.name = "parts";
  parts.cold_start_only = true;
  parts.max_iterations = o.parts_iterations;
  parts.function_tolerance = 1e-6;
  parts.initial_trust_region_radius = o.trust_region_radius;
  for (const ParameterBlock& b : model.blocks()) {
    if (!body.contains(b.name) && seen(model, b, seen_blocks)) free_block(b, o, &parts);
  }
  return parts;
}

/// Everything the keypoints see; a warm start that holds the identity leaves them out.
SolverStage final_stage(const FitModel& model, const FrankFitOptions& o, const std::set<int>& seen_blocks,
                        const BodyBlocks& body) {
  SolverStage all;
  all.name = "all";
  for (const ParameterBlock& b : model.blocks()) {
    if (!body.contains(b.name) && !seen(model, b, seen_blocks)) continue;
    if (is_identity_block(b.name) && o.warm_start && o.warm_start_hold_identity) continue;
    free_block(b, o, &all);
  }
  all.max_iterations = o.all_iterations;
  all.function_tolerance = o.warm_start ? o.warm_function_tolerance : o.function_tolerance;
  all.initial_trust_region_radius = o.warm_start ? o.warm_trust_region_radius : o.trust_region_radius;
  return all;
}

/// Cold: every pose of the final stage with the identities held, so that the parts' far first
/// steps do not pay for the identities' dense columns. No seams: with the identities held a seam
/// gap is the shapes' to close, in the final stage.
SolverStage poses_stage(const SolverStage& all, const FrankFitOptions& o, const TermRoles& roles) {
  SolverStage poses = all;
  poses.name = "poses";
  poses.cold_start_only = true;
  poses.max_iterations = o.pose_iterations;
  poses.free.clear();
  for (const BlockRange& r : all.free) {
    if (!is_identity_block(r.block)) poses.free.push_back(r);
  }
  leave_out(&poses, roles.seams);
  return poses;
}

/// A warm start's final stages: the moved parts' keypoint losses widened to their median
/// distance, then a finish on the stated losses (docs/solver.md, "warm starts").
std::vector<SolverStage> widened_and_finish(SolverStage all, const FrankFitOptions& o) {
  all.widen_loss_to_median = o.warm_loss_widen_to_median;
  all.widened_max_iterations = o.warm_widened_iterations;
  SolverStage finish = all;
  finish.name = "warm_finish";
  finish.widen_loss_to_median = 0.0;
  finish.only_after_widened_loss = true;
  finish.initial_trust_region_radius = o.trust_region_radius;  // it starts close
  finish.untaken_step_tolerance = o.warm_finish_tolerance;
  return {all, finish};
}

}  // namespace

bool BodyBlocks::contains(const std::string& block) const {
  return std::find(names.begin(), names.end(), block) != names.end();
}

void add_keypoint_terms(const std::vector<KeypointSet>& sets, const FrankFitOptions& o, FrameTerms* terms,
                        TermRoles* roles) {
  for (const KeypointSet& s : sets) {
    const double sigma = sigma_of(o, s.group);
    KeypointTerm t;
    t.name = s.name;
    t.regressor = s.regressor;
    t.targets = s.targets;
    t.confidences = s.confidences;
    t.options.weight = 1.0 / (sigma * sigma);
    t.options.loss = o.loss;
    t.options.loss_scale = o.loss_scale_sigmas * sigma;
    terms->keypoints.push_back(std::move(t));
    if (s.group == "body" && roles->rigid_term.empty() && !s.torso.empty()) {
      roles->rigid_term = s.name;
      roles->rigid_keypoints = s.torso;
    }
    if (s.group != "body") roles->limbs.push_back(s.name);
  }
}

std::set<int> seen_part_blocks(const FitModel& model, const std::vector<KeypointSet>& sets) {
  std::set<int> seen;
  for (const KeypointSet& s : sets) {
    if (s.group == "body") continue;
    std::vector<std::int32_t> seen_points;
    for (int k = 0; k < s.regressor.num_keypoints(); ++k) {
      const double c = k < s.confidences.size() ? s.confidences[k] : 0.0;
      if (!(c > 0.0) || !s.targets.row(k).allFinite()) continue;
      for (int e = s.regressor.row_begin[k]; e < s.regressor.row_begin[k + 1]; ++e) {
        seen_points.push_back(s.regressor.point_ids[e]);
      }
    }
    if (seen_points.empty()) continue;
    for (int b : model.blocks_moving(seen_points)) seen.insert(b);
  }
  return seen;
}

std::vector<SolverStage> make_stages(const FitModel& model, const FrankFitOptions& o, const TermRoles& roles,
                                     const std::set<int>& seen_blocks, const BodyBlocks& body_blocks) {
  SolverStage rigid = rigid_stage(o, roles), body = body_stage(model, o, roles, body_blocks);
  SolverStage parts = parts_stage(model, o, seen_blocks, body_blocks), all = final_stage(model, o, seen_blocks, body_blocks);
  SolverStage poses = poses_stage(all, o, roles);
  for (SolverStage* st : {&rigid, &body, &parts, &poses, &all}) st->min_cost_change = o.min_cost_change;
  // The cold final stage frees the identities, whose columns make its normal equations nearly
  // dense: Schur elimination of the small pieces with a dense Cholesky of the rest wins there.
  if (!o.warm_start && o.final_dense_schur && o.linear_solver == ceres::SPARSE_NORMAL_CHOLESKY) {
    all.linear_solver = ceres::DENSE_SCHUR;
  }
  std::vector<SolverStage> stages = {rigid, body};
  if (o.parts_iterations > 0) stages.push_back(parts);
  if (o.pose_iterations > 0) stages.push_back(poses);
  // With the hand identity held, a ring that rides on the body as the body's is skinned cannot
  // open: tracking leaves the hands' seams out (the face's ring rides differently and stays).
  if (o.warm_start && o.warm_start_hold_identity) leave_out(&all, roles.riding_seams);
  if (o.warm_start && o.warm_loss_widen_to_median > 0.0) {
    for (const SolverStage& st : widened_and_finish(all, o)) stages.push_back(st);
  } else {
    stages.push_back(all);
  }
  return stages;
}

SolverOptions solver_options(const FrankFitOptions& o, const TermRoles& roles) {
  SolverOptions so;
  so.num_threads = o.num_threads;
  so.linear_solver = o.linear_solver;
  so.log_progress = o.log_progress;
  so.nonmonotonic_steps = o.nonmonotonic_steps;
  so.split_keypoint_terms = o.split_keypoint_terms;
  so.warm_start = o.warm_start;
  if (!roles.rigid_term.empty()) {
    so.rigid_init.enabled = true;
    so.rigid_init.keypoint_term = roles.rigid_term;
    so.rigid_init.keypoints = roles.rigid_keypoints;
    so.rigid_init.rotation = BlockRange{"body_pose", 0, 3};
    so.rigid_init.translation_block = "translation";
  }
  return so;
}

Eigen::VectorXd cold_start(const FitModel& model, const std::vector<KeypointSet>& sets,
                           const std::set<int>& seen_blocks, const FrankFitOptions& o, Eigen::VectorXd start) {
  for (const char* hand : {"left_hand_pose", "right_hand_pose"}) {
    const int b = block_index(model, hand);
    if (seen_blocks.count(b)) continue;
    start.segment(model.block(hand).offset, model.block(hand).size) = relaxed_hand(model, hand, o.hand_rest_curl);
  }
  if (o.closed_form_start) closed_form_start(model, sets, &start);
  return start;
}

}  // namespace tc
