// FrameSolver: recovery of known parameters from noiseless and noisy
// keypoints, determinism, stages holding blocks constant, missing keypoints,
// warm start, errors.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <vector>

#include "costs/identity_prior_error_function.h"
#include "costs/parameter_prior.h"
#include "costs/pose_prior_error_function.h"
#include "model/lbs_skinned_points.h"
#include "model/skinning.h"
#include "random_model.h"
#include "solver/frame_solver.h"
#include "solver/sub_block_cost.h"
#include "test_harness.h"

namespace {

struct Scene {
  std::shared_ptr<const tc::LbsSkinnedPoints> points;
  tc::KeypointRegressor regressor;
  Eigen::VectorXd truth;
  tc::KeypointErrorFunction::Targets clean;  // noiseless keypoints of `truth`
};

Scene make_scene(std::uint32_t seed, int num_keypoints = 80) {
  std::mt19937 rng(seed);
  tc_test::RandomModelSpec spec;
  spec.parents = tc_test::body_like_parents();
  spec.num_vertices = 800;
  spec.num_identity = 5;
  spec.num_expressions = 0;
  Scene s;
  s.points = std::make_shared<const tc::LbsSkinnedPoints>(tc_test::make_random_model(spec, seed));
  const tc::LbsModel& m = s.points->model();
  std::uniform_real_distribution<double> uniform(0.2, 1.0);
  for (int k = 0; k < num_keypoints; ++k) {
    std::vector<std::int32_t> ids;
    std::vector<double> w;
    double sum = 0.0;
    for (int i = 0; i < 3; ++i) {
      ids.push_back(static_cast<std::int32_t>(rng() % static_cast<unsigned>(m.num_vertices())));
      sum += (w.emplace_back(uniform(rng)));
    }
    for (double& x : w) x /= sum;
    s.regressor.add_row(ids, w);
  }
  tc::ModelParameters p = tc_test::random_parameters(m, 0.25, rng);
  p.pose.head<3>() = Eigen::Vector3d(0.3, -1.2, 0.6);  // a large global rotation
  s.truth = p.to_vector();
  const tc::KeypointErrorFunction probe(s.points, s.regressor,
                                        tc::KeypointErrorFunction::Targets::Zero(num_keypoints, 3),
                                        Eigen::VectorXd::Ones(num_keypoints));
  s.clean = probe.model_keypoints(s.truth.data());
  return s;
}

tc::SolverOptions default_options() {
  tc::SolverOptions o;
  o.stages = tc::default_stages({"pose", 0, 3}, "translation", {{"pose"}, {"identity"}});
  o.rigid_init.enabled = true;
  o.rigid_init.keypoint_term = "body";
  o.rigid_init.rotation = {"pose", 0, 3};
  return o;
}

tc::FrameTerms keypoint_terms(const Scene& s, const tc::KeypointErrorFunction::Targets& targets,
                              const Eigen::VectorXd& confidences) {
  tc::FrameTerms t;
  t.keypoints.push_back({"body", s.regressor, targets, confidences, {}});
  return t;
}

double max_distance(const Eigen::VectorXd& d) {
  double worst = 0.0;
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    if (std::isfinite(d[i])) worst = std::max(worst, d[i]);
  }
  return worst;
}

TC_TEST(recovers_noiseless_parameters) {
  const Scene s = make_scene(101);
  const tc::FrameSolver solver(s.points);
  const tc::FrameTerms terms = keypoint_terms(s, s.clean, Eigen::VectorXd::Ones(s.clean.rows()));
  const Eigen::VectorXd initial = Eigen::VectorXd::Zero(s.points->num_params());
  const tc::FrameResult r = solver.solve(terms, initial, default_options());
  TC_CHECK(r.rigid_init_applied);
  TC_REQUIRE(r.stages.size() == 3);
  for (const auto& st : r.stages) {
    std::printf("  stage %s: %d iterations, cost %.3g -> %.3g, %.2f ms (%s)\n", st.name.c_str(),
                st.iterations, st.initial_cost, st.final_cost, 1e3 * st.seconds, st.termination.c_str());
  }
  TC_CHECK_LE(max_distance(r.keypoint_distances.at("body")), 1e-6);
  // Everything observable is recovered: compare the posed vertices.
  const tc::LbsModel& m = s.points->model();
  const auto fitted = tc::posed_vertices(m, tc::ModelParameters::from_vector(m, r.params));
  const auto truth = tc::posed_vertices(m, tc::ModelParameters::from_vector(m, s.truth));
  TC_CHECK_LE((fitted - truth).rowwise().norm().maxCoeff(), 1e-5);
  TC_CHECK_LE(r.term_costs.at("body"), 1e-12);
  TC_CHECK(r.total_missing == 0);
}

