#include "solver/sequence_refine.h"

#include <ceres/problem.h>
#include <ceres/solver.h>

#include <chrono>
#include <cstdio>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "costs/temporal_points_error_function.h"
#include "solver/frank_priors.h"
#include "solver/sparse_library.h"

namespace tc {
namespace {

constexpr double kAcceleration[] = {1.0, -2.0, 1.0};
constexpr double kJerk[] = {-1.0, 3.0, -3.0, 1.0};

/// The window's problem: the parameters of every frame and the costs that read them.
struct Window {
  std::vector<Eigen::VectorXd> x;                              // per frame; identity blocks unused
  Eigen::VectorXd identity;                                    // the shared identity (a full vector)
  std::vector<std::shared_ptr<ceres::CostFunction>> costs;     // kept alive for the problem
  std::vector<bool> identity_block;                            // per model block
};

void check(const FrankModel& model, const std::vector<RefineFrame>& frames, const Eigen::VectorXd& identity,
           double dt) {
  if (frames.size() < 3) throw std::invalid_argument("frames: a window needs at least 3");
  for (std::size_t t = 0; t < frames.size(); ++t) {
    if (frames[t].start.size() != model.num_params() || !frames[t].start.allFinite()) {
      throw std::invalid_argument("frames[" + std::to_string(t) + "].start: expected " +
                                  std::to_string(model.num_params()) + " finite parameters");
    }
  }
  if (identity.size() != model.num_params() || !identity.allFinite()) {
    throw std::invalid_argument("identity: expected " + std::to_string(model.num_params()) + " finite parameters");
  }
  if (!(dt > 0) || !std::isfinite(dt)) throw std::invalid_argument("seconds_per_frame: must be finite and > 0");
}

/// The pointers of frame t's model blocks (the identity's are the shared ones).
std::vector<double*> block_pointers(const FrankModel& model, Window* w, int t, const std::vector<int>& blocks) {
  std::vector<double*> out;
  for (int b : blocks) {
    const ParameterBlock& pb = model.blocks()[b];
    out.push_back((w->identity_block[b] ? w->identity.data() : w->x[t].data()) + pb.offset);
  }
  return out;
}

/// Frame t's keypoint, seam, flow and prior terms, as a tracked frame has them (no pull to the
/// previous frame: the temporal terms below are the window's).
void add_frame_terms(const std::shared_ptr<const FrankModel>& model, const RefineFrame& frame, int t,
                     const FrankFitOptions& fit, const TrackOptions& track, Window* w, ceres::Problem* problem) {
  FrankFitOptions o = fit;
  o.warm_start = true;
  o.warm_start_hold_identity = true;
  FrankProblem p = build_frank_problem(model, frame.sets, o);
  add_flow_terms(model, frame.flow, track, frame.seen_at.size() > 0 ? frame.seen_at : frame.start, &p.terms);
  for (const KeypointTerm& kt : p.terms.keypoints) {
    auto cost = std::make_shared<KeypointErrorFunction>(model, kt.regressor, kt.targets, kt.confidences, kt.options);
    if (cost->num_residuals() == 0) continue;
    problem->AddResidualBlock(cost.get(), nullptr, block_pointers(*model, w, t, cost->active_blocks()));
    w->costs.push_back(cost);
  }
  for (const SkinnedTerm& st : p.terms.skinned) {
    if (st.cost->num_residuals() == 0) continue;
    problem->AddResidualBlock(st.cost.get(), nullptr, block_pointers(*model, w, t, st.cost->active_blocks()));
    w->costs.push_back(st.cost);
  }
  for (const PriorTerm& pt : p.terms.priors) {
    const int b = block_index(*model, pt.block);
    problem->AddResidualBlock(pt.cost.get(), nullptr, block_pointers(*model, w, t, {b}));
    w->costs.push_back(pt.cost);
  }
}

/// The regressor rows of the first frame's sets of `group` (its keypoints, seen or not).
KeypointRegressor group_keypoints(const RefineFrame& first, const std::string& group) {
  KeypointRegressor joints;
  for (const FrankKeypointSet& s : first.sets) {
    if (s.group != group) continue;
    for (int k = 0; k < s.regressor.num_keypoints(); ++k) {
      std::vector<std::int32_t> ids(s.regressor.point_ids.begin() + s.regressor.row_begin[k],
                                    s.regressor.point_ids.begin() + s.regressor.row_begin[k + 1]);
      std::vector<double> weights(s.regressor.weights.begin() + s.regressor.row_begin[k],
                                  s.regressor.weights.begin() + s.regressor.row_begin[k + 1]);
      joints.add_row(ids, weights);
    }
  }
  return joints;
}

/// `count` of the body's skin vertices spread evenly that only the body's blocks move (not the
/// seams' neighbourhood), so the body stage's band of frames stays narrow.
KeypointRegressor body_vertices(const FrankModel& model, int count) {
  const int skin = model.parts[FrankModel::kBody].num_vertices();
  std::vector<int> body_blocks;
  for (const char* b : {"translation", "body_pose", "body_identity"}) body_blocks.push_back(block_index(model, b));
  std::vector<std::int32_t> pool;
  for (std::int32_t i = 0; i < skin; ++i) {
    bool body_only = true;
    for (int b : model.blocks_moving({i})) body_only &= std::find(body_blocks.begin(), body_blocks.end(), b) != body_blocks.end();
    if (body_only) pool.push_back(i);
  }
  KeypointRegressor vertices;
  const int n = std::min<int>(count, static_cast<int>(pool.size()));
  for (int i = 0; i < n; ++i) vertices.add_row({pool[(static_cast<long>(i) * pool.size()) / n]}, {1.0});
  return vertices;
}

/// Differences of `points` over every run of coefficients.size() consecutive frames, sigma per
/// frame^K (the per-second sigma times dt^K), all of them weighing like `points_equivalent` points.
/// They read the identity as it is at the start: one identity for all frames cancels from a
/// difference to first order, so a solved identity moving a little changes them too little to track.
void add_point_differences(const std::shared_ptr<const FrankModel>& model, const KeypointRegressor& points,
                           const std::vector<double>& coefficients, double sigma, double points_equivalent, Window* w,
                           ceres::Problem* problem) {
  if (points.num_keypoints() == 0) return;
  const double weight = (points_equivalent / points.num_keypoints()) / (sigma * sigma);
  std::vector<int> fixed;
  for (std::size_t b = 0; b < w->identity_block.size(); ++b) {
    if (w->identity_block[b]) fixed.push_back(static_cast<int>(b));
  }
  std::vector<double> values(w->identity.data(), w->identity.data() + w->identity.size());
  const int k = static_cast<int>(coefficients.size());
  for (int t = 0; t + k <= static_cast<int>(w->x.size()); ++t) {
    auto cost = std::make_shared<TemporalPointsErrorFunction>(model, points, coefficients, weight, fixed, values);
    std::vector<double*> ptrs;
    for (int f = t; f < t + k; ++f) {
      const std::vector<double*> frame = block_pointers(*model, w, f, cost->frame_blocks());
      ptrs.insert(ptrs.end(), frame.begin(), frame.end());
    }
    problem->AddResidualBlock(cost.get(), nullptr, ptrs);
    w->costs.push_back(cost);
  }
}

/// Acceleration of the hands', face's and expressions' parameters, which the point terms above
/// (the body's) do not reach.
void add_part_accelerations(const FrankModel& model, const TrackOptions& track, double dt, Window* w,
                            ceres::Problem* problem) {
  for (const char* name : {"left_hand_pose", "right_hand_pose", "face_pose", "expression"}) {
    const double per_second = std::string(name) == "expression" ? track.acceleration_expression_sigma : track.acceleration_pose_sigma;
    if (!(per_second > 0)) continue;
    const double sigma = per_second * dt * dt;
    const int b = block_index(model, name);
    const int size = model.blocks()[b].size;
    for (int t = 0; t + 3 <= static_cast<int>(w->x.size()); ++t) {
      auto cost = std::make_shared<TemporalParameterErrorFunction>(size, std::vector<double>(std::begin(kAcceleration), std::end(kAcceleration)),
                                                                   1.0 / (sigma * sigma));
      std::vector<double*> ptrs;
      for (int f = t; f < t + 3; ++f) ptrs.push_back(block_pointers(model, w, f, {b})[0]);
      problem->AddResidualBlock(cost.get(), nullptr, ptrs);
      w->costs.push_back(cost);
    }
  }
}

void hold_identity(const FrankModel& model, Window* w, ceres::Problem* problem) {
  for (std::size_t b = 0; b < w->identity_block.size(); ++b) {
    double* p = w->identity.data() + model.blocks()[b].offset;
    if (w->identity_block[b] && problem->HasParameterBlock(p)) problem->SetParameterBlockConstant(p);
  }
}

/// Only the blocks named `free` of every frame vary, and of the shared identity those named in
/// `free_identity` (the others held).
void free_only(const FrankModel& model, const std::vector<std::string>& free, const std::vector<std::string>& free_identity,
               Window* w, ceres::Problem* problem) {
  for (const ParameterBlock& b : model.blocks()) {
    if (is_identity_block(b.name)) {
      double* p = w->identity.data() + b.offset;
      if (!problem->HasParameterBlock(p)) continue;
      if (std::find(free_identity.begin(), free_identity.end(), b.name) != free_identity.end()) {
        problem->SetParameterBlockVariable(p);
      } else {
        problem->SetParameterBlockConstant(p);
      }
      continue;
    }
    const bool varies = std::find(free.begin(), free.end(), b.name) != free.end();
    for (Eigen::VectorXd& x : w->x) {
      double* p = x.data() + b.offset;
      if (!problem->HasParameterBlock(p)) continue;
      if (varies) {
        problem->SetParameterBlockVariable(p);
      } else {
        problem->SetParameterBlockConstant(p);
      }
    }
  }
}

ceres::Solver::Options solver_options(const FrankFitOptions& fit, const TrackOptions& track) {
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.sparse_linear_algebra_library_type = sparse_library();
  so.max_num_iterations = track.refine_iterations;
  so.function_tolerance = 1e-5;
  so.initial_trust_region_radius = fit.trust_region_radius;
  so.jacobi_scaling = false;
  so.num_threads = fit.num_threads;
  so.logging_type = fit.log_progress ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
  so.minimizer_progress_to_stdout = fit.log_progress;
  return so;
}

}  // namespace

std::vector<Eigen::VectorXd> refine_window(const std::shared_ptr<const FrankModel>& model,
                                           const std::vector<RefineFrame>& frames, const Eigen::VectorXd& identity,
                                           double dt, const FrankFitOptions& fit, const TrackOptions& track,
                                           RefineReport* report) {
  const auto start = std::chrono::steady_clock::now();
  check_fit_options(fit);
  check_track_options(track);
  check(*model, frames, identity, dt);
  Window w;
  w.identity = identity;
  for (const ParameterBlock& b : model->blocks()) w.identity_block.push_back(is_identity_block(b.name));
  for (const RefineFrame& f : frames) w.x.push_back(f.start);
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (std::size_t t = 0; t < frames.size(); ++t) add_frame_terms(model, frames[t], static_cast<int>(t), fit, track, &w, &problem);
  const std::vector<double> acceleration(std::begin(kAcceleration), std::end(kAcceleration)), jerk(std::begin(kJerk), std::end(kJerk));
  const double dt2 = dt * dt, dt3 = dt2 * dt;
  for (const char* group : {"body", "hands", "face"}) {
    const KeypointRegressor joints = group_keypoints(frames[0], group);
    add_point_differences(model, joints, acceleration, track.refine_joint_acceleration_sigma * dt2, joints.num_keypoints(), &w, &problem);
    add_point_differences(model, joints, jerk, track.refine_joint_jerk_sigma * dt3, joints.num_keypoints(), &w, &problem);
  }
  add_point_differences(model, body_vertices(*model, track.refine_vertices), acceleration,
                        track.refine_vertex_acceleration_sigma * dt2, track.refine_vertex_points_per_frame, &w, &problem);
  add_part_accelerations(*model, track, dt, &w, &problem);
  hold_identity(*model, &w, &problem);
  // The body first, the parts held; then the parts on it: each stage's band of frames is narrow
  // (the shared identity, when solved, couples them all through a few dense columns).
  ceres::Solver::Summary summary;
  RefineReport stages;
  using Names = std::vector<std::string>;
  const Names no_identity;
  const std::vector<std::pair<Names, Names>> plan = {
      {{"translation", "body_pose"}, track.refine_identity ? Names{"body_identity"} : no_identity},
      {{"left_hand_pose", "right_hand_pose", "face_pose", "expression"},
       track.refine_identity ? Names{"hand_identity", "face_identity"} : no_identity}};
  for (const auto& [free, free_identity] : plan) {
    free_only(*model, free, free_identity, &w, &problem);
    ceres::Solve(solver_options(fit, track), &problem, &summary);
    if (fit.log_progress) std::printf("%s\n", summary.FullReport().c_str());
    stages.iterations += summary.num_successful_steps + summary.num_unsuccessful_steps;
    if (stages.termination.empty()) stages.initial_cost = summary.initial_cost;
    stages.final_cost = summary.final_cost;
    stages.termination += (stages.termination.empty() ? "" : "; ") + summary.message;
  }
  if (report != nullptr) {
    *report = stages;
    report->residual_blocks = problem.NumResidualBlocks();
    report->parameters = problem.NumParameters();
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  for (Eigen::VectorXd& x : w.x) {
    for (const ParameterBlock& b : model->blocks()) {
      if (is_identity_block(b.name)) x.segment(b.offset, b.size) = w.identity.segment(b.offset, b.size);
    }
  }
  return w.x;
}

}  // namespace tc
