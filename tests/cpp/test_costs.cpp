// Residual blocks: LbsSkinnedPoints, the skinned base, keypoints (with and
// without robust losses), seams, priors and the autodiff benchmark variant;
// analytic Jacobians against central differences through
// ceres::CostFunction::Evaluate.
#include <ceres/cost_function.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <vector>

#include "costs/autodiff_keypoint_cost.h"
#include "costs/expression_prior_error_function.h"
#include "costs/identity_prior_error_function.h"
#include "costs/joint_limit_error_function.h"
#include "costs/linear_prior_error_function.h"
#include "costs/row_support.h"
#include "costs/keypoint_error_function.h"
#include "costs/flow_error_function.h"
#include "costs/point_to_plane_error_function.h"
#include "costs/pose_prior_error_function.h"
#include "costs/seam_error_function.h"
#include "costs/temporal_points_error_function.h"
#include "model/lbs_skinned_points.h"
#include "model/skinning.h"
#include "random_model.h"
#include "test_harness.h"

namespace {

using Blocks = std::vector<std::vector<double>>;

std::shared_ptr<const tc::LbsSkinnedPoints> make_points(const tc::LbsModel& m) {
  return std::make_shared<const tc::LbsSkinnedPoints>(m);
}

Blocks split(const tc::SkinnedPoints& model, const Eigen::VectorXd& x) {
  Blocks out;
  for (const tc::ParameterBlock& b : model.blocks()) {
    out.emplace_back(x.data() + b.offset, x.data() + b.offset + b.size);
  }
  return out;
}

std::vector<double> residuals_at(const ceres::CostFunction& cost, const Blocks& blocks) {
  std::vector<const double*> ptrs;
  for (const auto& b : blocks) ptrs.push_back(b.data());
  std::vector<double> r(cost.num_residuals());
  TC_REQUIRE(cost.Evaluate(ptrs.data(), r.data(), nullptr));
  return r;
}

/// Analytic Jacobians of every block, row-major (num_residuals x size).
Blocks analytic_jacobians(const ceres::CostFunction& cost, const Blocks& blocks,
                          std::vector<double>* residuals, const std::vector<char>& wanted = {}) {
  std::vector<const double*> ptrs;
  for (const auto& b : blocks) ptrs.push_back(b.data());
  Blocks jac(blocks.size());
  std::vector<double*> jptrs;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const bool want = wanted.empty() || wanted[i];
    jac[i].assign(want ? cost.num_residuals() * blocks[i].size() : 0, 7.0);  // poison
    jptrs.push_back(want ? jac[i].data() : nullptr);
  }
  residuals->assign(cost.num_residuals(), 0.0);
  TC_REQUIRE(cost.Evaluate(ptrs.data(), residuals->data(), jptrs.data()));
  return jac;
}

/// Worst |analytic - central difference| / max(1, |column|) over all blocks.
double jacobian_error(const ceres::CostFunction& cost, const Blocks& blocks, double h) {
  std::vector<double> r;
  const Blocks jac = analytic_jacobians(cost, blocks, &r);
  const int m = cost.num_residuals();
  double worst = 0.0;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const int size = static_cast<int>(blocks[b].size());
    for (int c = 0; c < size; ++c) {
      Blocks plus = blocks, minus = blocks;
      plus[b][c] += h;
      minus[b][c] -= h;
      const std::vector<double> rp = residuals_at(cost, plus);
      const std::vector<double> rm = residuals_at(cost, minus);
      double col_norm = 0.0;
      for (int i = 0; i < m; ++i) col_norm = std::max(col_norm, std::abs(jac[b][i * size + c]));
      for (int i = 0; i < m; ++i) {
        const double numeric = (rp[i] - rm[i]) / (2 * h);
        worst = std::max(worst, std::abs(jac[b][i * size + c] - numeric) / std::max(1.0, col_norm));
      }
    }
  }
  return worst;
}

tc::LbsModel small_model() {
  tc_test::RandomModelSpec spec;
  spec.num_vertices = 150;
  spec.num_joints = 7;
  return tc_test::make_random_model(spec, 11);
}