TC_TEST(noisy_keypoints_fit_sensibly_and_missing_are_counted) {
  const Scene s = make_scene(102);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.005);
  tc::KeypointErrorFunction::Targets targets = s.clean;
  for (Eigen::Index i = 0; i < targets.size(); ++i) targets.data()[i] += noise(rng);
  Eigen::VectorXd conf = Eigen::VectorXd::Ones(targets.rows());
  int missing = 0;
  for (int k = 0; k < targets.rows(); k += 10) {
    if ((k / 10) % 2 == 0) {
      targets(k, 0) = std::nan("");
    } else {
      conf[k] = 0.0;
    }
    ++missing;
  }
  targets(5, 2) = INFINITY;
  ++missing;
  tc::FrameTerms terms = keypoint_terms(s, targets, conf);
  terms.keypoints[0].options.loss = tc::RobustLoss::kCauchy;
  terms.keypoints[0].options.loss_scale = 0.03;
  tc::PosePriorSpec spec = tc::PosePriorErrorFunction::uniform(66, 1e-3, -2.0, 2.0, 1.0);
  for (int i = 0; i < 3; ++i) spec.pull_weight[i] = spec.limit_weight[i] = 0.0;
  terms.priors.push_back({"pose_prior", "pose", std::make_shared<tc::PosePriorErrorFunction>(66, spec)});
  terms.priors.push_back({"identity_prior", "identity", std::make_shared<tc::IdentityPriorErrorFunction>(5, 1e-3)});
  const tc::FrameSolver solver(s.points);
  const tc::FrameResult r =
      solver.solve(terms, Eigen::VectorXd::Zero(s.points->num_params()), default_options());
  TC_CHECK(r.total_missing == missing);
  TC_CHECK(r.missing_keypoints.at("body") == missing);
  TC_CHECK(r.term_costs.count("pose_prior") == 1 && r.term_costs.count("identity_prior") == 1);
  // The solver shows the pose prior to Ceres per joint (rows split by the pieces they touch);
  // the reported cost is still the whole prior's at the result.
  {
    const tc::PosePriorErrorFunction prior(66, spec);
    const double* x[] = {r.params.data() + s.points->blocks()[0].offset};
    TC_REQUIRE(s.points->blocks()[0].name == "pose");
    std::vector<double> res(prior.num_residuals());
    TC_REQUIRE(prior.Evaluate(x, res.data(), nullptr));
    double cost = 0.0;
    for (double v : res) cost += 0.5 * v * v;
    TC_CHECK_NEAR(r.term_costs.at("pose_prior"), cost, 1e-12 + 1e-9 * cost);
    TC_CHECK(r.stages.back().residual_blocks > static_cast<int>(terms.priors.size() + terms.keypoints.size()));
  }
  // Error against the noiseless keypoints (all of them, missing included).
  const tc::KeypointErrorFunction clean(s.points, s.regressor, s.clean,
                                        Eigen::VectorXd::Ones(s.clean.rows()));
  const Eigen::VectorXd d = clean.distances(r.params.data());
  std::printf("  noisy fit: mean error vs clean %.2f mm, max %.2f mm\n", 1e3 * d.mean(), 1e3 * d.maxCoeff());
  // The noise itself has a mean norm of about 8 mm.
  TC_CHECK_LE(d.mean(), 0.007);
  const Eigen::VectorXd dn = r.keypoint_distances.at("body");
  TC_CHECK(std::isnan(dn[0]) && std::isnan(dn[10]) && std::isnan(dn[5]));
}

