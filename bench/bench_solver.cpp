// bench_solver [FRAMES]: per-frame fit time of FrameSolver on a synthetic
// body-sized model (22 joints, 13380 vertices, K = 20 identity components),
// 25 keypoints regressed from 10 nearby vertices each. Reports the median
// cold-start and warm-start fit times (single thread), DENSE_QR against
// DENSE_NORMAL_CHOLESKY, and analytic against Ceres autodiff Jacobians (one
// Jacobian evaluation, and one whole LM solve of the same problem).
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <vector>

#include "costs/autodiff_keypoint_cost.h"
#include "costs/identity_prior_error_function.h"
#include "costs/pose_prior_error_function.h"
#include "model/lbs_skinned_points.h"
#include "random_model.h"
#include "solver/frame_solver.h"
#include "solver/rigid_fit.h"

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

/// 25 keypoints, each the mean of a random vertex's 10 nearest vertices.
tc::KeypointRegressor make_regressor(const tc::LbsModel& m, std::mt19937& rng) {
  tc::KeypointRegressor reg;
  for (int k = 0; k < 25; ++k) {
    const int centre = static_cast<int>(rng() % static_cast<unsigned>(m.num_vertices()));
    std::vector<std::pair<double, int>> d;
    for (int i = 0; i < m.num_vertices(); ++i) d.push_back({(m.vertices.row(i) - m.vertices.row(centre)).squaredNorm(), i});
    std::partial_sort(d.begin(), d.begin() + 10, d.end());
    std::vector<std::int32_t> ids;
    for (int i = 0; i < 10; ++i) ids.push_back(d[i].second);
    reg.add_row(ids, std::vector<double>(10, 0.1));
  }
  return reg;
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 30;
  tc_test::RandomModelSpec spec;
  spec.parents = tc_test::body_like_parents();
  spec.num_vertices = 13380;
  spec.num_identity = 20;
  spec.num_expressions = 0;
  spec.num_faces = 100;
  auto model = std::make_shared<const tc::LbsModel>(tc_test::make_random_model(spec, 1));
  auto points = std::make_shared<const tc::LbsSkinnedPoints>(model);
  const int num_params = points->num_params();
  std::mt19937 rng(2);
  const tc::KeypointRegressor reg = make_regressor(*model, rng);
  const tc::KeypointErrorFunction probe(points, reg, tc::KeypointErrorFunction::Targets::Zero(25, 3),
                                        Eigen::VectorXd::Ones(25));
  std::printf("model: %d joints, %d vertices, K=%d, P=%d; 25 keypoints x 10 vertices (%zu points)\n",
              model->num_joints(), model->num_vertices(), model->num_identity(), num_params,
              probe.points().size());

  // Terms: keypoints (Cauchy, 3 cm) plus weak priors.
  auto terms_for = [&](const tc::KeypointErrorFunction::Targets& targets) {
    tc::FrameTerms t;
    tc::KeypointErrorOptions ko;
    ko.loss = tc::RobustLoss::kCauchy;
    ko.loss_scale = 0.03;
    t.keypoints.push_back({"body", reg, targets, Eigen::VectorXd::Ones(25), ko});
    tc::PosePriorSpec ps = tc::PosePriorErrorFunction::uniform(66, 0.01, -2.0, 2.0, 1.0);
    for (int i = 0; i < 3; ++i) ps.pull_weight[i] = ps.limit_weight[i] = 0.0;
    t.priors.push_back({"pose_prior", "pose", std::make_shared<tc::PosePriorErrorFunction>(66, ps)});
    t.priors.push_back({"identity_prior", "identity", std::make_shared<tc::IdentityPriorErrorFunction>(20, 0.01)});
    return t;
  };
  tc::SolverOptions options;
  options.stages = tc::default_stages({"pose", 0, 3}, "translation", {{"pose"}, {"identity"}});
  options.rigid_init.enabled = true;
  options.rigid_init.keypoint_term = "body";
  options.rigid_init.rotation = {"pose", 0, 3};
  const tc::FrameSolver solver(points);
  std::normal_distribution<double> noise(0.0, 0.005);

  // A sequence: smooth motion around a random pose.
  std::vector<Eigen::VectorXd> truths;
  Eigen::VectorXd x = tc_test::random_parameters(*model, 0.3, rng).to_vector();
  std::normal_distribution<double> step(0.0, 0.02);
  for (int f = 0; f < frames; ++f) {
    for (int i = 0; i < 66; ++i) x[i] += step(rng);
    for (int i = 0; i < 3; ++i) x[num_params - 3 + i] += step(rng);
    truths.push_back(x);
  }
  std::vector<tc::KeypointErrorFunction::Targets> targets;
  for (const auto& t : truths) {
    auto y = probe.model_keypoints(t.data());
    for (Eigen::Index i = 0; i < y.size(); ++i) y.data()[i] += noise(rng);
    targets.push_back(y);
  }

  for (ceres::LinearSolverType ls : {ceres::DENSE_QR, ceres::DENSE_NORMAL_CHOLESKY}) {
    options.linear_solver = ls;
    std::vector<double> cold, warm, cold_err, iters;
    Eigen::VectorXd previous;
    for (int f = 0; f < frames; ++f) {
      const tc::FrameTerms terms = terms_for(targets[f]);
      Clock::time_point t0 = Clock::now();
      const tc::FrameResult rc = solver.solve(terms, Eigen::VectorXd::Zero(num_params), options);
      cold.push_back(ms_since(t0));
      int it = 0;
      for (const auto& s : rc.stages) it += s.iterations;
      iters.push_back(it);
      cold_err.push_back(rc.keypoint_distances.at("body").mean());
      if (f > 0) {
        tc::SolverOptions wo = options;
        wo.warm_start = true;
        t0 = Clock::now();
        const tc::FrameResult rw = solver.solve(terms, previous, wo);
        warm.push_back(ms_since(t0));
        previous = rw.params;
      } else {
        previous = rc.params;
      }
    }
    std::printf("%-22s cold median %.2f ms (%.0f LM iterations, mean residual %.1f mm), warm median %.2f ms\n",
                ls == ceres::DENSE_QR ? "DENSE_QR:" : "DENSE_NORMAL_CHOLESKY:", median(cold),
                median(iters), 1e3 * median(cold_err), median(warm));
  }

  // Analytic against autodiff: one evaluation with every Jacobian block.
  const tc::KeypointErrorFunction analytic(points, reg, targets[0], Eigen::VectorXd::Ones(25));
  const auto autodiff = tc::make_autodiff_keypoint_cost(model, reg, targets[0], Eigen::VectorXd::Ones(25));
  std::vector<std::vector<double>> blocks;
  for (const auto& b : points->blocks()) blocks.emplace_back(truths[0].data() + b.offset, truths[0].data() + b.offset + b.size);
  std::vector<const double*> ptrs;
  for (auto& b : blocks) ptrs.push_back(b.data());
  std::vector<double> r(analytic.num_residuals());
  std::vector<std::vector<double>> jac;
  std::vector<double*> jptrs;
  for (auto& b : blocks) jac.emplace_back(r.size() * b.size());
  for (auto& j : jac) jptrs.push_back(j.data());
  auto time_eval = [&](const ceres::CostFunction& c) {
    std::vector<double> t;
    for (int rep = 0; rep < 200; ++rep) {
      const Clock::time_point t0 = Clock::now();
      c.Evaluate(ptrs.data(), r.data(), jptrs.data());
      t.push_back(ms_since(t0));
    }
    return median(t);
  };
  const double ea = time_eval(analytic), ed = time_eval(*autodiff);
  std::printf("one Jacobian evaluation: analytic %.1f us, autodiff %.1f us, ratio %.1fx\n", 1e3 * ea,
              1e3 * ed, ed / ea);

  // The same LM solve (all blocks free, keypoints without loss, from the rest
  // pose after the rigid init) with either cost.
  auto solve_with = [&](ceres::CostFunction* cost, Eigen::VectorXd start, int* iterations) {
    ceres::Problem::Options po;
    po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    std::vector<double*> p;
    for (const auto& b : points->blocks()) p.push_back(start.data() + b.offset);
    problem.AddResidualBlock(cost, nullptr, p);
    tc::IdentityPriorErrorFunction prior_pose(66, 0.01), prior_id(20, 0.01);
    problem.AddResidualBlock(&prior_pose, nullptr, p[0]);
    problem.AddResidualBlock(&prior_id, nullptr, p[1]);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = 50;
    so.function_tolerance = 1e-10;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    const Clock::time_point t0 = Clock::now();
    ceres::Solve(so, &problem, &summary);
    const double ms = ms_since(t0);
    *iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
    return ms;
  };
  Eigen::VectorXd start = Eigen::VectorXd::Zero(num_params);
  tc::rigid_align(*points, analytic, {}, {"pose", 0, 3}, "translation", 3, &start);
  int ia = 0, id = 0;
  std::vector<double> ta, td;
  for (int rep = 0; rep < 5; ++rep) {
    ta.push_back(solve_with(const_cast<tc::KeypointErrorFunction*>(&analytic), start, &ia));
    td.push_back(solve_with(autodiff.get(), start, &id));
  }
  std::printf("LM solve, all free: analytic %.2f ms (%d it), autodiff %.2f ms (%d it), ratio %.1fx\n",
              median(ta), ia, median(td), id, median(td) / median(ta));
  return 0;
}