/// `count` keypoints of `per_row` random points with positive weights summing to 1.
tc::KeypointRegressor random_regressor(int num_points, int count, int per_row, std::mt19937& rng) {
  tc::KeypointRegressor reg;
  std::uniform_real_distribution<double> uniform(0.1, 1.0);
  for (int k = 0; k < count; ++k) {
    std::vector<std::int32_t> ids;
    std::vector<double> w;
    double sum = 0.0;
    for (int i = 0; i < per_row; ++i) {
      ids.push_back(static_cast<std::int32_t>(rng() % static_cast<unsigned>(num_points)));
      w.push_back(uniform(rng));
      sum += w.back();
    }
    for (double& x : w) x /= sum;
    reg.add_row(ids, w);
  }
  return reg;
}

struct KeypointSetup {
  std::shared_ptr<const tc::LbsSkinnedPoints> points;
  tc::KeypointRegressor regressor;
  tc::KeypointErrorFunction::Targets targets;
  Eigen::VectorXd confidences;
  Eigen::VectorXd x;  // evaluation point
};

/// Targets: model keypoints at true parameters plus offsets from 1 mm to
/// 40 cm, so both sides of a 5 cm loss scale are exercised.
KeypointSetup keypoint_setup(std::uint32_t seed) {
  std::mt19937 rng(seed);
  KeypointSetup s;
  s.points = make_points(small_model());
  const tc::LbsModel& m = s.points->model();
  s.regressor = random_regressor(m.num_vertices(), 12, 4, rng);
  const Eigen::VectorXd truth = tc_test::random_parameters(m, 0.4, rng).to_vector();
  tc::KeypointErrorFunction probe(s.points, s.regressor,
                                  tc::KeypointErrorFunction::Targets::Zero(12, 3),
                                  Eigen::VectorXd::Ones(12));
  s.targets = probe.model_keypoints(truth.data());
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int k = 0; k < 12; ++k) {
    const double size = 0.001 * std::pow(400.0, k / 11.0);
    for (int c = 0; c < 3; ++c) s.targets(k, c) += size * normal(rng);
  }
  s.confidences = Eigen::VectorXd::Constant(12, 0.8);
  s.confidences[3] = 0.3;
  s.x = truth;
  for (Eigen::Index i = 0; i < s.x.size(); ++i) s.x[i] += 0.02 * normal(rng);
  return s;
}

TC_TEST(lbs_skinned_points_matches_skinning_core) {
  const tc::LbsModel m = small_model();
  const auto points = make_points(m);
  TC_REQUIRE(points->blocks().size() == 4);
  TC_CHECK(points->blocks()[0].name == "pose" && points->blocks()[0].size == 3 * m.num_joints());
  TC_CHECK(points->blocks()[1].name == "identity" && points->blocks()[1].offset == m.identity_offset());
  TC_CHECK(points->blocks()[2].name == "expression" && points->blocks()[2].size == m.num_expressions());
  TC_CHECK(points->blocks()[3].name == "translation" && points->blocks()[3].offset == m.translation_offset());
  std::mt19937 rng(3);
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.5, rng);
  const std::vector<std::int32_t> ids{5, 0, 149, 5};
  const auto ref = tc::posed_vertices_with_jacobian(m, p, tc::VertexSelection::of(ids));
  std::vector<double> pos(3 * ids.size()), jac(3 * ids.size() * m.num_params());
  const Eigen::VectorXd x = p.to_vector();
  points->evaluate(x.data(), ids, pos.data(), jac.data());
  TC_CHECK(std::memcmp(pos.data(), ref.vertices.data(), sizeof(double) * pos.size()) == 0);
  TC_CHECK(std::memcmp(jac.data(), ref.jacobian.data(), sizeof(double) * jac.size()) == 0);
  TC_CHECK_THROWS(points->evaluate(x.data(), {150}, pos.data(), nullptr), std::invalid_argument,
                  "vertex_ids");

  tc_test::RandomModelSpec spec;
  spec.num_identity = 0;
  spec.num_expressions = 0;
  const tc::LbsSkinnedPoints bare(tc_test::make_random_model(spec, 5));
  TC_REQUIRE(bare.blocks().size() == 2);
  TC_CHECK(bare.blocks()[0].name == "pose" && bare.blocks()[1].name == "translation");
  TC_CHECK(bare.blocks()[1].offset == 3 * spec.num_joints);
}