TC_TEST(deterministic_for_a_thread_count) {
  const Scene s = make_scene(103);
  std::mt19937 rng(9);
  std::normal_distribution<double> noise(0.0, 0.01);
  tc::KeypointErrorFunction::Targets targets = s.clean;
  for (Eigen::Index i = 0; i < targets.size(); ++i) targets.data()[i] += noise(rng);
  tc::FrameTerms terms = keypoint_terms(s, targets, Eigen::VectorXd::Ones(targets.rows()));
  terms.keypoints[0].options.loss = tc::RobustLoss::kHuber;
  const tc::FrameSolver solver(s.points);
  for (int threads : {1, 2}) {
    tc::SolverOptions o = default_options();
    o.num_threads = threads;
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.points->num_params());
    const tc::FrameResult a = solver.solve(terms, zero, o);
    const tc::FrameResult b = solver.solve(terms, zero, o);
    TC_CHECK(std::memcmp(a.params.data(), b.params.data(), sizeof(double) * a.params.size()) == 0);
    TC_CHECK(a.term_costs == b.term_costs);
  }
}

TC_TEST(stages_hold_constant_parameters) {
  const Scene s = make_scene(104);
  const tc::FrameTerms terms = keypoint_terms(s, s.clean, Eigen::VectorXd::Ones(s.clean.rows()));
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 0.1);
  Eigen::VectorXd initial = s.truth;
  for (Eigen::Index i = 0; i < initial.size(); ++i) initial[i] += normal(rng);
  tc::SolverOptions o;
  tc::SolverStage stage;
  stage.name = "partial";
  stage.free = {{"pose", 0, 3}, {"pose", 9, 12}, {"translation"}};
  o.stages = {stage};
  const tc::FrameSolver solver(s.points);
  const tc::FrameResult r = solver.solve(terms, initial, o);
  TC_REQUIRE(r.stages.size() == 1 && r.stages[0].iterations > 0);
  int changed = 0;
  for (Eigen::Index i = 0; i < initial.size(); ++i) {
    const bool free = i < 3 || (i >= 9 && i < 12) || i >= initial.size() - 3;
    if (free) {
      changed += r.params[i] != initial[i];
    } else {
      TC_CHECK(std::memcmp(&r.params[i], &initial[i], sizeof(double)) == 0);
    }
  }
  TC_CHECK(changed == 9);
  TC_CHECK_LE(r.stages[0].final_cost, r.stages[0].initial_cost);
}

TC_TEST(warm_start_skips_rigid_stage) {
  const Scene s = make_scene(105);
  const tc::FrameTerms terms = keypoint_terms(s, s.clean, Eigen::VectorXd::Ones(s.clean.rows()));
  std::mt19937 rng(4);
  std::normal_distribution<double> normal(0.0, 0.03);
  Eigen::VectorXd initial = s.truth;
  for (Eigen::Index i = 0; i < initial.size(); ++i) initial[i] += normal(rng);
  tc::SolverOptions o = default_options();
  o.warm_start = true;
  const tc::FrameResult r = tc::FrameSolver(s.points).solve(terms, initial, o);
  TC_CHECK(!r.rigid_init_applied);
  TC_CHECK(r.stages[0].skipped && r.stages[0].iterations == 0);
  TC_CHECK_LE(max_distance(r.keypoint_distances.at("body")), 1e-6);
}

