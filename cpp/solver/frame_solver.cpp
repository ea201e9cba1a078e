#include "solver/frame_solver.h"

#include <ceres/evaluation_callback.h>
#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <ceres/version.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>

#include "solver/keypoint_groups.h"
#include "solver/parameter_pieces.h"
#include "solver/rigid_fit.h"
#include "solver/sparse_library.h"

namespace tc {
namespace {

using Clock = std::chrono::steady_clock;

// Stages with at most this many free parameters use dense normal Cholesky: below it, the sparse
// solver's bookkeeping costs more than it saves (docs/solver.md).
constexpr int kDenseBelow = 128;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

double multiplier(const SolverStage& stage, const std::string& name) {
  const auto it = stage.weight_multipliers.find(name);
  return it == stage.weight_multipliers.end() ? 1.0 : it->second;
}

/// 1/2 |r|^2 of `term` at the full parameter vector.
double term_cost(const SkinnedPoints& model, const SolverTerm& term, const Eigen::VectorXd& params) {
  std::vector<const double*> blocks;
  for (int b : term.blocks) blocks.push_back(params.data() + model.blocks()[b].offset);
  std::vector<double> residuals(term.cost->num_residuals());
  if (!term.cost->Evaluate(blocks.data(), residuals.data(), nullptr)) return std::nan("");
  double sum = 0.0;
  if (term.rows.empty()) {
    for (double r : residuals) sum += r * r;
  } else {
    for (int r : term.rows) sum += residuals[r] * residuals[r];
  }
  return 0.5 * sum;
}

/// Stops the stage when an accepted step lowers the cost by less than `tolerance` of it (or
/// `min_change`). Ceres' own function tolerance also fires on a rejected step whose trial cost
/// happens to lie close, which ended hard frames at their start.
class RelativeDecreaseStop final : public ceres::IterationCallback {
 public:
  static constexpr double kForeseenRatio = 0.25;  // LM's own bar for a step the model predicted well
  RelativeDecreaseStop(double tolerance, double min_change) : tolerance_(tolerance), min_change_(min_change) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (s.iteration == 0 || !s.step_is_successful) return ceres::SOLVER_CONTINUE;
    const double before = s.cost + s.cost_change;   // cost_change = cost before - cost after
    // A small gain means convergence only if the step's model foresaw it; otherwise the model is
    // poor here, not the minimum near.
    const bool foreseen = !(s.relative_decrease < kForeseenRatio);
    if (s.cost_change >= 0.0 && foreseen && (s.cost_change <= tolerance_ * before || s.cost_change <= min_change_)) {
      stopped_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool stopped() const { return stopped_; }

 private:
  double tolerance_;
  double min_change_;
  bool stopped_ = false;
};

/// What one solve works on: the frame's terms as the solver's, their pieces and the parameters.
struct Solve {
  std::vector<SolverTerm> terms;
  std::vector<std::string> keypoint_names;  // frame.keypoints' names, in order
  std::vector<std::shared_ptr<const KeypointErrorFunction>> keypoint_costs;  // each whole term
  std::set<std::string> names;
  std::vector<Piece> pieces;
  Eigen::VectorXd params;
};

void check_initial(const SkinnedPoints& model, const Eigen::VectorXd& initial, const SolverOptions& options) {
  if (initial.size() != model.num_params()) {
    throw std::invalid_argument("initial: expected " + std::to_string(model.num_params()) + " parameters, got " +
                                std::to_string(initial.size()));
  }
  if (!initial.allFinite()) throw std::invalid_argument("initial: non-finite parameter");
  if (options.num_threads < 1) throw std::invalid_argument("options.num_threads: must be >= 1");
}

void claim(const std::string& name, Solve* s) {
  if (name.empty()) throw std::invalid_argument("terms: every term needs a name");
  if (!s->names.insert(name).second) throw std::invalid_argument("terms: duplicate name '" + name + "'");
}

/// Keypoint terms as residual blocks: one per group of keypoints with the same columns, under the
/// term's name (stage multipliers and the reported cost are per term); the whole term's cost
/// reports distances and missing points.
void add_keypoint_terms(const std::shared_ptr<const SkinnedPoints>& model, const std::vector<KeypointTerm>& keypoints,
                        bool split, Solve* s, FrameResult* result) {
  for (const KeypointTerm& kt : keypoints) {
    claim(kt.name, s);
    auto cost = std::make_shared<const KeypointErrorFunction>(model, kt.regressor, kt.targets, kt.confidences, kt.options);
    s->keypoint_names.push_back(kt.name);
    s->keypoint_costs.push_back(cost);
    result->missing_keypoints[kt.name] = cost->num_missing();
    result->total_missing += cost->num_missing();
    if (cost->num_residuals() == 0) continue;
    const std::vector<std::vector<int>> groups = split ? group_keypoints(*cost) : std::vector<std::vector<int>>{};
    if (groups.size() <= 1) {
      auto whole = std::const_pointer_cast<KeypointErrorFunction>(cost);
      s->terms.push_back(SolverTerm{kt.name, whole, cost->active_blocks(), {}, {}, {}, whole.get()});
      continue;
    }
    for (const std::vector<int>& group : groups) {
      Eigen::VectorXd confidences = Eigen::VectorXd::Zero(kt.confidences.size());
      for (int k : group) confidences[k] = kt.confidences[k];
      auto part = std::make_shared<KeypointErrorFunction>(model, kt.regressor, kt.targets, confidences, kt.options);
      s->terms.push_back(SolverTerm{kt.name, part, part->active_blocks(), {}, {}, {}, part.get()});
    }
  }
}

void add_skinned_terms(const SkinnedPoints& model, const std::vector<SkinnedTerm>& skinned, Solve* s) {
  for (const SkinnedTerm& st : skinned) {
    claim(st.name, s);
    if (!st.cost) throw std::invalid_argument("term '" + st.name + "': no cost function");
    if (&st.cost->model() != &model) throw std::invalid_argument("term '" + st.name + "': on another model");
    if (st.cost->num_residuals() == 0) continue;
    s->terms.push_back(SolverTerm{st.name, st.cost, st.cost->active_blocks(), {}, {}, {}});
  }
}

void add_prior_terms(const SkinnedPoints& model, const std::vector<PriorTerm>& priors, Solve* s) {
  for (const PriorTerm& pt : priors) {
    claim(pt.name, s);
    if (!pt.cost) throw std::invalid_argument("prior '" + pt.name + "': no cost function");
    const int b = block_index(model, pt.block);
    const auto& sizes = pt.cost->parameter_block_sizes();
    if (sizes.size() != 1 || sizes[0] != model.blocks()[b].size) {
      throw std::invalid_argument("prior '" + pt.name + "': expects one parameter block of size " +
                                  std::to_string(model.blocks()[b].size) + " (block '" + pt.block + "')");
    }
    s->terms.push_back(SolverTerm{pt.name, pt.cost, {b}, {}, {}, {}});
  }
}

void check_stages(const std::vector<SolverStage>& stages, const std::set<std::string>& names) {
  for (const SolverStage& stage : stages) {
    if (!(stage.widen_loss_to_median >= 0.0) || !std::isfinite(stage.widen_loss_to_median)) {
      throw std::invalid_argument("stage '" + stage.name + "': widen_loss_to_median must be finite and >= 0");
    }
    if (!(stage.untaken_step_tolerance >= 0.0) || !std::isfinite(stage.untaken_step_tolerance)) {
      throw std::invalid_argument("stage '" + stage.name + "': untaken_step_tolerance must be finite and >= 0");
    }
    if (stage.widened_max_iterations < 0) {
      throw std::invalid_argument("stage '" + stage.name + "': widened_max_iterations must be >= 0");
    }
    for (const auto& m : stage.weight_multipliers) {
      if (!names.count(m.first)) {
        throw std::invalid_argument("stage '" + stage.name + "': weight multiplier for unknown term '" + m.first + "'");
      }
      if (!(m.second >= 0.0) || !std::isfinite(m.second)) {
        throw std::invalid_argument("stage '" + stage.name + "': multiplier of '" + m.first + "' must be finite and >= 0");
      }
    }
  }
}

/// The ranges whose edges cut the blocks into pieces: what a stage frees, what the rigid start turns.
std::vector<BlockRange> piece_cuts(const SolverOptions& options) {
  std::vector<BlockRange> cuts;
  for (const SolverStage& stage : options.stages) {
    if (!stage.all_free) cuts.insert(cuts.end(), stage.free.begin(), stage.free.end());
  }
  if (options.rigid_init.enabled) cuts.push_back(options.rigid_init.rotation);
  return cuts;
}

/// Every Ceres cost evaluates its whole blocks at `params` (SubBlockCost::set_block_values).
void point_costs_at(const SkinnedPoints& model, Solve* s) {
  for (SolverTerm& t : s->terms) {
    if (!t.ceres_cost) continue;
    std::vector<const double*> values;
    for (int b : t.blocks) values.push_back(s->params.data() + model.blocks()[b].offset);
    t.ceres_cost->set_block_values(std::move(values));
  }
}

/// The closed-form cold start (Kabsch on the rigid init's keypoint term).
void apply_rigid_init(const SkinnedPoints& model, const RigidInitOptions& init, Solve* s) {
  const KeypointErrorFunction* term = nullptr;
  for (std::size_t i = 0; i < s->keypoint_names.size(); ++i) {
    if (s->keypoint_names[i] == init.keypoint_term) term = s->keypoint_costs[i].get();
  }
  if (term == nullptr) {
    throw std::invalid_argument("rigid_init.keypoint_term: no keypoint term named '" + init.keypoint_term + "'");
  }
  rigid_align(model, *term, init.keypoints, init.rotation, init.translation_block, init.min_keypoints, &s->params);
}

/// Per piece: free in this stage (pieces are wholly free or wholly held).
std::vector<char> free_pieces(const SkinnedPoints& model, const SolverStage& stage, const std::vector<Piece>& pieces) {
  const std::vector<ParameterBlock>& blocks = model.blocks();
  std::vector<std::vector<char>> free(blocks.size());
  for (std::size_t b = 0; b < blocks.size(); ++b) free[b].assign(blocks[b].size, stage.all_free ? 1 : 0);
  if (!stage.all_free) {
    for (const BlockRange& r : stage.free) {
      const auto range = resolve_range(model, r);
      const int b = block_index(model, r.block);
      for (int i = range.first; i < range.second; ++i) free[b][i] = 1;
    }
  }
  std::vector<char> piece_free(pieces.size(), 0);
  for (std::size_t id = 0; id < pieces.size(); ++id) piece_free[id] = free[pieces[id].block][pieces[id].begin];
  return piece_free;
}

/// A stage's Ceres problem: the terms that touch a free piece, with their stage multipliers.
struct StageProblem {
  // An evaluation callback makes Ceres copy every evaluation point into the solve's parameters
  // before it evaluates the costs; they then pose the model on that one vector (SubBlockCost).
  struct SharedPoint final : ceres::EvaluationCallback {
    void PrepareForEvaluation(bool, bool) override {}
  } shared_point;
  std::unique_ptr<ceres::Problem> problem;
  std::vector<char> in_problem;  // per piece
  std::set<std::string> terms;   // names of the terms it has
  int residual_blocks = 0;
};

void add_stage_terms(const SkinnedPoints& model, const SolverStage& stage, const std::vector<char>& piece_free,
                     Solve* s, StageProblem* sp) {
  ceres::Problem::Options problem_options;
  problem_options.evaluation_callback = &sp->shared_point;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  sp->problem = std::make_unique<ceres::Problem>(problem_options);
  sp->in_problem.assign(s->pieces.size(), 0);
  for (const SolverTerm& t : s->terms) {
    const double m = multiplier(stage, t.name);
    if (m == 0.0) continue;
    bool touches_free = false;
    for (int id : t.pieces) touches_free |= piece_free[id] != 0;
    if (!touches_free) continue;  // constant cost: nothing to gain
    std::vector<double*> ptrs;
    for (int id : t.pieces) {
      const Piece& p = s->pieces[id];
      ptrs.push_back(s->params.data() + model.blocks()[p.block].offset + p.begin);
      sp->in_problem[id] = 1;
    }
    ceres::LossFunction* loss = m == 1.0 ? nullptr : new ceres::ScaledLoss(nullptr, m, ceres::TAKE_OWNERSHIP);
    sp->problem->AddResidualBlock(t.ceres_cost.get(), loss, ptrs);
    sp->terms.insert(t.name);
    ++sp->residual_blocks;
  }
}

/// Graduated start: the keypoint terms of this stage whose median distance lies beyond their
/// loss's scale (outside its convex range) get widen_loss_to_median x that median, by name.
std::map<std::string, double> widened_losses(const SolverStage& stage, const std::set<std::string>& in_stage,
                                             const Solve& s) {
  std::map<std::string, double> widened;
  if (!(stage.widen_loss_to_median > 0.0)) return widened;
  for (std::size_t i = 0; i < s.keypoint_costs.size(); ++i) {
    const KeypointErrorFunction& cost = *s.keypoint_costs[i];
    if (cost.options().loss == RobustLoss::kNone || !in_stage.count(s.keypoint_names[i])) continue;
    const Eigen::VectorXd d = cost.distances(s.params.data());
    std::vector<double> present;
    for (int k = 0; k < d.size(); ++k) {
      if (std::isfinite(d[k])) present.push_back(d[k]);
    }
    if (present.empty()) continue;
    auto mid = present.begin() + static_cast<std::ptrdiff_t>(present.size() / 2);
    std::nth_element(present.begin(), mid, present.end());
    if (*mid > cost.options().loss_scale) {
      widened[s.keypoint_names[i]] = stage.widen_loss_to_median * *mid / cost.options().loss_scale;
    }
  }
  return widened;
}

/// Costs read their loss scale when Ceres evaluates them: every stage sets every term's.
void set_loss_scales(const std::map<std::string, double>& widened, Solve* s) {
  for (SolverTerm& t : s->terms) {
    if (t.keypoints == nullptr) continue;
    const auto it = widened.find(t.name);
    t.keypoints->set_loss_scale_multiplier(it == widened.end() ? 1.0 : it->second);
  }
}

/// Holds the stage's held pieces constant; returns the free parameter count.
int hold_pieces(const SkinnedPoints& model, const std::vector<char>& piece_free, Solve* s, StageProblem* sp) {
  int free_count = 0;
  for (std::size_t id = 0; id < s->pieces.size(); ++id) {
    if (!sp->in_problem[id]) continue;
    const Piece& p = s->pieces[id];
    if (piece_free[id]) {
      free_count += p.size;
    } else {
      sp->problem->SetParameterBlockConstant(s->params.data() + model.blocks()[p.block].offset + p.begin);
    }
  }
  return free_count;
}

ceres::Solver::Options stage_solver_options(const SolverStage& stage, const SolverOptions& options, int free_count,
                                            bool widened) {
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.use_nonmonotonic_steps = options.nonmonotonic_steps;
  // Few unknowns (a body-only problem): dense Cholesky beats the sparse one's bookkeeping.
  so.linear_solver_type =
      free_count <= kDenseBelow ? ceres::DENSE_NORMAL_CHOLESKY : stage.linear_solver.value_or(options.linear_solver);
  so.sparse_linear_algebra_library_type = sparse_library();
  so.initial_trust_region_radius = stage.initial_trust_region_radius;
  // No Jacobi column scaling: LM's damping (diag of J^T J) and the Cholesky solves are invariant to it.
  so.jacobi_scaling = false;
  so.max_num_iterations = stage.max_iterations;
  if (widened && stage.widened_max_iterations > 0) {
    so.max_num_iterations = std::min(stage.max_iterations, stage.widened_max_iterations);
  }
  // The relative-decrease stop is ours (accepted steps only); Ceres' is kept for exact stalls.
  so.function_tolerance = stage.untaken_step_tolerance > 0.0 ? stage.untaken_step_tolerance : 1e-12;
  so.gradient_tolerance = stage.gradient_tolerance;
  so.parameter_tolerance = stage.parameter_tolerance;
  so.num_threads = options.num_threads;
  so.logging_type = options.log_progress ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
  so.minimizer_progress_to_stdout = options.log_progress;
  return so;
}

void report_summary(const SolverStage& stage, const ceres::Solver::Summary& summary, const RelativeDecreaseStop& stop,
                    StageReport* report) {
  report->iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  report->initial_cost = summary.initial_cost;
  report->final_cost = summary.final_cost;
  report->termination = stop.stopped() ? "Function tolerance reached (an accepted step lowered the cost by <= " +
                                             std::to_string(stage.function_tolerance) + " of it" +
                                             (stage.min_cost_change > 0 ? " or by <= " + std::to_string(stage.min_cost_change) : "") + ")"
                                       : summary.message;
  report->residual_seconds = summary.residual_evaluation_time_in_seconds;
  report->jacobian_seconds = summary.jacobian_evaluation_time_in_seconds;
  report->linear_solver_seconds = summary.linear_solver_time_in_seconds;
  report->residual_blocks = summary.num_residual_blocks_reduced;
  report->parameter_blocks = summary.num_parameter_blocks_reduced;
}

/// Why `stage` does not run, or the empty string.
std::string skip_reason(const SolverStage& stage, const SolverOptions& options, bool after_widened) {
  if (stage.cold_start_only && options.warm_start) return "skipped (warm start)";
  if (stage.only_after_widened_loss && !after_widened) return "skipped (the stage before did not widen a loss)";
  return "";
}

/// One stage: its problem over the free pieces, its losses, Ceres' solve.
StageReport run_stage(const SkinnedPoints& model, const SolverStage& stage, const SolverOptions& options,
                      bool after_widened, Solve* s) {
  const Clock::time_point stage_start = Clock::now();
  StageReport report;
  report.name = stage.name;
  report.termination = skip_reason(stage, options, after_widened);
  if (!report.termination.empty()) {
    report.skipped = true;
    return report;
  }
  const std::vector<char> piece_free = free_pieces(model, stage, s->pieces);
  StageProblem sp;
  add_stage_terms(model, stage, piece_free, s, &sp);
  report.loss_scale_multipliers = widened_losses(stage, sp.terms, *s);
  set_loss_scales(report.loss_scale_multipliers, s);
  if (sp.residual_blocks == 0) {
    report.skipped = true;
    report.termination = "skipped (no term touches a free parameter)";
    return report;
  }
  const int free_count = hold_pieces(model, piece_free, s, &sp);
  ceres::Solver::Options so = stage_solver_options(stage, options, free_count, !report.loss_scale_multipliers.empty());
  RelativeDecreaseStop stop(stage.function_tolerance, stage.min_cost_change);
  so.callbacks.push_back(&stop);
  ceres::Solver::Summary summary;
  ceres::Solve(so, sp.problem.get(), &summary);
  report_summary(stage, summary, stop, &report);
  report.seconds = seconds_since(stage_start);
  return report;
}

/// Costs (on the stated losses), keypoint distances and positions at the final parameters.
void report_result(const SkinnedPoints& model, const FrameTerms& frame, Solve* s, FrameResult* result) {
  result->params = s->params;
  set_loss_scales({}, s);
  for (const SolverTerm& t : s->terms) result->term_costs[t.name] += term_cost(model, t, s->params);
  for (std::size_t i = 0; i < s->keypoint_costs.size(); ++i) {
    const auto& cost = s->keypoint_costs[i];
    const std::string& name = s->keypoint_names[i];
    if (cost->num_residuals() == 0) result->term_costs[name] = 0.0;
    const KeypointErrorFunction::Targets x = cost->model_keypoints(s->params.data());
    result->keypoint_distances[name] = cost->distances(x);
    result->keypoint_positions[name] = x;
  }
  for (const SkinnedTerm& st : frame.skinned) {
    if (!result->term_costs.count(st.name)) result->term_costs[st.name] = 0.0;
  }
}

}  // namespace

std::vector<SolverStage> default_stages(const BlockRange& root_rotation,
                                        const std::string& translation_block,
                                        const std::vector<BlockRange>& body) {
  SolverStage rigid;
  rigid.name = "rigid";
  rigid.free = {root_rotation, BlockRange{translation_block}};
  rigid.max_iterations = 20;
  rigid.function_tolerance = 1e-6;
  rigid.cold_start_only = true;

  SolverStage body_stage;
  body_stage.name = "body";
  body_stage.free = body;
  body_stage.free.push_back(BlockRange{translation_block});
  body_stage.max_iterations = 30;
  body_stage.function_tolerance = 1e-6;

  SolverStage all;
  all.name = "all";
  all.all_free = true;
  all.max_iterations = 50;
  all.function_tolerance = 1e-7;
  return {rigid, body_stage, all};
}

FrameSolver::FrameSolver(std::shared_ptr<const SkinnedPoints> model) : model_(std::move(model)) {
  if (!model_) throw std::invalid_argument("model: null");
}

FrameResult FrameSolver::solve(const FrameTerms& frame, const Eigen::VectorXd& initial,
                               const SolverOptions& options) const {
  const Clock::time_point start = Clock::now();
  const SkinnedPoints& model = *model_;
  check_initial(model, initial, options);
  FrameResult result;
  Solve s;
  add_keypoint_terms(model_, frame.keypoints, options.split_keypoint_terms, &s, &result);
  add_skinned_terms(model, frame.skinned, &s);
  add_prior_terms(model, frame.priors, &s);
  check_stages(options.stages, s.names);
  s.pieces = make_pieces(model, piece_cuts(options), &s.terms);
  split_prior_rows(model, s.pieces, &s.terms);
  s.params = initial;
  point_costs_at(model, &s);
  if (options.rigid_init.enabled && !options.warm_start) {
    apply_rigid_init(model, options.rigid_init, &s);
    result.rigid_init_applied = true;
  }
  bool after_widened = false;  // the stage before ran with widened keypoint losses
  for (const SolverStage& stage : options.stages) {
    result.stages.push_back(run_stage(model, stage, options, after_widened, &s));
    after_widened = !result.stages.back().loss_scale_multipliers.empty();
  }
  report_result(model, frame, &s, &result);
  result.total_seconds = seconds_since(start);
  return result;
}

}  // namespace tc
