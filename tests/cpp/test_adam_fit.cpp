// Adam (model/adam_model.h) and its per-frame fit (solver/adam_fit.h) on the small Adam of
// small_adam.h: the Jacobian against central differences, the columns and blocks a cost asks for,
// noiseless keypoints met from a cold start and from the previous frame (the identity held), no
// seam terms, and ICP pulling the shape the keypoints cannot see onto a cloud of its surface.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "model/lbs_skinned_points.h"
#include "small_adam.h"
#include "solver/adam_fit.h"
#include "test_harness.h"

namespace {

using tc_test::small_adam;
using Vec3 = Eigen::Vector3d;

Eigen::VectorXd person(std::uint32_t seed) {
  return tc_test::plausible_adam_params(*small_adam(), seed, 0.35, Vec3(0.15, -0.1, 2.0), Vec3(0.4, -0.3, 0.05));
}

Eigen::VectorXd zeros() { return Eigen::VectorXd::Zero(small_adam()->num_params()); }

std::vector<std::int32_t> every_other_vertex() {
  std::vector<std::int32_t> ids;
  for (int i = 0; i < small_adam()->num_mesh_vertices(); i += 7) ids.push_back(i);
  return ids;
}

Eigen::VectorXd block_of(const Eigen::VectorXd& x, const std::string& name) {
  const tc::ParameterBlock& b = small_adam()->block(name);
  return x.segment(b.offset, b.size);
}

std::map<std::string, double> worst_by_group(const tc::FrameResult& r, const std::vector<tc::KeypointSet>& sets) {
  std::map<std::string, double> out;
  for (const tc::KeypointSet& s : sets) {
    const Eigen::VectorXd& d = r.keypoint_distances.at(s.name);
    for (Eigen::Index k = 0; k < d.size(); ++k) {
      if (std::isfinite(d[k])) out[s.group] = std::max(out[s.group], d[k]);
    }
  }
  return out;
}

void print(const tc::FrameResult& r, const std::vector<tc::KeypointSet>& sets) {
  for (const tc::StageReport& st : r.stages) {
    std::printf("    stage %-12s %2d iterations, cost %9.3g -> %9.3g%s\n", st.name.c_str(), st.iterations, st.initial_cost,
                st.final_cost, st.skipped ? " (skipped)" : "");
  }
  for (const auto& [group, d] : worst_by_group(r, sets)) std::printf("    worst %s keypoint %.3f mm\n", group.c_str(), 1e3 * d);
}

TC_TEST(the_tree_and_blocks_follow_frank) {
  const tc::AdamModel& m = *small_adam();
  std::vector<std::string> names;
  for (const tc::ParameterBlock& b : m.blocks()) names.push_back(b.name);
  TC_CHECK((names == std::vector<std::string>{"body_pose", "face_pose", "left_hand_pose", "right_hand_pose", "identity",
                                               "expression", "translation"}));
  TC_CHECK(m.pose_block_joints("face_pose") == (std::vector<std::string>{"jaw", "eye_l", "eye_r"}));
  const std::vector<std::string> hand = m.pose_block_joints("left_hand_pose");
  TC_REQUIRE(hand.size() == 15);
  const int wrist = static_cast<int>(std::find(m.joint_names.begin(), m.joint_names.end(), "hand_l") - m.joint_names.begin());
  const int thumb = static_cast<int>(std::find(m.joint_names.begin(), m.joint_names.end(), hand[0]) - m.joint_names.begin());
  TC_CHECK(m.lbs.parents[thumb] == wrist);  // the fingers hang under the body's wrist
  TC_CHECK(m.num_params() == 3 * m.lbs.num_joints() + m.lbs.num_identity() + m.lbs.num_expressions() + 3);
}

TC_TEST(jacobian_matches_central_differences) {
  const tc::AdamModel& m = *small_adam();
  const Eigen::VectorXd x = person(3);
  const std::vector<std::int32_t> ids = every_other_vertex();
  const int n = static_cast<int>(ids.size()), p = m.num_params();
  std::vector<double> pos(3 * n), jac(3 * n * p), plus(3 * n), minus(3 * n);
  m.evaluate(x.data(), ids, pos.data(), jac.data());
  double worst = 0.0;
  const double h = 1e-6;
  for (int c = 0; c < p; ++c) {
    Eigen::VectorXd xp = x, xm = x;
    xp[c] += h;
    xm[c] -= h;
    m.evaluate(xp.data(), ids, plus.data(), nullptr);
    m.evaluate(xm.data(), ids, minus.data(), nullptr);
    for (int r = 0; r < 3 * n; ++r) worst = std::max(worst, std::abs((plus[r] - minus[r]) / (2 * h) - jac[r * p + c]));
  }
  std::printf("    worst |analytic - central| %.2e over %d points x %d parameters\n", worst, n, p);
  TC_CHECK_LE(worst, 1e-6);
}

TC_TEST(asked_columns_are_the_lbs_models_jacobian_columns) {
  // Adam's parameter vector is its LBS model's: the plain LBS Jacobian (every column formed, then
  // picked) is the reference for the columns Adam forms alone.
  const tc::AdamModel& m = *small_adam();
  const tc::LbsSkinnedPoints plain(m.lbs);
  const Eigen::VectorXd x = person(4);
  const std::vector<std::int32_t> ids = every_other_vertex();
  const int n = static_cast<int>(ids.size()), p = m.num_params();
  std::vector<double> pos(3 * n), full(3 * n * p);
  plain.evaluate(x.data(), ids, pos.data(), full.data());
  std::vector<int> cols;  // a pose block, the first identity component, one expression, the translation
  const tc::ParameterBlock& hand = m.block("left_hand_pose");
  for (int c = hand.offset; c < hand.offset + hand.size; ++c) cols.push_back(c);
  cols.push_back(m.block("identity").offset);
  cols.push_back(m.block("expression").offset + 1);
  for (int c = 0; c < 3; ++c) cols.push_back(m.block("translation").offset + c);
  std::vector<double> pos2(3 * n), part(3 * n * cols.size());
  m.evaluate_columns(x.data(), ids, cols, pos2.data(), part.data());
  TC_CHECK(pos == pos2);  // bit for bit
  double worst = 0.0;
  for (int r = 0; r < 3 * n; ++r) {
    for (std::size_t k = 0; k < cols.size(); ++k) worst = std::max(worst, std::abs(part[r * cols.size() + k] - full[r * p + cols[k]]));
  }
  TC_CHECK_LE(worst, 1e-12);
  std::vector<double> all(3 * n * p);
  m.evaluate(x.data(), ids, pos2.data(), all.data());
  for (std::size_t i = 0; i < all.size(); ++i) worst = std::max(worst, std::abs(all[i] - full[i]));
  TC_CHECK_LE(worst, 1e-12);
}

TC_TEST(keypoint_points_are_their_regressors_over_the_skinned_mesh) {
  // Each convention's keypoint k, skinned as one point, is its regressor row over the skinned
  // vertices: the same position and the same Jacobian (every column), up to rounding.
  const tc::AdamModel& m = *small_adam();
  const Eigen::VectorXd x = person(5);
  const int p = m.num_params();
  std::vector<std::int32_t> all(m.num_mesh_vertices());
  for (int i = 0; i < m.num_mesh_vertices(); ++i) all[i] = i;
  std::vector<double> pos(3 * all.size()), jac(3 * all.size() * p);
  m.evaluate(x.data(), all, pos.data(), jac.data());
  double worst_pos = 0.0, worst_jac = 0.0;
  int checked = 0;
  for (const tc::FitModel::KeypointConvention& c : m.keypoint_conventions) {
    for (int k = 0; k + 1 < static_cast<int>(c.indptr.size()); ++k) {
      const int id = m.keypoint_point_id(c.name, k);
      TC_REQUIRE(id >= m.num_mesh_vertices() && id < m.num_points());
      std::vector<double> kp(3), kj(3 * p);
      m.evaluate(x.data(), {id}, kp.data(), kj.data());
      Eigen::VectorXd want_pos = Eigen::VectorXd::Zero(3), want_jac = Eigen::VectorXd::Zero(3 * p);
      for (int e = c.indptr[k]; e < c.indptr[k + 1]; ++e) {
        const int v = c.ids[e];
        for (int r = 0; r < 3; ++r) want_pos[r] += c.weights[e] * pos[3 * v + r];
        for (int q = 0; q < 3 * p; ++q) want_jac[q] += c.weights[e] * jac[3 * v * p + q];
      }
      for (int r = 0; r < 3; ++r) worst_pos = std::max(worst_pos, std::abs(kp[r] - want_pos[r]));
      for (int q = 0; q < 3 * p; ++q) worst_jac = std::max(worst_jac, std::abs(kj[q] - want_jac[q]));
      ++checked;
    }
    TC_CHECK(m.keypoint_point_id(c.name, static_cast<int>(c.indptr.size()) - 1) == -1);
  }
  TC_CHECK(m.keypoint_point_id("no_such_convention", 0) == -1);
  std::printf("    %d keypoints: worst position %.2e m, worst Jacobian entry %.2e\n", checked, worst_pos, worst_jac);
  TC_CHECK(checked > 0);
  TC_CHECK_LE(worst_pos, 1e-12);
  TC_CHECK_LE(worst_jac, 1e-10);
}

TC_TEST(blocks_that_do_not_move_a_point_have_zero_columns) {
  const tc::AdamModel& m = *small_adam();
  const Eigen::VectorXd x = person(5);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> pick(0, m.num_points() - 1);
  int checked = 0, sparse = 0;
  for (int t = 0; t < 60; ++t) {
    const std::vector<std::int32_t> id{pick(rng)};
    std::vector<double> pos(3), jac(3 * m.num_params());
    m.evaluate(x.data(), id, pos.data(), jac.data());
    const std::vector<int> moving = m.blocks_moving(id);
    for (std::size_t b = 0; b < m.blocks().size(); ++b) {
      if (std::count(moving.begin(), moving.end(), static_cast<int>(b))) continue;
      ++sparse;
      const tc::ParameterBlock& blk = m.blocks()[b];
      for (int r = 0; r < 3; ++r) {
        for (int c = blk.offset; c < blk.offset + blk.size; ++c) TC_CHECK(jac[r * m.num_params() + c] == 0.0);
      }
    }
    ++checked;
  }
  TC_CHECK(sparse > checked);  // most points are moved by a few blocks only
}

TC_TEST(cold_fit_meets_noiseless_keypoints_without_seams) {
  const tc::FrankFitOptions defaults;
  for (std::uint32_t seed : {11u, 12u, 13u}) {
    const std::vector<tc::KeypointSet> sets = tc_test::adam_keypoints_at(*small_adam(), person(seed));
    const tc::FrameResult r = tc::fit_adam(small_adam(), sets, zeros(), defaults);
    print(r, sets);
    const auto worst = worst_by_group(r, sets);
    TC_CHECK_LE(worst.at("body"), defaults.body_sigma_m);
    TC_CHECK_LE(worst.at("hands"), defaults.hand_sigma_m);
    TC_CHECK_LE(worst.at("face"), defaults.face_sigma_m);
    for (const auto& kv : r.term_costs) TC_CHECK(kv.first.rfind("seam", 0) != 0);
  }
  const tc::FitProblem problem = tc::build_adam_problem(small_adam(), tc_test::adam_keypoints_at(*small_adam(), person(11)),
                                                        defaults);
  TC_CHECK(problem.terms.skinned.empty());  // no seam term: one model
  std::vector<std::string> stages;
  for (const tc::SolverStage& st : problem.solver.stages) stages.push_back(st.name);
  TC_CHECK((stages == std::vector<std::string>{"rigid", "body", "poses", "all"}));
}

TC_TEST(warm_fit_follows_the_motion_and_holds_the_identity) {
  const tc::AdamModel& m = *small_adam();
  const Eigen::VectorXd previous = person(14);
  Eigen::VectorXd now = previous;
  std::mt19937 rng(15);
  std::normal_distribution<double> motion(0.0, 0.05);
  for (const char* b : {"body_pose", "left_hand_pose", "right_hand_pose", "face_pose"}) {
    const tc::ParameterBlock& blk = m.block(b);
    for (int i = 3 * (b == std::string("body_pose")); i < blk.size; ++i) now[blk.offset + i] += motion(rng);
  }
  now.segment<3>(m.block("translation").offset) += Vec3(0.03, -0.02, 0.01);
  const std::vector<tc::KeypointSet> sets = tc_test::adam_keypoints_at(m, now);
  tc::FrankFitOptions o;
  o.warm_start = true;
  const tc::FrameResult r = tc::fit_adam(small_adam(), sets, previous, o);
  print(r, sets);
  const auto worst = worst_by_group(r, sets);
  TC_CHECK_LE(worst.at("body"), o.body_sigma_m);
  TC_CHECK_LE(worst.at("hands"), o.hand_sigma_m);
  TC_CHECK(block_of(r.params, "identity") == block_of(previous, "identity"));  // bit for bit
}

/// Points on the skin's triangles at `params` with the triangles' normals.
tc::PointCloud surface_cloud(const Eigen::VectorXd& params) {
  const tc::AdamModel& m = *small_adam();
  std::vector<std::int32_t> ids(m.skin_vertices);
  for (int i = 0; i < m.skin_vertices; ++i) ids[i] = i;
  std::vector<double> v(3 * ids.size());
  m.evaluate(params.data(), ids, v.data(), nullptr);
  std::vector<Vec3> points, normals;
  for (Eigen::Index f = 0; f < m.lbs.faces.rows(); ++f) {
    if (m.lbs.faces.row(f).maxCoeff() >= m.skin_vertices) continue;
    const Vec3 a(v.data() + 3 * m.lbs.faces(f, 0)), b(v.data() + 3 * m.lbs.faces(f, 1)), c(v.data() + 3 * m.lbs.faces(f, 2));
    const Vec3 n = (b - a).cross(c - a).normalized();
    const Vec3 bary[4] = {Vec3(2, 2, 2) / 6, Vec3(4, 1, 1) / 6, Vec3(1, 4, 1) / 6, Vec3(1, 1, 4) / 6};
    for (const Vec3& w : bary) {
      points.push_back(w[0] * a + w[1] * b + w[2] * c);
      normals.push_back(n);
    }
  }
  tc::PointCloud cloud;
  cloud.points.resize(static_cast<Eigen::Index>(points.size()), 3);
  cloud.normals.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) {
    cloud.points.row(static_cast<Eigen::Index>(i)) = points[i].transpose();
    cloud.normals.row(static_cast<Eigen::Index>(i)) = normals[i].transpose();
  }
  return cloud;
}