TC_TEST(keypoint_jacobian_all_losses) {
  for (tc::RobustLoss loss : {tc::RobustLoss::kNone, tc::RobustLoss::kHuber, tc::RobustLoss::kCauchy}) {
    const KeypointSetup s = keypoint_setup(21);
    tc::KeypointErrorOptions options;
    options.loss = loss;
    options.loss_scale = 0.05;
    options.weight = 2.5;
    const tc::KeypointErrorFunction cost(s.points, s.regressor, s.targets, s.confidences, options);
    TC_CHECK(cost.num_residuals() == 36);
    const double err = jacobian_error(cost, split(*s.points, s.x), 1e-6);
    TC_CHECK_LE(err, 1e-7);
  }
}

TC_TEST(keypoint_cost_is_the_robust_cost) {
  const KeypointSetup s = keypoint_setup(22);
  for (tc::RobustLoss loss : {tc::RobustLoss::kNone, tc::RobustLoss::kHuber, tc::RobustLoss::kCauchy}) {
    tc::KeypointErrorOptions options;
    options.loss = loss;
    options.loss_scale = 0.05;
    options.weight = 3.0;
    const tc::KeypointErrorFunction cost(s.points, s.regressor, s.targets, s.confidences, options);
    const std::vector<double> r = residuals_at(cost, split(*s.points, s.x));
    const auto x = cost.model_keypoints(s.x.data());
    for (int k = 0; k < 12; ++k) {
      const double sq = (x.row(k) - s.targets.row(k)).squaredNorm();
      const double a2 = 0.05 * 0.05;
      double rho = sq;
      if (loss == tc::RobustLoss::kHuber && sq > a2) rho = 2 * 0.05 * std::sqrt(sq) - a2;
      if (loss == tc::RobustLoss::kCauchy) rho = a2 * std::log(1 + sq / a2);
      const double expected = 3.0 * s.confidences[k] * rho;
      const double got = r[3 * k] * r[3 * k] + r[3 * k + 1] * r[3 * k + 1] + r[3 * k + 2] * r[3 * k + 2];
      TC_CHECK_NEAR(got, expected, 1e-12 * std::max(1.0, expected));
    }
  }
}

TC_TEST(keypoint_missing_are_skipped) {
  KeypointSetup s = keypoint_setup(23);
  s.targets(2, 1) = std::nan("");
  s.confidences[5] = 0.0;
  s.confidences[7] = std::nan("");
  const tc::KeypointErrorFunction cost(s.points, s.regressor, s.targets, s.confidences);
  TC_CHECK(cost.num_missing() == 3);
  TC_CHECK(cost.num_residuals() == 27);
  // The points are exactly the support of the used keypoints.
  std::vector<std::int32_t> expected;
  for (int k : cost.used_keypoints()) {
    for (int e = s.regressor.row_begin[k]; e < s.regressor.row_begin[k + 1]; ++e) {
      expected.push_back(s.regressor.point_ids[e]);
    }
  }
  std::sort(expected.begin(), expected.end());
  expected.erase(std::unique(expected.begin(), expected.end()), expected.end());
  TC_CHECK(cost.points() == expected);
  const Eigen::VectorXd d = cost.distances(s.x.data());
  TC_CHECK(std::isnan(d[2]) && std::isnan(d[5]) && std::isnan(d[7]) && std::isfinite(d[0]));
  TC_CHECK_LE(jacobian_error(cost, split(*s.points, s.x), 1e-6), 1e-7);

  s.confidences[0] = -1.0;
  TC_CHECK_THROWS(tc::KeypointErrorFunction(s.points, s.regressor, s.targets, s.confidences),
                  std::invalid_argument, "confidences");
  tc::KeypointRegressor bad;
  bad.add_row({1, 2}, {0.5, 0.6});
  TC_CHECK_THROWS(tc::KeypointErrorFunction(s.points, bad, s.targets.topRows(1), s.confidences.head(1)),
                  std::invalid_argument, "sum");
}

