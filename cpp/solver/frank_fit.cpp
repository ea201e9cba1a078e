#include "solver/frank_fit.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <set>
#include <stdexcept>

#include "costs/expression_prior_error_function.h"
#include "costs/identity_prior_error_function.h"
#include "costs/linear_prior_error_function.h"
#include "costs/parameter_prior.h"
#include "costs/pose_prior_error_function.h"
#include "solver/closed_form_start.h"
#include "solver/hand_sides.h"

namespace tc {
namespace {

double sigma_of(const FrankFitOptions& o, const std::string& group) {
  if (group == "body") return o.body_sigma_m;
  if (group == "hands") return o.hand_sigma_m;
  if (group == "face") return o.face_sigma_m;
  throw std::invalid_argument("keypoint group: expected body, hands or face, got \"" + group + "\"");
}

std::shared_ptr<ceres::CostFunction> pull(int size, double sigma) {
  return std::make_shared<PosePriorErrorFunction>(size, PosePriorErrorFunction::uniform(size, 1.0 / sigma, -1e9, 1e9, 0.0));
}

/// Frank's identity blocks (held by warm starts and by the poses stage).
constexpr const char* kIdentityBlocks[] = {"body_identity", "face_identity", "hand_identity"};
bool is_identity_block(const std::string& name) {
  return std::find(std::begin(kIdentityBlocks), std::end(kIdentityBlocks), name) != std::end(kIdentityBlocks);
}

/// A linear prior row on one axis of a joint of a pose block: (axis . theta_joint) / sigma.
LinearPriorErrorFunction::Row axis_row(int joint, const Eigen::Vector3d& axis, double sigma) {
  LinearPriorErrorFunction::Row row;
  for (int k = 0; k < 3; ++k) row.emplace_back(3 * joint + k, axis[k] / sigma);
  return row;
}

/// A relaxed hand: every joint of `block` flexed by `curl` of its range along the flexion axis
/// (the first axis of the joint-limit frame in the model file), as angle-axis. Joints without
/// finite flexion bounds, and models without limits, stay at 0.
Eigen::VectorXd relaxed_hand(const FrankModel& model, const std::string& block, double curl) {
  const int size = model.block(block).size;
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(size);
  for (const FrankModel::BlockLimits& bl : model.limits) {
    if (bl.block != block || static_cast<int>(bl.lower.size()) != size) continue;
    for (int j = 0; j < size / 3; ++j) {
      const double lo = bl.lower[3 * j], hi = bl.upper[3 * j];
      if (!(std::abs(lo) < 1e3 && std::abs(hi) < 1e3)) continue;  // unbounded: no relaxed angle
      const double flex = lo + curl * (hi - lo);
      pose.segment<3>(3 * j) = bl.axis(j, 0) * flex;
    }
  }
  return pose;
}

}  // namespace

FrankProblem build_frank_problem(const std::shared_ptr<const FrankModel>& model,
                                 const std::vector<FrankKeypointSet>& sets, const FrankFitOptions& o) {
  check_fit_options(o);
  FrankProblem problem;
  FrameTerms& terms = problem.terms;
  std::string rigid_term;
  std::vector<int> rigid_keypoints;
  std::vector<std::string> limb_terms;  // hands and face: left out of the body stage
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
    terms.keypoints.push_back(std::move(t));
    if (s.group == "body" && rigid_term.empty() && !s.torso.empty()) {
      rigid_term = s.name;
      rigid_keypoints = s.torso;
    }
    if (s.group != "body") limb_terms.push_back(s.name);
  }
  // Seams: each part's seam ring against the body vertices it replaces; one term per part so
  // that each only involves the body's and that part's blocks (a sparse problem).
  std::vector<std::string> seam_terms;
  std::vector<std::string> riding_seam_terms;  // rings skinned exactly like the body's (the hands')
  {
    const auto pairs = model->seam_point_pairs();
    for (int p = 1; p < FrankModel::kNumParts; ++p) {
      SeamTerm seam;
      seam.name = "seam_" + model->part_names[p];
      seam.weight = 1.0 / (o.seam_sigma_m * o.seam_sigma_m);
      // Every seam_pair_step-th pair along the ring, weighted (ring pairs / kept pairs) so the seam
      // keeps its stiffness: the gap varies smoothly along a ring (pairs are 6-10 mm apart), and
      // each seam row is among the costliest of the problem (it depends on the body's chain and
      // the part).
      int n = 0;
      for (std::size_t i = 0; i < pairs.size(); ++i) {
        if (model->seams[i].part != p || n++ % o.seam_pair_step != 0) continue;
        seam.pairs.push_back(SeamPair{pairs[i].first, pairs[i].second, 1.0});
      }
      for (SeamPair& pair : seam.pairs) pair.weight = static_cast<double>(n) / static_cast<double>(seam.pairs.size());
      if (seam.pairs.empty()) continue;
      seam_terms.push_back(seam.name);
      if (model->seam_rides_with_body(p)) riding_seam_terms.push_back(seam.name);
      terms.seams.push_back(std::move(seam));
    }
  }