double surface_error(const Eigen::VectorXd& params, const Eigen::VectorXd& truth) {
  const tc::AdamModel& m = *small_adam();
  std::vector<std::int32_t> ids;
  for (int i = 0; i < m.skin_vertices; ++i) {
    if (m.vertex_part[i] < 2) ids.push_back(i);  // the hands are the keypoints' to place
  }
  std::vector<double> a(3 * ids.size()), b(3 * ids.size());
  m.evaluate(params.data(), ids, a.data(), nullptr);
  m.evaluate(truth.data(), ids, b.data(), nullptr);
  double sum = 0.0;
  for (std::size_t i = 0; i < ids.size(); ++i) sum += (Vec3(a.data() + 3 * i) - Vec3(b.data() + 3 * i)).norm();
  return sum / static_cast<double>(ids.size());
}

TC_TEST(icp_pulls_the_shape_the_keypoints_cannot_see_onto_the_cloud) {
  const tc::AdamModel& m = *small_adam();
  Eigen::VectorXd truth = person(21);
  truth[m.block("identity").offset + 1] = 2.0;  // girth: the keypoints sit on the joints and cannot tell
  const std::vector<tc::KeypointSet> sets = tc_test::adam_keypoints_at(m, truth);
  const tc::FrameResult keypoints = tc::fit_adam(small_adam(), sets, zeros(), tc::FrankFitOptions());
  tc::IcpReport report;
  const tc::FrameResult icp = tc::fit_adam_icp(small_adam(), sets, zeros(), tc::FrankFitOptions(), surface_cloud(truth),
                                               &report);
  const double before = surface_error(keypoints.params, truth), after = surface_error(icp.params, truth);
  std::printf("    surface %.2f mm off with keypoints only, %.2f mm with ICP (%zu searches)\n", 1e3 * before, 1e3 * after,
              report.searches.size());
  TC_CHECK(report.applied);
  TC_CHECK_LE(after, 0.5 * before);
  bool icp_stage = false;
  for (const tc::StageReport& st : icp.stages) icp_stage |= st.name == "icp0";
  TC_CHECK(icp_stage);
}

}  // namespace