TC_TEST(constant_blocks_are_skipped) {
  const KeypointSetup s = keypoint_setup(24);
  tc::KeypointErrorOptions options;
  options.loss = tc::RobustLoss::kCauchy;
  const tc::KeypointErrorFunction cost(s.points, s.regressor, s.targets, s.confidences, options);
  const Blocks blocks = split(*s.points, s.x);
  std::vector<double> r_full, r_part;
  const Blocks full = analytic_jacobians(cost, blocks, &r_full);
  const Blocks part = analytic_jacobians(cost, blocks, &r_part, {1, 0, 1, 0});
  TC_CHECK(r_full == r_part);
  TC_CHECK(part[0] == full[0]);
  TC_CHECK(part[2] == full[2]);
  TC_CHECK(part[1].empty() && part[3].empty());
  // No jacobians at all: same residuals.
  TC_CHECK(residuals_at(cost, blocks) == r_full);
  // evaluate_full agrees with the block Jacobians.
  const int p = s.points->num_params();
  std::vector<double> rr(cost.num_residuals()), jj(cost.num_residuals() * p);
  cost.evaluate_full(s.x.data(), rr.data(), jj.data());
  TC_CHECK(rr == r_full);
  double worst = 0.0;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const tc::ParameterBlock& pb = s.points->blocks()[b];
    for (int i = 0; i < cost.num_residuals(); ++i) {
      for (int c = 0; c < pb.size; ++c) {
        worst = std::max(worst, std::abs(jj[i * p + pb.offset + c] - full[b][i * pb.size + c]));
      }
    }
  }
  TC_CHECK_LE(worst, 1e-14);
}

TC_TEST(seam_jacobian_and_gaps) {
  const auto points = make_points(small_model());
  std::mt19937 rng(5);
  const Eigen::VectorXd x = tc_test::random_parameters(points->model(), 0.4, rng).to_vector();
  std::vector<tc::SeamPair> pairs{{3, 40, 1.0}, {10, 11, 0.5}, {40, 149, 2.0}};
  const tc::SeamErrorFunction cost(points, pairs, 4.0);
  TC_CHECK(cost.num_residuals() == 9);
  TC_CHECK(cost.points().size() == 5);
  TC_CHECK_LE(jacobian_error(cost, split(*points, x), 1e-6), 1e-7);
  const std::vector<double> r = residuals_at(cost, split(*points, x));
  const std::vector<double> gaps = cost.gaps(x.data());
  for (int s = 0; s < 3; ++s) {
    const double n = std::sqrt(r[3 * s] * r[3 * s] + r[3 * s + 1] * r[3 * s + 1] + r[3 * s + 2] * r[3 * s + 2]);
    TC_CHECK_NEAR(n, std::sqrt(4.0 * pairs[s].weight) * gaps[s], 1e-14);
  }
  TC_CHECK_THROWS(tc::SeamErrorFunction(points, {{0, 150, 1.0}}), std::invalid_argument, "points");
}

