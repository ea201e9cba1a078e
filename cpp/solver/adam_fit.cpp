#include "solver/adam_fit.h"

#include "solver/fit_stages.h"
#include "solver/frank_priors.h"
#include "solver/hand_sides.h"
#include "solver/keypoint_plausibility.h"
#include "solver/result_check.h"
#include "solver/start_check.h"

namespace tc {
namespace {

/// The body stage frees the body's pose and Adam's one shape: with K_A components for the whole
/// person, the body's keypoints already tell most of them.
const BodyBlocks& adam_body() {
  static const BodyBlocks body{{"translation", "body_pose", "identity"}};
  return body;
}

/// ICP's signature of each skin vertex (IcpModel): the blocks that move it and its strongest joint.
std::vector<std::uint64_t> icp_signatures(const AdamModel& model) {
  const LbsModel& m = model.lbs;
  std::vector<std::uint64_t> signature(model.skin_vertices, 0);
  for (int i = 0; i < model.skin_vertices; ++i) {
    std::uint64_t bits = 0;
    for (int b : model.blocks_moving({i})) bits |= std::uint64_t{1} << b;
    int joint = -1;
    double best = 0.0;
    for (int e = m.skin_indptr[i]; e < m.skin_indptr[i + 1]; ++e) {
      if (m.skin_weights[e] > best) {
        best = m.skin_weights[e];
        joint = m.skin_joints[e];
      }
    }
    signature[i] = (bits & 0xffffffffu) | (static_cast<std::uint64_t>(joint + 1) << 32);
  }
  return signature;
}

}  // namespace

void use_keypoint_points(const AdamModel& model, std::vector<KeypointSet>* sets) {
  for (KeypointSet& s : *sets) {
    const FitModel::KeypointConvention* c = model.convention(s.name);
    if (c == nullptr || s.regressor.row_begin != c->indptr || s.regressor.point_ids != c->ids ||
        s.regressor.weights != c->weights) {
      continue;  // another regressor: over the vertices as given
    }
    const int k = static_cast<int>(c->indptr.size()) - 1;
    s.regressor.row_begin.resize(k + 1);
    s.regressor.point_ids.resize(k);
    s.regressor.weights.assign(k, 1.0);
    for (int r = 0; r <= k; ++r) s.regressor.row_begin[r] = r;
    for (int r = 0; r < k; ++r) s.regressor.point_ids[r] = model.keypoint_point_id(s.name, r);
  }
}

FitProblem build_adam_problem(const std::shared_ptr<const AdamModel>& model, const std::vector<KeypointSet>& sets,
                              const FrankFitOptions& o) {
  check_fit_options(o);
  FitProblem problem;
  TermRoles roles;
  add_keypoint_terms(sets, o, &problem.terms, &roles);
  add_frank_priors(*model, o, &problem.terms);
  problem.solver = solver_options(o, roles);
  problem.seen_blocks = seen_part_blocks(*model, sets);
  problem.solver.stages = make_stages(*model, o, roles, problem.seen_blocks, adam_body());
  return problem;
}

FrameResult fit_adam(std::shared_ptr<const AdamModel> model, const std::vector<KeypointSet>& given,
                     const Eigen::VectorXd& given_initial, const FrankFitOptions& given_options) {
  std::vector<KeypointSet> sets = given;
  const FitStart checked = checked_start(*model, sets, given_initial, given_options);
  const FrankFitOptions& o = checked.options;
  const Eigen::VectorXd& initial = checked.initial;
  std::vector<std::string> warnings = checked.warnings;
  for (const std::string& w : check_keypoint_sets(*model, &sets)) warnings.push_back(w);
  HandSideChanges changes;
  if (o.fix_hand_sides) changes = fix_hand_sides(*model, &sets);
  use_keypoint_points(*model, &sets);
  const FitProblem problem = build_adam_problem(model, sets, o);
  const Eigen::VectorXd start = o.warm_start ? initial : cold_start(*model, sets, problem.seen_blocks, o, initial);
  FrameTerms terms = problem.terms;
  if (o.warm_start) add_temporal_priors(*model, initial, o, &terms);
  FrameResult result = FrameSolver(model).solve(terms, start, problem.solver);
  require_finite_result(result);
  report_as_given(changes, &result);
  result.warnings = warnings;
  check_result(*model, sets, o, &result);
  return result;
}

}  // namespace tc

namespace tc {

FrameResult fit_adam_icp(std::shared_ptr<const AdamModel> model, const std::vector<KeypointSet>& given,
                         const Eigen::VectorXd& given_initial, const FrankFitOptions& given_options,
                         const PointCloud& cloud,
                         IcpReport* report) {
  check_icp_options(given_options.icp);
  cloud.check();
  IcpReport local_report;
  IcpReport& rep = report != nullptr ? *report : local_report;
  rep = IcpReport{};
  std::vector<KeypointSet> sets = given;
  const FitStart start = checked_start(*model, given, given_initial, given_options);
  const Eigen::VectorXd& initial = start.initial;
  FrankFitOptions options = start.options;
  std::vector<std::string> warnings = start.warnings;
  for (const std::string& w : check_keypoint_sets(*model, &sets)) warnings.push_back(w);
  HandSideChanges changes;
  if (options.fix_hand_sides) changes = fix_hand_sides(*model, &sets);
  options.fix_hand_sides = false;  // settled once, for the keypoint fit and the ICP stages alike
  use_keypoint_points(*model, &sets);
  FrameResult result = fit_adam(model, sets, initial, options);
  FrankFitOptions cold = options;
  cold.warm_start = false;
  cold.adam_identity_components = -1;  // the surface tells every component
  FitProblem problem = build_adam_problem(model, sets, cold);
  as_icp_problem(options.icp, adam_body(), &problem);
  if (options.warm_start) add_temporal_priors(*model, initial, options, &problem.terms);
  std::vector<int> part(model->vertex_part.begin(), model->vertex_part.begin() + model->skin_vertices);
  const IcpModel view{model, model->skin_vertices, std::move(part), icp_signatures(*model)};
  result = refine_with_icp(view, problem, sets, options, cloud, std::move(result), &rep);
  result.warnings = warnings;
  result.checks.clear();
  check_result(*model, sets, options, &result);
  report_as_given(changes, &result);
  return result;
}

}  // namespace tc
