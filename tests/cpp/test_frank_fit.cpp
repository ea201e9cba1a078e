// Fitting the stitched model to one frame (build_frank_problem, fit_frank, add_temporal_priors)
// on the small Frank of small_frank.h: noiseless keypoints are met from a cold start and from
// the previous frame, the stages hold the blocks they should, a warm start keeps the
// identities, temporal priors pull towards the previous frame, and bad options are refused by
// name.
#include <ceres/cost_function.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "small_frank.h"
#include "costs/seam_error_function.h"
#include "solver/frank_fit.h"
#include "test_harness.h"

namespace {

using tc_test::small_frank;
using Vec3 = Eigen::Vector3d;

/// A person turned by 2 rad about the vertical, away from the origin.
Eigen::VectorXd person(std::uint32_t seed) {
  return tc_test::plausible_params(*small_frank(), seed, 0.35, Vec3(0.15, -0.1, 2.0), Vec3(0.4, -0.3, 0.05));
}

Eigen::VectorXd zeros() { return Eigen::VectorXd::Zero(small_frank()->num_params()); }

/// The largest keypoint distance of each group's sets in a result.
std::map<std::string, double> worst_by_group(const tc::FrameResult& r, const std::vector<tc::FrankKeypointSet>& sets) {
  std::map<std::string, double> out;
  for (const tc::FrankKeypointSet& s : sets) {
    const Eigen::VectorXd& d = r.keypoint_distances.at(s.name);
    for (Eigen::Index k = 0; k < d.size(); ++k) {
      if (std::isfinite(d[k])) out[s.group] = std::max(out[s.group], d[k]);
    }
  }
  return out;
}

void print(const tc::FrameResult& r, const std::vector<tc::FrankKeypointSet>& sets) {
  for (const tc::StageReport& st : r.stages) {
    std::printf("    stage %-12s %2d iterations, cost %9.3g -> %9.3g%s\n", st.name.c_str(), st.iterations, st.initial_cost,
                st.final_cost, st.skipped ? " (skipped)" : "");
  }
  for (const auto& [group, d] : worst_by_group(r, sets)) std::printf("    worst %s keypoint %.3f mm\n", group.c_str(), 1e3 * d);
  std::printf("    %.1f ms\n", 1e3 * r.total_seconds);
}

Eigen::VectorXd block_of(const Eigen::VectorXd& x, const std::string& name) {
  const tc::ParameterBlock& b = small_frank()->block(name);
  return x.segment(b.offset, b.size);
}

/// Options under which LM converges and the priors barely pull: noiseless keypoints are then met.
tc::FrankFitOptions converging_options() {
  tc::FrankFitOptions o;
  o.min_cost_change = 0.0;
  o.function_tolerance = o.body_function_tolerance = o.warm_function_tolerance = 1e-12;
  o.all_iterations = 200;
  o.body_pose_sigma_rad = o.body_pose_range_fraction = 3.0;
  o.hand_pose_sigma_rad = o.face_pose_sigma_rad = 10.0;
  o.identity_sigma = 20.0;
  o.expression_sigma = 10.0;
  o.limit_sigma_rad = 1.0;
  o.finger_coupling_sigma_rad = o.hand_hinge_range_fraction = 0.0;
  return o;
}

/// The previous frame moved a little: every pose component, the translation and the
/// expressions (the person, their identities, stay).
Eigen::VectorXd moved(const Eigen::VectorXd& previous, std::uint32_t seed) {
  const tc::FrankModel& m = *small_frank();
  std::mt19937 rng(seed);
  std::normal_distribution<double> motion(0.0, 0.05);
  Eigen::VectorXd x = previous;
  for (const tc::ParameterBlock& b : m.blocks()) {
    if (b.name.find("_pose") == std::string::npos && b.name != "expression") continue;
    for (int i = 0; i < b.size; ++i) x[b.offset + i] += motion(rng);
  }
  x.segment<3>(m.block("translation").offset) += Vec3(0.03, -0.02, 0.01);
  const tc::ParameterBlock& e = m.block("expression");
  for (int i = 0; i < e.size; ++i) x[e.offset + i] = std::clamp(x[e.offset + i], 0.0, 1.0);
  return x;
}

const char* const kIdentityBlocks[] = {"body_identity", "face_identity", "hand_identity"};

TC_TEST(cold_fit_meets_noiseless_keypoints) {
  // Default options: every keypoint within its group's noise sigma, whatever the start.
  const tc::FrankFitOptions defaults;
  for (std::uint32_t seed : {11u, 12u, 13u}) {
    const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(*small_frank(), person(seed));
    const tc::FrameResult r = tc::fit_frank(small_frank(), sets, zeros(), defaults);
    print(r, sets);
    const auto worst = worst_by_group(r, sets);
    TC_CHECK_LE(worst.at("body"), defaults.body_sigma_m);
    TC_CHECK_LE(worst.at("hands"), defaults.hand_sigma_m);
    TC_CHECK_LE(worst.at("face"), defaults.face_sigma_m);
    TC_CHECK(r.input_changes.empty());
  }
  // Converged with weak priors: met to a fraction of a millimetre.
  const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(*small_frank(), person(11));
  const tc::FrameResult r = tc::fit_frank(small_frank(), sets, zeros(), converging_options());
  print(r, sets);
  const auto worst = worst_by_group(r, sets);
  TC_CHECK_LE(worst.at("body"), 5e-4);
  TC_CHECK_LE(worst.at("hands"), 1e-4);
  TC_CHECK_LE(worst.at("face"), 1e-4);
}

TC_TEST(warm_fit_follows_the_motion_and_holds_the_identities) {
  const Eigen::VectorXd previous = person(14);
  const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(*small_frank(), moved(previous, 15));
  tc::FrankFitOptions o;
  o.warm_start = true;
  const tc::FrameResult r = tc::fit_frank(small_frank(), sets, previous, o);
  print(r, sets);
  const auto worst = worst_by_group(r, sets);
  TC_CHECK_LE(worst.at("body"), o.body_sigma_m);
  TC_CHECK_LE(worst.at("hands"), o.hand_sigma_m);
  TC_CHECK_LE(worst.at("face"), o.face_sigma_m);
  for (const char* id : kIdentityBlocks) TC_CHECK(block_of(r.params, id) == block_of(previous, id));  // bit for bit
  for (const tc::StageReport& st : r.stages) {
    if (st.name == "rigid" || st.name == "body" || st.name == "poses") TC_CHECK(st.skipped);
  }
  // Not held, the identities move.
  o.warm_start_hold_identity = false;
  const tc::FrameResult free = tc::fit_frank(small_frank(), sets, previous, o);
  bool moved_any = false;
  for (const char* id : kIdentityBlocks) moved_any |= block_of(free.params, id) != block_of(previous, id);
  TC_CHECK(moved_any);
}

TC_TEST(rigid_and_body_stages_hold_the_rest) {
  // Later stages given no iterations: what the first stages free is all that moves.
  const Eigen::VectorXd truth = person(16);
  const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(*small_frank(), truth);
  Eigen::VectorXd start = zeros();
  for (const char* b : {"left_hand_pose", "right_hand_pose", "face_pose", "expression"}) {
    start.segment(small_frank()->block(b).offset, small_frank()->block(b).size) = block_of(person(17), b);
  }
  tc::FrankFitOptions o;
  o.closed_form_start = false;
  o.parts_iterations = o.pose_iterations = o.all_iterations = 0;
  const tc::FrameResult body = tc::fit_frank(small_frank(), sets, start, o);
  print(body, sets);
  for (const tc::ParameterBlock& b : small_frank()->blocks()) {
    const bool free = b.name == "body_pose" || b.name == "body_identity" || b.name == "translation";
    TC_CHECK(free == (block_of(body.params, b.name) != block_of(start, b.name)));
  }
  TC_CHECK_LE(worst_by_group(body, sets).at("body"), 0.02);  // the body stage fitted the body
  o.body_iterations = 0;
  const tc::FrameResult rigid = tc::fit_frank(small_frank(), sets, start, o);
  const Eigen::VectorXd pose = block_of(rigid.params, "body_pose");
  TC_CHECK(pose.head<3>() != block_of(start, "body_pose").head<3>());
  TC_CHECK(pose.tail(pose.size() - 3) == block_of(start, "body_pose").tail(pose.size() - 3));
  TC_CHECK(block_of(rigid.params, "body_identity") == block_of(start, "body_identity"));
  // The root turned and moved onto the torso.
  TC_CHECK_LE((block_of(rigid.params, "translation") - block_of(truth, "translation")).norm(), 0.1);
}

TC_TEST(parts_no_keypoint_sees_are_held) {
  const tc::FrankModel& m = *small_frank();
  const Eigen::VectorXd truth = person(18);
  const std::vector<tc::FrankKeypointSet> sets = {tc_test::keypoints_at(m, tc_test::kBodyKeypoints, truth),
                                                  tc_test::keypoints_at(m, tc_test::kLeftHandKeypoints, truth)};
  const tc::FrankFitOptions o;
  const tc::FrankProblem problem = tc::build_frank_problem(small_frank(), sets, o);
  auto seen = [&](const std::string& name) {
    return problem.seen_blocks.count(static_cast<int>(&m.block(name) - m.blocks().data())) > 0;
  };
  TC_CHECK(seen("left_hand_pose") && seen("hand_identity"));
  TC_CHECK(!seen("right_hand_pose") && !seen("face_pose") && !seen("face_identity") && !seen("expression"));
  const tc::FrameResult r = tc::fit_frank(small_frank(), sets, zeros(), o);
  for (const char* b : {"face_pose", "face_identity", "expression"}) TC_CHECK(block_of(r.params, b).isZero(0.0));
  TC_CHECK(block_of(r.params, "left_hand_pose") != block_of(zeros(), "left_hand_pose"));
  // The unseen hand is held relaxed: each joint flexed by hand_rest_curl of its flexion range.
  const tc::FrankModel::BlockLimits& bl = *m.limits_of("right_hand_pose");
  Eigen::VectorXd relaxed = Eigen::VectorXd::Zero(m.block("right_hand_pose").size);
  for (int j = 0; j < relaxed.size() / 3; ++j) {
    relaxed.segment<3>(3 * j) = bl.axis(j, 0) * (bl.lower[3 * j] + o.hand_rest_curl * (bl.upper[3 * j] - bl.lower[3 * j]));
  }
  TC_CHECK_LE((block_of(r.params, "right_hand_pose") - relaxed).cwiseAbs().maxCoeff(), 1e-12);
}

TC_TEST(temporal_priors_pull_each_pose_and_expression_to_the_previous_frame) {
  const tc::FrankModel& m = *small_frank();
  const Eigen::VectorXd previous = person(19);
  tc::FrankFitOptions o;
  o.temporal_pose_sigma_rad = 0.1;
  o.temporal_expression_sigma = 0.3;
  tc::FrameTerms terms;
  tc::add_temporal_priors(m, previous, o, &terms);
  std::set<std::string> names;
  for (const tc::PriorTerm& p : terms.priors) {
    names.insert(p.name);
    TC_CHECK(p.name == "temporal_" + p.block);
    const tc::ParameterBlock& b = m.block(p.block);
    TC_REQUIRE(p.cost->num_residuals() == b.size);
    const double sigma = p.block == "expression" ? 0.3 : 0.1;
    std::vector<double> x(previous.data() + b.offset, previous.data() + b.offset + b.size), r(b.size);
    const double* blocks[] = {x.data()};
    TC_REQUIRE(p.cost->Evaluate(blocks, r.data(), nullptr));
    for (double v : r) TC_CHECK_NEAR(v, 0.0, 1e-15);  // no pull at the previous frame
    x[1] += 0.05;
    TC_REQUIRE(p.cost->Evaluate(blocks, r.data(), nullptr));
    for (int i = 0; i < b.size; ++i) TC_CHECK_NEAR(std::abs(r[i]), i == 1 ? 0.05 / sigma : 0.0, 1e-12);
  }
  TC_CHECK(names == std::set<std::string>({"temporal_body_pose", "temporal_face_pose", "temporal_left_hand_pose",
                                           "temporal_right_hand_pose", "temporal_expression"}));
  // A spread of 0 is off.
  o.temporal_expression_sigma = 0.0;
  tc::FrameTerms no_expression;
  tc::add_temporal_priors(m, previous, o, &no_expression);
  TC_CHECK(no_expression.priors.size() == 4);
  TC_CHECK_THROWS(tc::add_temporal_priors(m, previous.head(10), o, &terms), std::invalid_argument, "initial");
}

TC_TEST(temporal_priors_keep_what_the_keypoints_cannot_see) {
  // The keypoints do not see how a bend splits along the spine: the previous frame's split
  // stays with the temporal pull, and spreads out (towards the pose prior's even split) without.
  const tc::FrankModel& m = *small_frank();
  Eigen::VectorXd previous = person(20);
  const int pose = m.block("body_pose").offset;
  for (const char* j : {"spine_01", "spine_02", "spine_03"}) previous.segment<3>(pose + 3 * tc_test::body_joint(m, j)).setZero();
  previous[pose + 3 * tc_test::body_joint(m, "spine_01")] = 0.5;  // forward
  const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(m, previous);
  auto spine_drift = [&](double sigma) {
    tc::FrankFitOptions o = converging_options();
    o.body_pose_sigma_rad = 0.3;
    o.body_pose_range_fraction = 0.35;
    o.warm_start = true;
    o.temporal_pose_sigma_rad = sigma;
    const tc::FrameResult r = tc::fit_frank(small_frank(), sets, previous, o);
    double drift = 0.0;
    for (const char* j : {"spine_01", "spine_02", "spine_03"}) {
      const int at = pose + 3 * tc_test::body_joint(m, j);
      drift = std::max(drift, (r.params.segment<3>(at) - previous.segment<3>(at)).norm());
    }
    std::printf("    temporal sigma %.2f rad: spine drifts %.4f rad\n", sigma, drift);
    return drift;
  };
  const double held = spine_drift(0.05), loose = spine_drift(0.0);
  TC_CHECK(loose > 0.05);
  TC_CHECK_LE(held, 0.25 * loose);
}

TC_TEST(bad_options_are_refused_by_name) {
  const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(*small_frank(), person(21));
  auto refused = [&](const std::function<void(tc::FrankFitOptions&)>& edit, const std::string& name) {
    tc::FrankFitOptions o;
    edit(o);
    TC_CHECK_THROWS(tc::build_frank_problem(small_frank(), sets, o), std::invalid_argument, "FitOptions." + name);
    TC_CHECK_THROWS(tc::fit_frank(small_frank(), sets, zeros(), o), std::invalid_argument, "FitOptions." + name);
  };
  refused([](tc::FrankFitOptions& o) { o.trust_region_radius = 0.0; }, "trust_region_radius");
  refused([](tc::FrankFitOptions& o) { o.warm_trust_region_radius = std::nan(""); }, "warm_trust_region_radius");
  refused([](tc::FrankFitOptions& o) { o.body_pose_sigma_rad = -1.0; }, "body_pose_sigma_rad");
  refused([](tc::FrankFitOptions& o) { o.body_iterations = -1; }, "body_iterations");
  refused([](tc::FrankFitOptions& o) { o.warm_widened_iterations = -2; }, "warm_widened_iterations");
  refused([](tc::FrankFitOptions& o) { o.function_tolerance = -1e-3; }, "function_tolerance");
  refused([](tc::FrankFitOptions& o) { o.min_cost_change = INFINITY; }, "min_cost_change");
  refused([](tc::FrankFitOptions& o) { o.seam_pair_step = 0; }, "seam_pair_step");
  refused([](tc::FrankFitOptions& o) { o.temporal_pose_sigma_rad = -0.1; }, "temporal_pose_sigma_rad");
  refused([](tc::FrankFitOptions& o) { o.hand_rest_curl = 1.5; }, "hand_rest_curl");
  refused([](tc::FrankFitOptions& o) { o.warm_loss_widen_to_median = -1.0; }, "warm_loss_widen_to_median");
  // A keypoint set of no known group, and a start of the wrong size, are named too.
  std::vector<tc::FrankKeypointSet> odd = sets;
  odd[0].group = "feet";
  TC_CHECK_THROWS(tc::build_frank_problem(small_frank(), odd, tc::FrankFitOptions()), std::invalid_argument, "feet");
  TC_CHECK_THROWS(tc::fit_frank(small_frank(), sets, zeros().head(20), tc::FrankFitOptions()), std::invalid_argument,
                  "initial: expected 183");
  Eigen::VectorXd nan_start = zeros();
  nan_start[7] = std::nan("");
  TC_CHECK_THROWS(tc::fit_frank(small_frank(), sets, nan_start, tc::FrankFitOptions()), std::invalid_argument,
                  "initial: non-finite");
}

TC_TEST(thinned_seams_keep_their_stiffness) {
  // Every seam_pair_step-th pair of a ring is kept, weighted so the ring pulls as hard as whole.
  const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(*small_frank(), person(22));
  for (int step : {1, 3, 4}) {
    tc::FrankFitOptions o;
    o.seam_pair_step = step;
    const tc::FrankProblem problem = tc::build_frank_problem(small_frank(), sets, o);
    std::vector<const tc::SeamErrorFunction*> seams;
    for (const tc::SkinnedTerm& t : problem.terms.skinned) {
      if (const auto* seam = dynamic_cast<const tc::SeamErrorFunction*>(t.cost.get())) seams.push_back(seam);
    }
    TC_REQUIRE(seams.size() == 3);  // face, left hand, right hand
    for (const tc::SeamErrorFunction* seam : seams) {
      double sum = 0.0;
      for (const tc::SeamPair& p : seam->pairs()) sum += p.weight;
      TC_CHECK(static_cast<int>(seam->pairs().size()) == (8 + step - 1) / step);
      TC_CHECK_NEAR(sum, 8.0, 1e-12);  // 8 pairs per ring
      TC_CHECK_NEAR(seam->weight(), 1.0 / (o.seam_sigma_m * o.seam_sigma_m), 1e-6);
    }
  }
}

TC_TEST(fits_repeat_bit_for_bit_between_other_fits) {
  // The model keeps posed joints and shaped rest vertices per thread between evaluations: a fit
  // of another person in between must not leak into a repeated fit.
  const std::vector<tc::FrankKeypointSet> a = tc_test::all_keypoints_at(*small_frank(), person(23));
  const std::vector<tc::FrankKeypointSet> b = tc_test::all_keypoints_at(*small_frank(), person(24));
  const tc::FrankFitOptions o;
  const tc::FrameResult first = tc::fit_frank(small_frank(), a, zeros(), o);
  const tc::FrameResult other = tc::fit_frank(small_frank(), b, zeros(), o);
  const tc::FrameResult again = tc::fit_frank(small_frank(), a, zeros(), o);
  TC_CHECK(first.params == again.params);
  TC_CHECK(first.params != other.params);
}

}  // namespace