TC_TEST(point_to_plane_jacobian_values_and_robust_loss) {
  const auto points = make_points(small_model());
  std::mt19937 rng(8);
  const Eigen::VectorXd x = tc_test::random_parameters(points->model(), 0.4, rng).to_vector();
  std::vector<double> pos(3 * 3);
  points->evaluate(x.data(), {5, 60, 120}, pos.data(), nullptr);
  std::vector<tc::PlanePair> pairs;
  const Eigen::Vector3d normals[3] = {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 2, 2).normalized(),
                                      Eigen::Vector3d(-3, 0, 4).normalized()};
  const int ids[3] = {5, 60, 120};
  const double offsets[3] = {0.01, -0.03, 0.2};  // signed distances along the normal
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d p(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
    // The target sits `offset` behind p along n, moved within its plane (which must not matter).
    const Eigen::Vector3d tangent = normals[i].unitOrthogonal();
    pairs.push_back({ids[i], p - offsets[i] * normals[i] + 0.05 * tangent, normals[i], 4.0});
  }
  const tc::PointToPlaneErrorFunction plain(points, pairs);
  const std::vector<double> r = residuals_at(plain, split(*points, x));
  for (int i = 0; i < 3; ++i) TC_CHECK_NEAR(r[i], 2.0 * offsets[i], 1e-12);
  const std::vector<double> d = plain.distances(x.data());
  for (int i = 0; i < 3; ++i) TC_CHECK_NEAR(d[i], std::abs(offsets[i]), 1e-12);
  TC_CHECK_LE(jacobian_error(plain, split(*points, x), 1e-6), 1e-7);
  // Cauchy at 2 cm: the 20 cm outlier's residual is cut down, the Jacobian still exact.
  const tc::PointToPlaneErrorFunction robust(points, pairs, tc::RobustLoss::kCauchy, 0.02);
  const std::vector<double> rr = residuals_at(robust, split(*points, x));
  TC_CHECK_LE(std::abs(rr[2]), 0.5 * std::abs(r[2]));
  TC_CHECK_LE(jacobian_error(robust, split(*points, x), 1e-6), 1e-6);
  TC_CHECK_THROWS(tc::PointToPlaneErrorFunction(points, {{0, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 2), 1.0}}),
                  std::invalid_argument, "unit");
  TC_CHECK_THROWS(tc::PointToPlaneErrorFunction(points, {{150, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 1.0}}),
                  std::invalid_argument, "points");
}

/// A camera 3 m in front of the origin looking back at it (+Z world towards the camera's -y).
tc::PinholeCamera test_camera(double yaw) {
  tc::PinholeCamera c;
  const Eigen::Matrix3d look = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, -1, 0, 1, 0).finished();  // world z up -> image y down
  c.rotation = look * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  c.translation = Eigen::Vector3d(0.1, -0.2, 3.0);
  c.fx = 900;
  c.fy = 880;
  c.cx = 320;
  c.cy = 240;
  c.skew = 2.0;
  return c;
}