TC_TEST(a_widened_stage_takes_a_whole_shift_and_the_finish_keeps_the_stated_loss) {
  // Every target 0.3 m off (a part that moved as a whole, 15 loss scales) and one outlier 5 m
  // off: the first stage widens the Cauchy loss to 1.5x the median distance (the outlier does not
  // move it), the second finishes on the stated loss, and the reported cost is the stated one.
  const Scene s = make_scene(107);
  tc::KeypointErrorFunction::Targets targets = s.clean;
  targets.rowwise() += Eigen::RowVector3d(0.3, 0.0, 0.0);
  targets.row(5) += Eigen::RowVector3d(0.0, 5.0, 0.0);
  tc::FrameTerms terms = keypoint_terms(s, targets, Eigen::VectorXd::Ones(s.clean.rows()));
  terms.keypoints[0].options.loss = tc::RobustLoss::kCauchy;
  terms.keypoints[0].options.loss_scale = 0.02;
  tc::SolverOptions o;
  tc::SolverStage wide;
  wide.name = "wide";
  wide.all_free = true;
  wide.widen_loss_to_median = 1.5;
  tc::SolverStage finish = wide;
  finish.name = "finish";
  finish.widen_loss_to_median = 0.0;
  finish.only_after_widened_loss = true;
  o.stages = {wide, finish};
  const tc::FrameSolver solver(s.points);
  const tc::FrameResult r = solver.solve(terms, s.truth, o);
  TC_REQUIRE(r.stages.size() == 2);
  TC_REQUIRE(r.stages[0].loss_scale_multipliers.count("body") == 1);
  TC_CHECK_NEAR(r.stages[0].loss_scale_multipliers.at("body"), 1.5 * 0.3 / 0.02, 1e-9);
  TC_CHECK(!r.stages[1].skipped && r.stages[1].loss_scale_multipliers.empty());
  // What Ceres minimised: the first stage starts on the Cauchy cost at scale 1.5 x 0.3 m, the
  // finish on the stated one (scale 0.02 m) at the first stage's end.
  auto cauchy = [](const Eigen::VectorXd& distances, double a) {
    double c = 0.0;
    for (Eigen::Index k = 0; k < distances.size(); ++k) c += 0.5 * a * a * std::log1p(distances[k] * distances[k] / (a * a));
    return c;
  };
  Eigen::VectorXd start = Eigen::VectorXd::Constant(s.clean.rows(), 0.3);
  start[5] = std::hypot(0.3, 5.0);
  TC_CHECK_NEAR(r.stages[0].initial_cost, cauchy(start, 0.45), 1e-9 * r.stages[0].initial_cost);
  tc::SolverOptions first_only = o;
  first_only.stages = {wide};
  const tc::FrameResult after_first = solver.solve(terms, s.truth, first_only);
  TC_CHECK_NEAR(r.stages[1].initial_cost, cauchy(after_first.keypoint_distances.at("body"), 0.02),
                1e-9 * r.stages[1].initial_cost);
  const Eigen::VectorXd d = r.keypoint_distances.at("body");
  double inlier_worst = 0.0, stated = 0.0;
  for (Eigen::Index k = 0; k < d.size(); ++k) {
    if (k != 5) inlier_worst = std::max(inlier_worst, d[k]);
    stated += 0.5 * 0.02 * 0.02 * std::log1p(d[k] * d[k] / (0.02 * 0.02));
  }
  TC_CHECK_LE(inlier_worst, 1e-4);
  TC_CHECK(d[5] > 4.9);
  TC_CHECK_NEAR(r.term_costs.at("body"), stated, 1e-9 * stated);
  // Targets where the model is: nothing to widen, and the finish is skipped.
  const tc::FrameTerms at_rest = [&] {
    tc::FrameTerms t = keypoint_terms(s, s.clean, Eigen::VectorXd::Ones(s.clean.rows()));
    t.keypoints[0].options = terms.keypoints[0].options;
    return t;
  }();
  const tc::FrameResult still = solver.solve(at_rest, s.truth, o);
  TC_CHECK(still.stages[0].loss_scale_multipliers.empty());
  TC_CHECK(still.stages[1].skipped);
  // Nor a shift inside the loss's scale (15 mm against 20 mm): it is in the convex range already.
  tc::FrameTerms near = at_rest;
  near.keypoints[0].targets.rowwise() += Eigen::RowVector3d(0.0, 0.015, 0.0);
  const tc::FrameResult inside = solver.solve(near, s.truth, o);
  TC_CHECK(inside.stages[0].loss_scale_multipliers.empty() && inside.stages[1].skipped);
  // A finish that may leave a step untaken: one that would change the cost by less than half of
  // it is not taken (Ceres' function tolerance), and the first stage's fit stands, to the bit.
  tc::SolverOptions lazy = o;
  lazy.stages[1].untaken_step_tolerance = 0.5;
  const tc::FrameResult untaken = solver.solve(terms, s.truth, lazy);
  TC_CHECK(untaken.stages[1].iterations == 1 && r.stages[1].iterations > 1);
  TC_CHECK((untaken.params.array() == after_first.params.array()).all());
  // A widened stage's own step budget; the finish refines to the same fit.
  tc::SolverOptions capped = o;
  capped.stages[0].widened_max_iterations = 1;
  const tc::FrameResult short_first = solver.solve(terms, s.truth, capped);
  // (Ceres counts the start as a successful step: one step reports 2.)
  TC_CHECK(short_first.stages[0].iterations == 2 && r.stages[0].iterations > 2);
  TC_CHECK_LE(max_distance(short_first.keypoint_distances.at("body").head(5)), 1e-4);
  o.stages[0].widen_loss_to_median = -1.0;
  TC_CHECK_THROWS(solver.solve(terms, s.truth, o), std::invalid_argument, "widen_loss_to_median");
}

