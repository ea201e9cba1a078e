#include "solver/frank_fit.h"

#include <cmath>
#include <ctime>
#include <stdexcept>

#include "costs/seam_error_function.h"
#include "solver/fit_stages.h"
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

const BodyBlocks& frank_body() {
  static const BodyBlocks body{{"translation", "body_pose", "body_identity"}};
  return body;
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
  problem.solver.stages = make_stages(*model, o, roles, problem.seen_blocks, frank_body());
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
  const Eigen::VectorXd start = o.warm_start ? initial : cold_start(*model, sets, problem.seen_blocks, o, initial);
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