TC_TEST(flow_residual_is_the_pixel_offset_with_exact_jacobian) {
  const auto points = make_points(small_model());
  std::mt19937 rng(9);
  const Eigen::VectorXd x = tc_test::random_parameters(points->model(), 0.4, rng).to_vector();
  const int ids[3] = {7, 61, 140};
  std::vector<double> pos(9);
  points->evaluate(x.data(), {7, 61, 140}, pos.data(), nullptr);
  const std::vector<tc::PinholeCamera> cameras = {test_camera(0.0), test_camera(1.1)};
  const Eigen::Vector2d offsets[3] = {Eigen::Vector2d(3, -4), Eigen::Vector2d(-0.5, 0.25), Eigen::Vector2d(60, 80)};
  std::vector<tc::FlowPair> pairs;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector2d u;
    TC_REQUIRE(tc::project(cameras[i % 2], Eigen::Vector3d(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]), &u));
    // By hand: x = R p + t, u = (fx x/z + s y/z + cx, fy y/z + cy).
    const Eigen::Vector3d xc = cameras[i % 2].rotation * Eigen::Vector3d(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]) +
                               cameras[i % 2].translation;
    TC_CHECK_NEAR(u[0], 900 * xc[0] / xc[2] + 2.0 * xc[1] / xc[2] + 320, 1e-9);
    TC_CHECK_NEAR(u[1], 880 * xc[1] / xc[2] + 240, 1e-9);
    pairs.push_back({ids[i], i % 2, u - offsets[i], 4.0});
  }
  const tc::FlowErrorFunction plain(points, cameras, pairs);
  const std::vector<double> r = residuals_at(plain, split(*points, x));
  for (int i = 0; i < 3; ++i) {
    TC_CHECK_NEAR(r[2 * i], 2.0 * offsets[i][0], 1e-9);
    TC_CHECK_NEAR(r[2 * i + 1], 2.0 * offsets[i][1], 1e-9);
  }
  const std::vector<double> d = plain.distances(x.data());
  for (int i = 0; i < 3; ++i) TC_CHECK_NEAR(d[i], offsets[i].norm(), 1e-9);
  TC_CHECK_LE(jacobian_error(plain, split(*points, x), 1e-6), 1e-6);
  // Cauchy at 5 px: the 100 px outlier is cut down, the Jacobian still exact.
  const tc::FlowErrorFunction robust(points, cameras, pairs, tc::RobustLoss::kCauchy, 5.0);
  const std::vector<double> rr = residuals_at(robust, split(*points, x));
  TC_CHECK_LE(std::hypot(rr[4], rr[5]), 0.2 * std::hypot(r[4], r[5]));
  TC_CHECK_LE(jacobian_error(robust, split(*points, x), 1e-6), 1e-6);
  // Behind the camera: no residual, no derivative.
  std::vector<tc::PinholeCamera> behind = cameras;
  behind[0].translation[2] = -10.0;
  const tc::FlowErrorFunction back(points, behind, {pairs[0]});
  const std::vector<double> rb = residuals_at(back, split(*points, x));
  TC_CHECK_NEAR(rb[0], 0.0, 0.0);
  TC_CHECK_NEAR(rb[1], 0.0, 0.0);
  TC_CHECK_THROWS(tc::FlowErrorFunction(points, cameras, {{7, 2, Eigen::Vector2d::Zero(), 1.0}}), std::invalid_argument, "camera");
  TC_CHECK_THROWS(tc::FlowErrorFunction(points, cameras, {{150, 0, Eigen::Vector2d::Zero(), 1.0}}), std::invalid_argument, "points");
  std::vector<tc::PinholeCamera> bad = cameras;
  bad[1].rotation(0, 0) = 2.0;
  TC_CHECK_THROWS(tc::FlowErrorFunction(points, bad, pairs), std::invalid_argument, "orthonormal");
}

TC_TEST(temporal_differences_of_points_and_parameters) {
  // Acceleration of two keypoints and a vertex over three frames: the value by hand, the exact
  // Jacobian, and a fixed (held) block taken from the given values.
  const auto points = make_points(small_model());
  std::mt19937 rng(12);
  std::vector<Eigen::VectorXd> x;
  for (int k = 0; k < 3; ++k) x.push_back(tc_test::random_parameters(points->model(), 0.3, rng).to_vector());
  tc::KeypointRegressor rows = random_regressor(points->num_points(), 2, 3, rng);
  rows.add_row({17}, {1.0});
  const std::vector<double> c = {1.0, -2.0, 1.0};
  const tc::TemporalPointsErrorFunction cost(points, rows, c, 4.0);
  Blocks blocks;
  for (const Eigen::VectorXd& xk : x) {
    for (int b : cost.frame_blocks()) {
      const tc::ParameterBlock& pb = points->blocks()[b];
      blocks.emplace_back(xk.data() + pb.offset, xk.data() + pb.offset + pb.size);
    }
  }
  const std::vector<double> r = residuals_at(cost, blocks);
  tc::KeypointErrorFunction probe(points, rows, tc::KeypointErrorFunction::Targets::Zero(3, 3), Eigen::VectorXd::Ones(3));
  tc::KeypointErrorFunction::Targets want = tc::KeypointErrorFunction::Targets::Zero(3, 3);
  for (int k = 0; k < 3; ++k) want += c[k] * probe.model_keypoints(x[k].data());
  for (int i = 0; i < 3; ++i) {
    for (int d = 0; d < 3; ++d) TC_CHECK_NEAR(r[3 * i + d], 2.0 * want(i, d), 1e-12);
  }
  TC_CHECK_LE(jacobian_error(cost, blocks, 1e-6), 1e-7);
  // The identity held: not a parameter, its value from fixed_values (frame 1's here, all frames).
  const int identity = 1;
  TC_REQUIRE(points->blocks()[identity].name == "identity");
  std::vector<double> fixed(x[1].data(), x[1].data() + x[1].size());
  const tc::TemporalPointsErrorFunction held(points, rows, c, 4.0, {identity}, fixed);
  TC_CHECK(static_cast<int>(held.parameter_block_sizes().size()) == 3 * (static_cast<int>(cost.frame_blocks().size()) - 1));
  Blocks held_blocks;
  for (const Eigen::VectorXd& xk : x) {
    Eigen::VectorXd xh = xk;
    xh.segment(points->blocks()[identity].offset, points->blocks()[identity].size) =
        x[1].segment(points->blocks()[identity].offset, points->blocks()[identity].size);
    for (int b : held.frame_blocks()) {
      const tc::ParameterBlock& pb = points->blocks()[b];
      held_blocks.emplace_back(xh.data() + pb.offset, xh.data() + pb.offset + pb.size);
    }
  }
  TC_CHECK_LE(jacobian_error(held, held_blocks, 1e-6), 1e-7);
  // Parameters: the jerk of a 4-vector over four frames.
  const tc::TemporalParameterErrorFunction jerk(4, {-1.0, 3.0, -3.0, 1.0}, 9.0);
  const Blocks p = {{1, 2, 3, 4}, {2, 2, 2, 2}, {0, 1, 0, 1}, {5, 5, 5, 5}};
  const std::vector<double> rj = residuals_at(jerk, p);
  for (int i = 0; i < 4; ++i) TC_CHECK_NEAR(rj[i], 3.0 * (-p[0][i] + 3 * p[1][i] - 3 * p[2][i] + p[3][i]), 1e-12);
  TC_CHECK_LE(jacobian_error(jerk, p, 1e-6), 1e-9);
  TC_CHECK_THROWS(tc::TemporalParameterErrorFunction(4, {1.0}, 1.0), std::invalid_argument, "coefficients");
  TC_CHECK_THROWS(tc::TemporalPointsErrorFunction(points, rows, c, -1.0), std::invalid_argument, "weight");
}

