#include "solver/frank_fit.h"

#include <cmath>
#include <ctime>
#include <stdexcept>

#include "costs/seam_error_function.h"
#include "solver/closed_form_start.h"
#include "solver/frank_priors.h"
#include "solver/fit_error.h"
#include "solver/hand_sides.h"
#include "solver/keypoint_plausibility.h"
#include "solver/result_check.h"
#include "solver/start_check.h"

namespace tc {
namespace {

/// This thread's CPU time, seconds: what the checks cost, whatever else runs on the machine.
double thread_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

/// The terms that stages treat apart, by name.
struct TermRoles {
  std::string rigid_term;              // the body set whose torso places the body (rigid start)
  std::vector<int> rigid_keypoints;
  std::vector<std::string> limbs;      // hands and face keypoints: not in the cold body stages
  std::vector<std::string> seams;
  std::vector<std::string> riding_seams;  // rings skinned exactly like the body's (the hands')
};

double sigma_of(const FrankFitOptions& o, const std::string& group) {
  if (group == "body") return o.body_sigma_m;
  if (group == "hands") return o.hand_sigma_m;
  if (group == "face") return o.face_sigma_m;
  throw std::invalid_argument("keypoint group: expected body, hands or face, got \"" + group + "\"");
}

/// One keypoint term per convention, weighted by its group's noise.
void add_keypoint_terms(const std::vector<FrankKeypointSet>& sets, const FrankFitOptions& o, FrameTerms* terms,
                        TermRoles* roles) {
  for (const FrankKeypointSet& s : sets) {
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

/// Each part's seam ring against the body vertices it replaces, one term per part (so that each
/// involves only the body's and that part's blocks). Every seam_pair_step-th pair of a ring,
/// weighted (ring pairs / kept pairs) to keep its stiffness: the gap varies smoothly along a ring.
void add_seam_terms(const std::shared_ptr<const FrankModel>& model, const FrankFitOptions& o, FrameTerms* terms,
                    TermRoles* roles) {
  const auto pairs = model->seam_point_pairs();
  for (int p = 1; p < FrankModel::kNumParts; ++p) {
    std::vector<SeamPair> kept;
    int n = 0;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      if (model->seams[i].part != p || n++ % o.seam_pair_step != 0) continue;
      kept.push_back(SeamPair{pairs[i].first, pairs[i].second, 1.0});
    }
    for (SeamPair& pair : kept) pair.weight = static_cast<double>(n) / static_cast<double>(kept.size());
    if (kept.empty()) continue;
    const std::string name = "seam_" + model->part_names[p];
    roles->seams.push_back(name);
    if (model->seam_rides_with_body(p)) roles->riding_seams.push_back(name);
    terms->skinned.push_back(
        {name, std::make_shared<SeamErrorFunction>(model, std::move(kept), 1.0 / (o.seam_sigma_m * o.seam_sigma_m))});
  }
}

/// Part blocks (hands, face) that some seen keypoint depends on; the others stay where they are
/// (the rest pose, or the warm start): their priors and seams alone would only spend iterations.
std::set<int> seen_part_blocks(const FrankModel& model, const std::vector<FrankKeypointSet>& sets) {
  std::set<int> seen;
  for (const FrankKeypointSet& s : sets) {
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

bool is_body_block(const std::string& name) {
  return name == "translation" || name == "body_pose" || name == "body_identity";
}

/// The terms `names` have no weight in `stage`.
void leave_out(SolverStage* stage, const std::vector<std::string>& names) {
  for (const std::string& t : names) stage->weight_multipliers[t] = 0.0;
}

/// Block `b` freed, the face identity only up to face_identity_components (the prior keeps the
/// components beyond those that 70 landmarks can tell apart at the mean).
void free_block(const ParameterBlock& b, const FrankFitOptions& o, SolverStage* stage) {
  if (b.name == "face_identity" && o.face_identity_components >= 0 && o.face_identity_components < b.size) {
    if (o.face_identity_components > 0) stage->free.push_back(BlockRange{b.name, 0, o.face_identity_components});
  } else {
    stage->free.push_back(BlockRange{b.name});
  }
}

bool seen(const FrankModel& model, const ParameterBlock& b, const std::set<int>& seen_blocks) {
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

/// Cold: the body's pose, identity and translation on the body's keypoints.
SolverStage body_stage(const FrankFitOptions& o, const TermRoles& roles) {
  SolverStage body;
  body.name = "body";
  body.free = {BlockRange{"body_pose"}, BlockRange{"body_identity"}, BlockRange{"translation"}};
  body.max_iterations = o.body_iterations;
  body.function_tolerance = o.body_function_tolerance;
  body.cold_start_only = true;
  leave_out(&body, roles.limbs);
  leave_out(&body, roles.seams);
  return body;
}

/// Cold, optional: the seen hands and face on the fitted body (small, well-conditioned problems).
SolverStage parts_stage(const FrankModel& model, const FrankFitOptions& o, const std::set<int>& seen_blocks) {
  SolverStage parts;
  parts.name = "parts";
  parts.cold_start_only = true;
  parts.max_iterations = o.parts_iterations;
  parts.function_tolerance = 1e-6;
  parts.initial_trust_region_radius = o.trust_region_radius;
  for (const ParameterBlock& b : model.blocks()) {
    if (!is_body_block(b.name) && seen(model, b, seen_blocks)) free_block(b, o, &parts);
  }
  return parts;
}

/// Everything the keypoints see; a warm start that holds the identity leaves them out.
SolverStage final_stage(const FrankModel& model, const FrankFitOptions& o, const std::set<int>& seen_blocks) {
  SolverStage all;
  all.name = "all";
  for (const ParameterBlock& b : model.blocks()) {
    if (!is_body_block(b.name) && !seen(model, b, seen_blocks)) continue;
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

std::vector<SolverStage> make_stages(const FrankModel& model, const FrankFitOptions& o, const TermRoles& roles,
                                     const std::set<int>& seen_blocks) {
  SolverStage rigid = rigid_stage(o, roles), body = body_stage(o, roles);
  SolverStage parts = parts_stage(model, o, seen_blocks), all = final_stage(model, o, seen_blocks);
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

/// A cold fit's start: unseen hands held relaxed (the prior's own pose, not flat), then the
/// closed-form start of the limbs and fingers.
Eigen::VectorXd cold_start(const FrankModel& model, const std::vector<FrankKeypointSet>& sets,
                           const FrankProblem& problem, const FrankFitOptions& o, Eigen::VectorXd start) {
  for (const char* hand : {"left_hand_pose", "right_hand_pose"}) {
    const int b = block_index(model, hand);
    if (problem.seen_blocks.count(b)) continue;
    start.segment(model.block(hand).offset, model.block(hand).size) = relaxed_hand(model, hand, o.hand_rest_curl);
  }
  if (o.closed_form_start) closed_form_start(model, sets, &start);
  return start;
}

}  // namespace

FrankProblem build_frank_problem(const std::shared_ptr<const FrankModel>& model,
                                 const std::vector<FrankKeypointSet>& sets, const FrankFitOptions& o) {
  check_fit_options(o);
  FrankProblem problem;
  TermRoles roles;
  add_keypoint_terms(sets, o, &problem.terms, &roles);
  add_seam_terms(model, o, &problem.terms, &roles);
  add_frank_priors(*model, o, &problem.terms);
  problem.solver = solver_options(o, roles);
  problem.seen_blocks = seen_part_blocks(*model, sets);
  problem.solver.stages = make_stages(*model, o, roles, problem.seen_blocks);
  return problem;
}

void append_terms(const FrameTerms& from, FrameTerms* to) {
  if (!from.keypoints.empty()) throw std::invalid_argument("extra terms: keypoint terms are Frank's own");
  to->skinned.insert(to->skinned.end(), from.skinned.begin(), from.skinned.end());
  to->priors.insert(to->priors.end(), from.priors.begin(), from.priors.end());
}

FrameResult fit_frank(std::shared_ptr<const FrankModel> model, const std::vector<FrankKeypointSet>& given,
                      const Eigen::VectorXd& given_initial, const FrankFitOptions& given_options,
                      const FrameTerms& extra) {
  const double t_in = thread_seconds();
  std::vector<FrankKeypointSet> sets = given;
  const FitStart checked = checked_start(*model, sets, given_initial, given_options);
  const FrankFitOptions& o = checked.options;
  const Eigen::VectorXd& initial = checked.initial;
  std::vector<std::string> warnings = checked.warnings;
  for (const std::string& w : check_keypoint_sets(*model, &sets)) warnings.push_back(w);
  const double input_seconds = thread_seconds() - t_in;
  HandSideChanges changes;
  if (o.fix_hand_sides) changes = fix_hand_sides(*model, &sets);
  const FrankProblem problem = build_frank_problem(model, sets, o);
  const Eigen::VectorXd start = o.warm_start ? initial : cold_start(*model, sets, problem, o, initial);
  FrameTerms terms = problem.terms;
  if (o.warm_start) add_temporal_priors(*model, initial, o, &terms);
  append_terms(extra, &terms);
  FrameResult result = FrameSolver(model).solve(terms, start, problem.solver);
  const double t_out = thread_seconds();
  require_finite_result(result);
  report_as_given(changes, &result);
  result.warnings = warnings;
  check_result(*model, sets, o, &result);
  result.checks["check_seconds"] = input_seconds + thread_seconds() - t_out;
  return result;
}

void require_finite_result(const FrameResult& result) {
  for (Eigen::Index i = 0; i < result.params.size(); ++i) {
    if (!std::isfinite(result.params[i])) {
      throw FitError("the fit diverged: parameter " + std::to_string(i) + " is not finite (no result)");
    }
  }
}

}  // namespace tc