TC_TEST(bad_input_is_refused) {
  const Scene s = make_scene(106);
  Eigen::VectorXd conf = Eigen::VectorXd::Zero(s.clean.rows());
  conf[0] = conf[1] = 1.0;
  const tc::FrameSolver solver(s.points);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.points->num_params());
  TC_CHECK_THROWS(solver.solve(keypoint_terms(s, s.clean, conf), zero, default_options()),
                  tc::FitError, "too few keypoints");
  tc::SolverOptions o = default_options();
  o.stages[1].free.push_back({"body_pose"});
  const tc::FrameTerms ok = keypoint_terms(s, s.clean, Eigen::VectorXd::Ones(s.clean.rows()));
  TC_CHECK_THROWS(solver.solve(ok, zero, o), std::invalid_argument, "body_pose");
  o = default_options();
  o.stages[0].weight_multipliers["nope"] = 2.0;
  TC_CHECK_THROWS(solver.solve(ok, zero, o), std::invalid_argument, "nope");
  TC_CHECK_THROWS(solver.solve(ok, Eigen::VectorXd::Zero(3), default_options()),
                  std::invalid_argument, "initial");
}

}  // namespace

// A cost shown to Ceres over pieces of its blocks (solver/sub_block_cost) and the columns a
// cost on model points depends on (SkinnedErrorFunction::columns_moving).
namespace {

tc::LbsModel chain_model() {
  tc_test::RandomModelSpec spec;
  spec.num_vertices = 120;
  spec.parents = tc_test::body_like_parents();
  return tc_test::make_random_model(spec, 5);
}

}  // namespace

TC_TEST(columns_moving_are_the_ancestors_of_the_skinning_joints) {
  const auto points = std::make_shared<const tc::LbsSkinnedPoints>(chain_model());
  const tc::LbsModel& m = points->model();
  for (std::int32_t v : {0, 17, 119}) {
    tc::KeypointRegressor reg;
    reg.add_row({v}, {1.0});
    const tc::KeypointErrorFunction cost(points, reg, tc::KeypointErrorFunction::Targets::Zero(1, 3),
                                         Eigen::VectorXd::Ones(1));
    std::vector<char> expected(m.num_joints(), 0);
    for (int e = m.skin_indptr[v]; e < m.skin_indptr[v + 1]; ++e) {
      for (int j = m.skin_joints[e]; j >= 0; j = m.parents[j]) expected[j] = 1;
    }
    const auto used = cost.columns_moving();
    TC_REQUIRE(used.size() == cost.active_blocks().size());
    for (std::size_t i = 0; i < used.size(); ++i) {
      const tc::ParameterBlock& b = points->blocks()[cost.active_blocks()[i]];
      for (int c = 0; c < b.size; ++c) {
        const char want = b.name == "pose" ? expected[c / 3] : 1;
        TC_CHECK(used[i][c] == want);
      }
    }
  }
}