  auto block_size = [&](const std::string& name) { return model->block(name).size; };
  // Joint limits: the model's own (from its file) unless the caller gives others.
  std::vector<std::pair<std::string, std::vector<JointLimit>>> limits = o.limits;
  if (limits.empty()) {
    for (const FrankModel::BlockLimits& bl : model->limits) {
      std::vector<JointLimit> joints(bl.lower.size() / 3);
      for (std::size_t j = 0; j < joints.size(); ++j) {
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) joints[j].frame(r, c) = bl.frames[9 * j + 3 * r + c];
          joints[j].lower[r] = bl.lower[3 * j + r];
          joints[j].upper[r] = bl.upper[3 * j + r];
        }
      }
      limits.emplace_back(bl.block, std::move(joints));
    }
  }
  // Priors: weak pulls to rest, soft joint limits, standard-normal identities, expressions in [0, 1].
  {
    // Each axis of a joint (in its joint-limit frame) spreads by a fraction of its range of
    // motion: the wide shoulder and hip swing more than the spine's or the neck's few tens of
    // degrees. Keypoints do not see how a bend splits along the spine, the neck and head, or a
    // twist between upper arm and forearm; a uniform pull split it evenly (no-noise vertex error
    // 6.8 -> 6.4 mm over 100 frames, noisy 10.7 -> 10.5 mm). The limits are the ones the limit
    // terms use; an axis without finite limits keeps body_pose_sigma_rad, a (nearly) locked one a
    // spread of 1 mrad; no limits for the body: the uniform pull.
    std::vector<LinearPriorErrorFunction::Row> rows;
    for (const auto& lim : limits) {
      if (o.body_pose_range_fraction <= 0 || lim.first != "body_pose" ||
          3 * static_cast<int>(lim.second.size()) != block_size("body_pose")) {
        continue;
      }
      for (std::size_t j = 1; j < lim.second.size(); ++j) {  // joint 0, the root: no pull
        const JointLimit& jl = lim.second[j];
        for (int a = 0; a < 3; ++a) {
          const double range = jl.upper[a] - jl.lower[a];
          const double sigma = std::isfinite(range) && range < 1e3 ? std::max(o.body_pose_range_fraction * range, 1e-3)
                                                                   : o.body_pose_sigma_rad;
          rows.push_back(axis_row(static_cast<int>(j), jl.frame.col(a), sigma));
        }
      }
    }
    if (rows.empty()) {
      // The root's rotation is where the person faces: no pull on it.
      PosePriorSpec spec = PosePriorErrorFunction::uniform(block_size("body_pose"), 1.0 / o.body_pose_sigma_rad, -1e9, 1e9, 0.0);
      spec.pull_weight.head(3).setZero();
      terms.priors.push_back({"body_pose_prior", "body_pose", std::make_shared<PosePriorErrorFunction>(block_size("body_pose"), spec)});
    } else {
      terms.priors.push_back({"body_pose_prior", "body_pose",
                              std::make_shared<LinearPriorErrorFunction>(block_size("body_pose"), rows, 1.0)});
    }
  }
  terms.priors.push_back({"face_pose_prior", "face_pose", pull(block_size("face_pose"), o.face_pose_sigma_rad)});
  for (const char* hand : {"left_hand_pose", "right_hand_pose"}) {
    // Pulled to a relaxed hand, not the flat rest pose: a finger whose last two keypoints are
    // both missing then curls like a hand at ease (pointing straight out, its tip was 60-100 mm
    // off a curled finger).
    const int size = block_size(hand);
    PosePriorSpec spec = PosePriorErrorFunction::uniform(size, 1.0 / o.hand_pose_sigma_rad, -1e9, 1e9, 0.0);
    spec.neutral = relaxed_hand(*model, hand, o.hand_rest_curl);
    terms.priors.push_back({std::string(hand) + "_prior", hand, std::make_shared<PosePriorErrorFunction>(size, spec)});
  }
  for (const auto& lim : limits) {
    terms.priors.push_back({lim.first + "_limits", lim.first,
                            std::make_shared<JointLimitErrorFunction>(lim.second, 1.0 / o.limit_sigma_rad)});
  }
  // Finger coupling: the last joint of each finger (not the thumb) bends like 2/3 of the
  // middle one, measured along the flexion axis of the joint-limit frames.
  if (o.finger_coupling_sigma_rad > 0) {
    for (const FrankModel::BlockLimits& bl : model->limits) {
      if (bl.block != "left_hand_pose" && bl.block != "right_hand_pose") continue;
      std::vector<LinearPriorErrorFunction::Row> rows;
      const int fingers = static_cast<int>(bl.lower.size() / 9);
      for (int f = 1; f < fingers; ++f) {          // finger 0 is the thumb
        const int pip = 3 * f + 1, dip = 3 * f + 2;
        LinearPriorErrorFunction::Row row;
        for (int k = 0; k < 3; ++k) {               // along each joint's flexion axis
          row.emplace_back(3 * dip + k, bl.axis(dip, 0)[k]);
          row.emplace_back(3 * pip + k, -o.finger_coupling_ratio * bl.axis(pip, 0)[k]);
        }
        rows.push_back(std::move(row));
      }
      if (!rows.empty()) {
        terms.priors.push_back({bl.block + "_coupling", bl.block,
                                std::make_shared<LinearPriorErrorFunction>(model->block(bl.block).size, rows,
                                                                           1.0 / o.finger_coupling_sigma_rad)});
      }
    }
  }
  // The middle and last joint of each finger are hinges (the model's limits allow +-5 degrees
  // off their flexion axis): their other two joint-limit axes are pulled to 0 with a spread of
  // `hand_hinge_range_fraction` of that half-range, so noisy keypoints do not twist the fingers.
  // The first joints (knuckles, the thumb's base) keep their sideways freedom.
  if (o.hand_hinge_range_fraction > 0) {
    for (const FrankModel::BlockLimits& bl : model->limits) {
      if (bl.block != "left_hand_pose" && bl.block != "right_hand_pose") continue;
      std::vector<LinearPriorErrorFunction::Row> rows;
      for (std::size_t j = 0; j < bl.lower.size() / 3; ++j) {
        if (j % 3 == 0) continue;  // a knuckle: two axes of its own
        for (int a = 1; a < 3; ++a) {
          const double sigma = o.hand_hinge_range_fraction * 0.5 * (bl.upper[3 * j + a] - bl.lower[3 * j + a]);
          if (!(sigma > 0) || !std::isfinite(sigma) || sigma > 1e3) continue;  // no finite off-axis range
          rows.push_back(axis_row(static_cast<int>(j), bl.axis(j, a), sigma));
        }
      }
      if (!rows.empty()) {
        terms.priors.push_back({bl.block + "_hinges", bl.block,
                                std::make_shared<LinearPriorErrorFunction>(model->block(bl.block).size, rows, 1.0)});
      }
    }
  }
  for (const char* id : kIdentityBlocks) {
    terms.priors.push_back({std::string(id) + "_prior", id,
                            std::make_shared<IdentityPriorErrorFunction>(block_size(id), 1.0 / o.identity_sigma)});
  }
  terms.priors.push_back({"expression_prior", "expression",
                          std::make_shared<ExpressionPriorErrorFunction>(block_size("expression"), 1.0 / o.expression_sigma,
                                                                         o.expression_bound_weight, 0.0, 1.0)});

  SolverOptions& so = problem.solver;
  so.num_threads = o.num_threads;
  so.linear_solver = o.linear_solver;
  so.log_progress = o.log_progress;
  so.nonmonotonic_steps = o.nonmonotonic_steps;
  so.split_keypoint_terms = o.split_keypoint_terms;
  so.warm_start = o.warm_start;
  if (!rigid_term.empty()) {
    so.rigid_init.enabled = true;
    so.rigid_init.keypoint_term = rigid_term;
    so.rigid_init.keypoints = rigid_keypoints;
    so.rigid_init.rotation = BlockRange{"body_pose", 0, 3};
    so.rigid_init.translation_block = "translation";
  }
  // Hands and face that no keypoint sees stay where they are (the rest pose, or the warm
  // start): their priors and seams alone would only spend iterations.
  std::set<int>& seen_blocks = problem.seen_blocks;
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
    for (int b : model->blocks_moving(seen_points)) seen_blocks.insert(b);
  }
  auto is_part_block = [](const std::string& name) {
    return name != "translation" && name != "body_pose" && name != "body_identity";
  };
  SolverStage rigid;
  rigid.name = "rigid";
  rigid.free = {BlockRange{"body_pose", 0, 3}, BlockRange{"translation"}};
  rigid.max_iterations = o.rigid_iterations;
  rigid.function_tolerance = 1e-5;
  rigid.cold_start_only = true;
  SolverStage body;
  body.name = "body";
  body.free = {BlockRange{"body_pose"}, BlockRange{"body_identity"}, BlockRange{"translation"}};
  body.max_iterations = o.body_iterations;
  // After a few fast steps the cost only creeps along the data-vs-prior valley; stopping at a
  // relative change of 1e-4 changes the result by far less than the noise.
  body.function_tolerance = o.body_function_tolerance;
  body.cold_start_only = true;
  for (const std::string& t : limb_terms) body.weight_multipliers[t] = 0.0;
  for (const std::string& t : seam_terms) body.weight_multipliers[t] = 0.0;
  // Hands and face on the fitted body: small, well-conditioned problems that curl the
  // fingers and open the jaw before everything is refined together.
  SolverStage parts;
  parts.name = "parts";
  parts.cold_start_only = true;
  parts.max_iterations = o.parts_iterations;
  parts.function_tolerance = 1e-6;
  parts.initial_trust_region_radius = o.trust_region_radius;
  for (const ParameterBlock& b : model->blocks()) {
    if (b.name == "translation" || b.name == "body_pose" || b.name == "body_identity") continue;
    if (!seen_blocks.count(static_cast<int>(&b - model->blocks().data()))) continue;
    if (b.name == "face_identity" && o.face_identity_components >= 0 && o.face_identity_components < b.size) {
      if (o.face_identity_components > 0) parts.free.push_back(BlockRange{b.name, 0, o.face_identity_components});
    } else {
      parts.free.push_back(BlockRange{b.name});
    }
  }
  SolverStage all;
  all.name = "all";
  // Everything is free, except the face identity beyond the first components that 70
  // landmarks can tell apart (the prior keeps the rest at the mean).
  for (const ParameterBlock& b : model->blocks()) {
    if (is_part_block(b.name) && !seen_blocks.count(static_cast<int>(&b - model->blocks().data()))) continue;
    if (is_identity_block(b.name) && o.warm_start && o.warm_start_hold_identity) continue;
    if (b.name == "face_identity" && o.face_identity_components >= 0 && o.face_identity_components < b.size) {
      if (o.face_identity_components > 0) all.free.push_back(BlockRange{b.name, 0, o.face_identity_components});
    } else {
      all.free.push_back(BlockRange{b.name});
    }
  }
  all.max_iterations = o.all_iterations;
  all.function_tolerance = o.warm_start ? o.warm_function_tolerance : o.function_tolerance;
  all.initial_trust_region_radius = o.warm_start ? o.warm_trust_region_radius : o.trust_region_radius;
  for (const std::string& t : limb_terms) rigid.weight_multipliers[t] = 0.0;
  for (const std::string& t : seam_terms) rigid.weight_multipliers[t] = 0.0;
  // Every pose with the identities held, before the final stage: the hands and face come in
  // far from their keypoints (cost 2000-3000 after the body stage) and the first steps, often
  // rejected, then cost ~0.8 ms instead of ~2.5 ms with the identities' dense columns; the final
  // stage then needs about half its iterations. Noisy frames: 49 -> 36 ms, same errors.
  SolverStage poses = all;
  poses.name = "poses";
  poses.cold_start_only = true;
  poses.max_iterations = o.pose_iterations;
  poses.free.clear();
  for (const BlockRange& r : all.free) {
    if (!is_identity_block(r.block)) poses.free.push_back(r);
  }
  // No seams in the poses stage either: its identities are held and the parts' rings bend with
  // the body's, so a seam gap there is the shapes' to close, in the final stage (12 frames:
  // 29.6 -> 28.1 ms, same errors over 100).
  for (const std::string& t : seam_terms) poses.weight_multipliers[t] = 0.0;
  for (SolverStage* st : {&rigid, &body, &parts, &poses, &all}) st->min_cost_change = o.min_cost_change;
  // A cold final stage frees the identities, whose columns touch nearly every row: its normal
  // equations are then nearly dense, and Ceres' Schur elimination of the small independent pieces
  // (finger joints, ...) with a dense Cholesky of the rest beats the sparse Cholesky (same steps;
  // 12 noisy frames, interleaved: 32.4 -> 31.1 ms). Warm starts hold the identities: sparse wins.
  if (!o.warm_start && o.final_dense_schur && o.linear_solver == ceres::SPARSE_NORMAL_CHOLESKY) {
    all.linear_solver = ceres::DENSE_SCHUR;
  }
  so.stages = {rigid, body};
  if (o.parts_iterations > 0) so.stages.push_back(parts);
  if (o.pose_iterations > 0) so.stages.push_back(poses);
  // A hand's seam ring rides on the body exactly as the body's ring is skinned (same joints, same
  // weights; the hand's own skinning there is 99 % its root), so with the hand identity held its
  // gap barely changes (0.02 mm for a 0.5 rad hand pose): tracking drops the term (warm
  // 13.7-14.2 -> 12.8-13.0 ms, same fits). The face's ring rides differently (its own skinning
  // shares the head's turn at the neck): its seam stays.
  if (o.warm_start && o.warm_start_hold_identity) {
    for (const std::string& t : riding_seam_terms) all.weight_multipliers[t] = 0.0;
  }
  // A warm start's first stage widens the keypoint losses; a second one finishes on the stated
  // ones. Since the last frame the face (2 mm sigma) and the hands (5 mm) move as wholes by
  // centimetres, 15-45 sigmas, past the Cauchy loss's convex range (10 sigmas): there LM's long
  // steps were rejected and its short ones crawled (11 iterations; the body stood still while the
  // parts moved). Widened to 1.5x the median distance, the first stage takes the whole motion in
  // 2-3 long steps, and the finish needs 1-2 (12 warm pairs: 12.3 -> 10.4 ms, MPJPE 3.74 -> 3.71
  // mm; real captures 2.9 -> 2.4 and 6.1 -> 4.7 ms per frame). Small motions widen nothing and
  // skip the finish. A lone outlier does not move the median.
  if (o.warm_start && o.warm_loss_widen_to_median > 0.0) {
    all.widen_loss_to_median = o.warm_loss_widen_to_median;
    all.widened_max_iterations = o.warm_widened_iterations;
    SolverStage finish = all;
    finish.name = "warm_finish";
    finish.widen_loss_to_median = 0.0;
    finish.only_after_widened_loss = true;
    finish.initial_trust_region_radius = o.trust_region_radius;  // it starts close
    finish.untaken_step_tolerance = o.warm_finish_tolerance;
    so.stages.push_back(all);
    so.stages.push_back(finish);
  } else {
    so.stages.push_back(all);
  }
  return problem;
}