TC_TEST(priors_values_and_jacobians) {
  tc::PosePriorSpec spec = tc::PosePriorErrorFunction::uniform(6, 0.5, -1.0, 1.0, 10.0);
  spec.neutral[2] = 0.3;
  const tc::PosePriorErrorFunction pose(6, spec);
  const Blocks x{{0.2, -1.5, 0.9, 1.7, 0.0, -0.99}};
  const std::vector<double> r = residuals_at(pose, x);
  TC_REQUIRE(r.size() == 12);
  TC_CHECK_NEAR(r[1], 0.5 * -1.5, 1e-15);
  TC_CHECK_NEAR(r[2], 0.5 * (0.9 - 0.3), 1e-15);
  TC_CHECK_NEAR(r[6 + 0], 0.0, 0.0);
  TC_CHECK_NEAR(r[6 + 1], 10.0 * (-1.5 + 1.0), 1e-14);
  TC_CHECK_NEAR(r[6 + 3], 10.0 * (1.7 - 1.0), 1e-14);
  TC_CHECK_NEAR(r[6 + 5], 0.0, 0.0);
  TC_CHECK_LE(jacobian_error(pose, x, 1e-7), 1e-8);

  const tc::IdentityPriorErrorFunction identity(4, 2.0);
  const Blocks phi{{0.5, -1.0, 2.0, 0.0}};
  const std::vector<double> ri = residuals_at(identity, phi);
  TC_CHECK(ri.size() == 4);
  TC_CHECK_NEAR(ri[2], 4.0, 1e-15);
  TC_CHECK_LE(jacobian_error(identity, phi, 1e-7), 1e-8);

  const tc::ExpressionPriorErrorFunction expression(3, 0.1, 5.0);
  const Blocks psi{{-0.2, 0.5, 1.3}};
  const std::vector<double> re = residuals_at(expression, psi);
  TC_CHECK_NEAR(re[3], 5.0 * -0.2, 1e-15);
  TC_CHECK_NEAR(re[4], 0.0, 0.0);
  TC_CHECK_NEAR(re[5], 5.0 * 0.3, 1e-14);
  TC_CHECK_LE(jacobian_error(expression, psi, 1e-7), 1e-8);

  spec.lower[0] = 2.0;
  TC_CHECK_THROWS(tc::PosePriorErrorFunction(6, spec), std::invalid_argument, "lower <= upper");
}