TC_TEST(sub_block_cost_matches_the_whole_cost_on_its_pieces) {
  const auto points = std::make_shared<const tc::LbsSkinnedPoints>(chain_model());
  const tc::LbsModel& m = points->model();
  std::mt19937 rng(9);
  tc::KeypointRegressor reg;
  reg.add_row({3, 40}, {0.5, 0.5});
  reg.add_row({77}, {1.0});
  const Eigen::VectorXd x = tc_test::random_parameters(m, 0.3, rng).to_vector();
  const tc::KeypointErrorFunction cost(points, reg, tc::KeypointErrorFunction::Targets::Constant(2, 3, 0.1),
                                       Eigen::VectorXd::Ones(2));
  const auto used = cost.columns_moving();
  // Pieces: the used joints of the pose block one by one, other blocks whole, and one held piece.
  std::vector<std::vector<tc::BlockPiece>> pieces(cost.active_blocks().size());
  std::vector<const double*> piece_values;
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    const tc::ParameterBlock& b = points->blocks()[cost.active_blocks()[i]];
    if (b.name == "pose") {
      for (int j = 0; j < m.num_joints(); ++j) {
        if (used[i][3 * j]) pieces[i].push_back({3 * j, 3});
      }
    } else {
      pieces[i].push_back({0, b.size});
    }
    for (const tc::BlockPiece& p : pieces[i]) piece_values.push_back(x.data() + b.offset + p.begin);
  }
  const tc::SubBlockCost wrapped(&cost, pieces);
  TC_REQUIRE(wrapped.num_residuals() == cost.num_residuals());
  const int rows = cost.num_residuals();
  // Whole cost at x.
  std::vector<const double*> whole;
  std::vector<std::vector<double>> whole_jac;
  std::vector<double*> whole_ptrs;
  for (int b : cost.active_blocks()) {
    whole.push_back(x.data() + points->blocks()[b].offset);
    whole_jac.emplace_back(rows * points->blocks()[b].size);
  }
  for (auto& j : whole_jac) whole_ptrs.push_back(j.data());
  std::vector<double> r_whole(rows), r_wrapped(rows);
  TC_REQUIRE(cost.Evaluate(whole.data(), r_whole.data(), whole_ptrs.data()));
  // Wrapped, with the Jacobian of the first piece not asked for (a held piece).
  std::vector<std::vector<double>> piece_jac;
  std::vector<double*> piece_ptrs;
  for (std::size_t i = 0, k = 0; i < pieces.size(); ++i) {
    for (const tc::BlockPiece& p : pieces[i]) {
      piece_jac.emplace_back(rows * p.size, 7.0);
      piece_ptrs.push_back(k++ == 0 ? nullptr : piece_jac.back().data());
    }
  }
  TC_REQUIRE(wrapped.Evaluate(piece_values.data(), r_wrapped.data(), piece_ptrs.data()));
  for (int r = 0; r < rows; ++r) TC_CHECK_NEAR(r_wrapped[r], r_whole[r], 1e-14);
  for (std::size_t i = 0, k = 0; i < pieces.size(); ++i) {
    const int size = points->blocks()[cost.active_blocks()[i]].size;
    for (const tc::BlockPiece& p : pieces[i]) {
      if (piece_ptrs[k] != nullptr) {
        for (int r = 0; r < rows; ++r) {
          for (int c = 0; c < p.size; ++c) TC_CHECK(piece_jac[k][r * p.size + c] == whole_jac[i][r * size + p.begin + c]);
        }
      } else {
        TC_CHECK(piece_jac[k][0] == 7.0);  // untouched
      }
      ++k;
    }
  }
  // Some rows only: the same values and Jacobian rows, in the chosen order.
  const std::vector<int> chosen = {1, 4, rows - 1};
  const tc::SubBlockCost some(&cost, pieces, chosen);
  TC_REQUIRE(some.num_residuals() == 3);
  std::vector<double> r_some(3);
  std::vector<std::vector<double>> some_jac;
  std::vector<double*> some_ptrs;
  for (const auto& block : pieces) {
    for (const tc::BlockPiece& p : block) {
      some_jac.emplace_back(3 * p.size, 7.0);
      some_ptrs.push_back(some_jac.back().data());
    }
  }
  TC_REQUIRE(some.Evaluate(piece_values.data(), r_some.data(), some_ptrs.data()));
  for (std::size_t i = 0, k = 0; i < pieces.size(); ++i) {
    const int size = points->blocks()[cost.active_blocks()[i]].size;
    for (const tc::BlockPiece& p : pieces[i]) {
      for (int r = 0; r < 3; ++r) {
        TC_CHECK_NEAR(r_some[r], r_whole[chosen[r]], 1e-14);
        for (int c = 0; c < p.size; ++c) TC_CHECK(some_jac[k][r * p.size + c] == whole_jac[i][chosen[r] * size + p.begin + c]);
      }
      ++k;
    }
  }
  TC_CHECK_THROWS(tc::SubBlockCost(&cost, pieces, std::vector<int>{3, 1}), std::invalid_argument, "ascending");
  TC_CHECK_THROWS(tc::SubBlockCost(&cost, pieces, std::vector<int>{rows}), std::invalid_argument, "below");
  // Bad pieces are refused.
  TC_CHECK_THROWS(tc::SubBlockCost(&cost, {}), std::invalid_argument, "one list per block");
  auto overlapping = pieces;
  overlapping[0] = {{0, 6}, {3, 3}};
  TC_CHECK_THROWS(tc::SubBlockCost(&cost, overlapping), std::invalid_argument, "ascending, disjoint");
}

