// Per-frame fit of a tc::SkinnedPoints model to 3D keypoints (plus any residual on model points
// and priors) with Ceres Levenberg-Marquardt, in stages. Nothing here assumes a block layout:
// stages and priors name the model's blocks (or a sub-range of one, e.g. the root rotation
// inside "pose"). See docs/solver.md.
#pragma once

#include <ceres/cost_function.h>
#include <ceres/types.h>

#include <Eigen/Core>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "costs/keypoint_error_function.h"
#include "costs/skinned_error_function.h"
#include "model/skinned_points.h"
#include "solver/block_range.h"
#include "solver/fit_error.h"

namespace tc {

struct KeypointTerm {
  std::string name;
  KeypointRegressor regressor;
  KeypointErrorFunction::Targets targets;  // (K, 3) metres; NaN rows = missing
  Eigen::VectorXd confidences;             // (K,) >= 0; 0 or NaN = missing
  KeypointErrorOptions options;
};

/// A parameter-space prior (e.g. a PosePriorErrorFunction) acting on one
/// block: a cost function with a single parameter block of that block's size.
struct PriorTerm {
  std::string name;
  std::string block;
  std::shared_ptr<ceres::CostFunction> cost;
};

/// Any residual on model points other than keypoints (seams, point-to-plane pairs, flow): a
/// SkinnedErrorFunction on the solver's model. Shown to Ceres like the keypoint terms.
struct SkinnedTerm {
  std::string name;
  std::shared_ptr<SkinnedErrorFunction> cost;
};

/// A frame's terms. Keypoint terms are the solver's own (it groups them into residual blocks,
/// widens their losses and reports their distances); every other residual is a SkinnedTerm.
struct FrameTerms {
  std::vector<KeypointTerm> keypoints;
  std::vector<SkinnedTerm> skinned;
  std::vector<PriorTerm> priors;
};

struct SolverStage {
  std::string name;
  /// Free parameters; everything else is held constant. The solver cuts blocks at the
  /// edges of these ranges, so held pieces are constant Ceres blocks (no Jacobian columns).
  std::vector<BlockRange> free;
  bool all_free = false;  // every block free (ignores `free`)
  /// Per-term weight multipliers (by term name; absent = 1, 0 drops the term).
  std::map<std::string, double> weight_multipliers;
  /// Graduated start (> 0): each robust keypoint term of the stage whose median keypoint distance
  /// at the stage's start lies beyond its loss's scale (outside the loss's convex range) gets, for
  /// this stage, a scale of this many times that median. A part that moved as a whole since the
  /// last frame, by tens of its sigmas, then stays inside the convex range, where Gauss-Newton
  /// steps are long and accurate; a lone outlier does not move the median.
  double widen_loss_to_median = 0.0;
  /// When this stage widens a loss: at most this many iterations (0: max_iterations). The
  /// widened steps take the gross motion; the stage after it (only_after_widened_loss) refines.
  int widened_max_iterations = 0;
  int max_iterations = 50;
  double function_tolerance = 1e-10;
  /// Also stop when an accepted step lowers the cost by no more than this, in cost units (0:
  /// off). With residuals in units of their noise a change below ~1 is one the data cannot tell.
  double min_cost_change = 0.0;
  double gradient_tolerance = 1e-12;
  double parameter_tolerance = 1e-10;
  bool cold_start_only = false;  // skipped when SolverOptions::warm_start
  /// Skipped unless the stage just before it in the list ran with a widened loss: the finish on
  /// the stated losses.
  bool only_after_widened_loss = false;
  /// > 0: the stage also ends, without taking it, at a trial step that changes the cost by no more
  /// than this fraction of it (Ceres' own function tolerance). For a stage that starts at its
  /// minimum within that (a finish), it saves the Jacobian an accepted step would cost. Not for a
  /// stage that starts far off: there a rejected trial step can come close to the current cost.
  double untaken_step_tolerance = 0.0;
  /// LM's first trust region (Ceres' default is 1e4: far too trusting for a
  /// strongly non-linear pose problem, whose first steps then get rejected).
  double initial_trust_region_radius = 1e4;
  /// This stage's linear solver, if not SolverOptions::linear_solver (small stages still go
  /// dense). Frank's final cold stage frees the identities, whose dense columns make the
  /// normal equations dense too: DENSE_SCHUR then beats the sparse Cholesky.
  std::optional<ceres::LinearSolverType> linear_solver;
};

/// Closed-form cold start: Kabsch on the chosen keypoints of one keypoint
/// term (model keypoints at the initial parameters vs targets), applied to
/// the root rotation (angle-axis, left-composed) and the translation block.
struct RigidInitOptions {
  bool enabled = false;
  std::string keypoint_term;
  std::vector<int> keypoints;  // empty = every keypoint of the term
  BlockRange rotation;         // 3 components: the global (root) rotation
  std::string translation_block = "translation";
  int min_keypoints = 3;       // fewer usable ones throws FitError
};

struct SolverOptions {
  std::vector<SolverStage> stages;
  /// Warm start: skip stages marked cold_start_only and the rigid init (the
  /// caller passes the previous frame's parameters as the initial ones).
  bool warm_start = false;
  RigidInitOptions rigid_init;
  int num_threads = 1;
  // Normal Cholesky rather than QR: the normal equations of these small problems are well scaled.
  ceres::LinearSolverType linear_solver = ceres::DENSE_NORMAL_CHOLESKY;
  bool log_progress = false;
  /// Let LM accept steps that raise the cost a little if the recent ones fell enough
  /// (Ceres' use_nonmonotonic_steps): fewer iterations crawling along curved valleys.
  bool nonmonotonic_steps = false;
  /// Give Ceres each keypoint term as several residual blocks, keypoints grouped by the
  /// parameters they depend on (the normal equations then cost a fraction: docs/solver.md).
  /// The same cost and, up to the order of summation, the same steps; off only to compare.
  bool split_keypoint_terms = true;
};

/// Default stages (docs/solver.md): "rigid" (root rotation + translation,
/// cold start only, 20 iterations), "body" (`body` ranges + translation, 30
/// iterations), "all" (everything, 50 iterations).
std::vector<SolverStage> default_stages(const BlockRange& root_rotation,
                                        const std::string& translation_block,
                                        const std::vector<BlockRange>& body);

struct StageReport {
  std::string name;
  int iterations = 0;  // LM iterations (successful + unsuccessful steps)
  double initial_cost = 0.0;
  double final_cost = 0.0;
  double seconds = 0.0;
  // Ceres' own split of that time (Solver::Summary).
  double residual_seconds = 0.0;
  double jacobian_seconds = 0.0;
  double linear_solver_seconds = 0.0;
  int residual_blocks = 0;   // what Ceres solved: residual and (free) parameter blocks
  int parameter_blocks = 0;
  std::string termination;  // Ceres' message
  bool skipped = false;     // warm start, or no residuals touch a free parameter
  /// Keypoint terms whose loss this stage widened (SolverStage::widen_loss_to_median): the
  /// multiplier of their scale.
  std::map<std::string, double> loss_scale_multipliers;
};

struct FrameResult {
  Eigen::VectorXd params;
  /// 1/2 |r|^2 of each term at the final parameters with its own weights
  /// (stage multipliers not applied), by term name.
  std::map<std::string, double> term_costs;
  /// |x_k - y_k| in metres for every keypoint of each keypoint term (NaN
  /// for missing ones), by term name.
  std::map<std::string, Eigen::VectorXd> keypoint_distances;
  /// The model's keypoints x_k (K, 3) at the final parameters, missing ones too, by term name.
  std::map<std::string, KeypointErrorFunction::Targets> keypoint_positions;
  std::map<std::string, int> missing_keypoints;
  int total_missing = 0;
  std::vector<StageReport> stages;
  double total_seconds = 0.0;
  bool rigid_init_applied = false;
  /// What the fit changed about its input before solving (hands given on the wrong side).
  std::vector<std::string> input_changes;
  /// What the caller should know about this result (e.g. a warm start that fell back to cold).
  std::vector<std::string> warnings;
  /// The plausibility checks' measures by name (solver/result_check.h) and "check_seconds".
  std::map<std::string, double> checks;
};

class FrameSolver {
 public:
  explicit FrameSolver(std::shared_ptr<const SkinnedPoints> model);

  const SkinnedPoints& model() const { return *model_; }

  /// Fits one frame. Deterministic for a given input and thread count.
  /// Throws std::invalid_argument on malformed terms / options, FitError when
  /// the rigid init has too few keypoints.
  FrameResult solve(const FrameTerms& terms, const Eigen::VectorXd& initial,
                    const SolverOptions& options) const;

 private:
  std::shared_ptr<const SkinnedPoints> model_;
};

}  // namespace tc