namespace {

// Every non-zero of the prior's Jacobian, at points inside and outside its limits, lies in a
// component its row_components() names for that row (the solver relies on it to split rows).
void check_row_support(const ceres::CostFunction& cost, const tc::RowSupport& support, int size) {
  const int rows = cost.num_residuals();
  std::mt19937 rng(11);
  std::normal_distribution<double> normal(0.0, 2.0);
  std::vector<double> x(size), r(rows), jac(static_cast<std::size_t>(rows) * size);
  for (int trial = 0; trial < 20; ++trial) {
    for (double& v : x) v = normal(rng);
    const double* params[] = {x.data()};
    double* jacobians[] = {jac.data()};
    TC_REQUIRE(cost.Evaluate(params, r.data(), jacobians));
    for (int row = 0; row < rows; ++row) {
      std::vector<int> named;
      support.row_components(row, &named);
      for (int c = 0; c < size; ++c) {
        if (jac[static_cast<std::size_t>(row) * size + c] == 0.0) continue;
        TC_CHECK(std::find(named.begin(), named.end(), c) != named.end());
      }
    }
  }
}

}  // namespace

TC_TEST(priors_name_the_components_each_row_reads) {
  tc::PosePriorSpec spec = tc::PosePriorErrorFunction::uniform(6, 0.5, -1.0, 1.0, 10.0);
  spec.pull_weight[1] = 0.0;  // no pull row for component 1
  const tc::PosePriorErrorFunction pose(6, spec);
  check_row_support(pose, pose, 6);
  const tc::ExpressionPriorErrorFunction expression(5, 0.1, 5.0);
  check_row_support(expression, expression, 5);
  std::vector<tc::JointLimit> limits(2);
  limits[1].frame = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  limits[0].lower = Eigen::Vector3d(-0.5, -0.1, -2.0);
  limits[0].upper = Eigen::Vector3d(0.5, 0.1, 2.0);
  limits[1].lower = -limits[0].upper;
  limits[1].upper = -limits[0].lower;
  const tc::JointLimitErrorFunction joint_limits(limits, 3.0);
  check_row_support(joint_limits, joint_limits, 6);
  const tc::LinearPriorErrorFunction linear(7, {{{1, 1.0}, {4, -0.67}}, {{6, 2.0}}}, 2.0);
  check_row_support(linear, linear, 7);
  std::vector<int> named;
  linear.row_components(0, &named);
  TC_CHECK(named == std::vector<int>({1, 4}));
}

TC_TEST(autodiff_keypoint_cost_matches_analytic) {
  KeypointSetup s = keypoint_setup(25);
  s.confidences[4] = 0.0;
  auto model = s.points->shared_model();
  const tc::KeypointErrorFunction analytic(s.points, s.regressor, s.targets, s.confidences);
  const auto autodiff = tc::make_autodiff_keypoint_cost(model, s.regressor, s.targets, s.confidences);
  TC_REQUIRE(autodiff->num_residuals() == analytic.num_residuals());
  const Blocks blocks = split(*s.points, s.x);
  std::vector<double> ra, rb;
  const Blocks ja = analytic_jacobians(analytic, blocks, &ra);
  const Blocks jb = analytic_jacobians(*autodiff, blocks, &rb);
  double worst = 0.0;
  for (std::size_t i = 0; i < ra.size(); ++i) worst = std::max(worst, std::abs(ra[i] - rb[i]));
  for (std::size_t b = 0; b < ja.size(); ++b) {
    for (std::size_t i = 0; i < ja[b].size(); ++i) worst = std::max(worst, std::abs(ja[b][i] - jb[b][i]));
  }
  TC_CHECK_LE(worst, 1e-12);
}

}  // namespace