/// A prior that counts its evaluations.
class CountingPrior final : public ceres::CostFunction {
 public:
  explicit CountingPrior(std::vector<tc::ComponentPrior> c) : inner_(std::move(c)) {
    set_num_residuals(inner_.num_residuals());
    mutable_parameter_block_sizes()->push_back(inner_.size());
  }
  bool Evaluate(double const* const* p, double* r, double** j) const override {
    ++calls;
    return inner_.Evaluate(p, r, j);
  }
  const tc::ParameterPriorErrorFunction& inner() const { return inner_; }
  mutable int calls = 0;

 private:
  tc::ParameterPriorErrorFunction inner_;
};

TC_TEST(row_groups_of_one_prior_share_its_evaluation_and_never_a_stale_one) {
  // Two priors over the same 6-component block, each split into two row groups; the groups of a
  // prior share an id and, as in the solver, see the solver's whole block (set_block_values).
  // Whatever the order and points, each group must give its prior's own rows.
  std::vector<tc::ComponentPrior> ca(6), cb(6);
  for (int i = 0; i < 6; ++i) {
    ca[i].target = 0.1 * i;
    ca[i].pull_weight = 1.0 + i;
    cb[i].target = -0.2 * i;  // a different prior: at the same point it must not reuse a's values
    cb[i].pull_weight = 2.0;
  }
  const CountingPrior a(ca), b(cb);
  const std::vector<std::vector<tc::BlockPiece>> first{{{0, 3}}}, second{{{3, 3}}};
  const std::uint64_t ida = tc::SubBlockCost::next_row_group_id(), idb = tc::SubBlockCost::next_row_group_id();
  TC_REQUIRE(ida != idb && ida != 0);
  tc::SubBlockCost a0(&a, first, {0, 1, 2}, ida), a1(&a, second, {3, 4, 5}, ida);
  tc::SubBlockCost b0(&b, first, {0, 1, 2}, idb), b1(&b, second, {3, 4, 5}, idb);
  std::vector<double> current(6);  // the solver's parameter block
  for (tc::SubBlockCost* g : {&a0, &a1, &b0, &b1}) g->set_block_values({current.data()});
  const std::vector<double> x1{0.3, -0.1, 0.7, 0.2, 0.0, -0.4}, x2{1.0, 2.0, 3.0, 4.0, 5.0, 6.0};
  auto check = [&current](const CountingPrior& whole, const tc::SubBlockCost& group, int first_row,
                          const std::vector<double>& x, bool with_jacobian) {
    current = x;
    std::vector<double> r_whole(6), j_whole(36), r(3), j(9, 7.0);
    const double* wp[] = {x.data()};
    double* wj[] = {j_whole.data()};
    TC_REQUIRE(whole.inner().Evaluate(wp, r_whole.data(), wj));
    const double* gp[] = {current.data() + first_row};
    double* gj[] = {j.data()};
    TC_REQUIRE(group.Evaluate(gp, r.data(), with_jacobian ? gj : nullptr));
    for (int k = 0; k < 3; ++k) {
      TC_CHECK_NEAR(r[k], r_whole[first_row + k], 1e-15);
      for (int c = 0; c < 3; ++c) {
        TC_CHECK(j[3 * k + c] == (with_jacobian ? j_whole[6 * (first_row + k) + first_row + c] : 7.0));
      }
    }
  };
  check(a, a0, 0, x1, true);
  check(a, a1, 3, x1, false);  // served from a0's evaluation
  TC_CHECK(a.calls == 1);
  check(b, b0, 0, x1, false);  // same point, other prior: its own evaluation
  check(b, b1, 3, x1, true);   // b0's had no Jacobian: evaluated again
  TC_CHECK(b.calls == 2);
  check(a, a1, 3, x2, true);   // new point
  check(a, a0, 0, x1, true);   // back to the old point: not the stale x2 values
  check(a, a0, 0, x2, false);
  TC_CHECK(a.calls == 4);
}