void add_temporal_priors(const FrankModel& model, const Eigen::VectorXd& previous, const FrankFitOptions& o,
                         FrameTerms* terms) {
  if (previous.size() != model.num_params() || !previous.allFinite()) {
    throw std::invalid_argument("initial: expected " + std::to_string(model.num_params()) +
                                " finite parameters (the previous frame's) for a warm start");
  }
  for (const ParameterBlock& b : model.blocks()) {
    const bool pose = b.name.size() > 5 && b.name.compare(b.name.size() - 5, 5, "_pose") == 0;
    const double sigma = pose ? o.temporal_pose_sigma_rad : b.name == "expression" ? o.temporal_expression_sigma : 0.0;
    if (!(sigma > 0.0)) continue;
    std::vector<ComponentPrior> components(static_cast<std::size_t>(b.size));
    for (int i = 0; i < b.size; ++i) {
      components[i].target = previous[b.offset + i];
      components[i].pull_weight = 1.0 / sigma;
    }
    terms->priors.push_back({"temporal_" + b.name, b.name, std::make_shared<ParameterPriorErrorFunction>(components)});
  }
}

FrameResult fit_frank(std::shared_ptr<const FrankModel> model, const std::vector<FrankKeypointSet>& given,
                      const Eigen::VectorXd& initial, const FrankFitOptions& o) {
  std::vector<FrankKeypointSet> sets = given;
  HandSideChanges changes;
  if (o.fix_hand_sides) changes = fix_hand_sides(*model, &sets);
  const FrankProblem problem = build_frank_problem(model, sets, o);
  if (initial.size() != model->num_params()) {
    throw std::invalid_argument("initial: expected " + std::to_string(model->num_params()) + " parameters, got " +
                                std::to_string(initial.size()));
  }
  if (!initial.allFinite()) throw std::invalid_argument("initial: non-finite parameter");
  Eigen::VectorXd start = initial;
  if (!o.warm_start) {
    // A hand no keypoint sees is held (it would only spend iterations): hold it relaxed, the
    // prior's own pose, rather than flat.
    for (const char* hand : {"left_hand_pose", "right_hand_pose"}) {
      const int b = static_cast<int>(&model->block(hand) - model->blocks().data());
      if (problem.seen_blocks.count(b)) continue;
      start.segment(model->block(hand).offset, model->block(hand).size) = relaxed_hand(*model, hand, o.hand_rest_curl);
    }
  }
  if (!o.warm_start && o.closed_form_start) closed_form_start(*model, sets, &start);
  FrameTerms terms = problem.terms;
  if (o.warm_start) add_temporal_priors(*model, initial, o, &terms);
  FrameSolver solver(model);
  FrameResult result = solver.solve(terms, start, problem.solver);
  report_as_given(changes, &result);
  return result;
}

}  // namespace tc
