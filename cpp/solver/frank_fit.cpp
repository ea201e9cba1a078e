#include "solver/frank_fit.h"

#include <stdexcept>

#include "costs/seam_error_function.h"
#include "solver/fit_stages.h"
#include "solver/frank_priors.h"
#include "solver/hand_sides.h"

namespace tc {
namespace {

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
                      const Eigen::VectorXd& initial, const FrankFitOptions& o, const FrameTerms& extra) {
  std::vector<FrankKeypointSet> sets = given;
  HandSideChanges changes;
  if (o.fix_hand_sides) changes = fix_hand_sides(*model, &sets);
  const FrankProblem problem = build_frank_problem(model, sets, o);
  check_initial(*model, initial);
  const Eigen::VectorXd start = o.warm_start ? initial : cold_start(*model, sets, problem.seen_blocks, o, initial);
  FrameTerms terms = problem.terms;
  if (o.warm_start) add_temporal_priors(*model, initial, o, &terms);
  append_terms(extra, &terms);
  FrameResult result = FrameSolver(model).solve(terms, start, problem.solver);
  report_as_given(changes, &result);
  return result;
}

}  // namespace tc
