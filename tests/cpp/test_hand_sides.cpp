// Hands given on the wrong side (fix_hand_sides, report_as_given, and fit_frank using them) on
// the small Frank of small_frank.h: swapped hands are swapped back and the fit is the one of
// the hands given right, a lone mislabelled hand is fitted as the other side's, a second copy
// of a hand is left out, and clean input, a body with its own wrists swapped, or a body that
// sees neither wrists nor elbows change nothing.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "small_frank.h"
#include "solver/hand_sides.h"
#include "test_harness.h"

namespace {

using tc_test::small_frank;

Eigen::VectorXd person() {
  return tc_test::plausible_params(*small_frank(), 31, 0.35, Eigen::Vector3d(0.1, 0.2, -1.2),
                                   Eigen::Vector3d(-0.2, 0.5, 0.0));
}

Eigen::VectorXd zeros() { return Eigen::VectorXd::Zero(small_frank()->num_params()); }

/// Body, left hand, right hand, face.
std::vector<tc::FrankKeypointSet> frame() { return tc_test::all_keypoints_at(*small_frank(), person()); }
constexpr int kLeft = 1, kRight = 2;

bool same(const tc::FrankKeypointSet& a, const tc::FrankKeypointSet& b) {
  return a.name == b.name && a.targets == b.targets && a.confidences == b.confidences &&
         a.regressor.point_ids == b.regressor.point_ids && a.regressor.weights == b.regressor.weights;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

/// Largest distance (m) between the model's keypoints of `convention` at `params` and `targets`.
double off_by(const Eigen::VectorXd& params, const std::string& convention, const tc::KeypointErrorFunction::Targets& targets) {
  return (tc_test::keypoints_at(*small_frank(), convention, params).targets - targets).rowwise().norm().maxCoeff();
}

TC_TEST(clean_hands_change_nothing) {
  const std::vector<tc::FrankKeypointSet> given = frame();
  std::vector<tc::FrankKeypointSet> sets = given;
  const tc::HandSideChanges changes = tc::fix_hand_sides(*small_frank(), &sets);
  TC_CHECK(changes.messages.empty());
  TC_CHECK(changes.fitted_as.empty());
  for (std::size_t i = 0; i < sets.size(); ++i) TC_CHECK(same(sets[i], given[i]));
}

TC_TEST(swapped_hands_are_swapped_back) {
  const std::vector<tc::FrankKeypointSet> clean = frame();
  std::vector<tc::FrankKeypointSet> swapped = clean;
  std::swap(swapped[kLeft].targets, swapped[kRight].targets);
  std::vector<tc::FrankKeypointSet> sets = swapped;
  const tc::HandSideChanges changes = tc::fix_hand_sides(*small_frank(), &sets);
  TC_REQUIRE(changes.messages.size() == 1);
  std::printf("    %s\n", changes.messages[0].c_str());
  TC_CHECK(contains(changes.messages[0], "swapped"));
  TC_CHECK(changes.fitted_as.at(tc_test::kLeftHandKeypoints) == tc_test::kRightHandKeypoints);
  TC_CHECK(changes.fitted_as.at(tc_test::kRightHandKeypoints) == tc_test::kLeftHandKeypoints);
  for (std::size_t i = 0; i < sets.size(); ++i) TC_CHECK(same(sets[i], clean[i]));

  // The fit: the one of the hands given right, reported under the names they were given under.
  const tc::FrankFitOptions o;
  const tc::FrameResult right = tc::fit_frank(small_frank(), clean, zeros(), o);
  const tc::FrameResult fixed = tc::fit_frank(small_frank(), swapped, zeros(), o);
  TC_CHECK(fixed.params == right.params);
  TC_CHECK(fixed.input_changes == changes.messages);
  const std::string left = tc_test::kLeftHandKeypoints;
  TC_CHECK_LE((fixed.keypoint_positions.at(left) - swapped[kLeft].targets).rowwise().norm().maxCoeff(), o.hand_sigma_m);
  TC_CHECK(fixed.keypoint_distances.at(left) == right.keypoint_distances.at(tc_test::kRightHandKeypoints));
  // Fitted as given, each wrist is pulled across the body.
  tc::FrankFitOptions as_given = o;
  as_given.fix_hand_sides = false;
  const tc::FrameResult crossed = tc::fit_frank(small_frank(), swapped, zeros(), as_given);
  TC_CHECK(crossed.input_changes.empty());
  const double bad = off_by(crossed.params, left, clean[kLeft].targets), good = off_by(fixed.params, left, clean[kLeft].targets);
  std::printf("    left hand keypoints off by %.1f mm as given, %.1f mm swapped back\n", 1e3 * bad, 1e3 * good);
  TC_CHECK(bad > 0.1);
  TC_CHECK_LE(good, o.hand_sigma_m);
}

TC_TEST(swapped_hands_without_wrists_are_judged_by_their_keypoints) {
  std::vector<tc::FrankKeypointSet> sets = frame();
  std::swap(sets[kLeft].targets, sets[kRight].targets);
  sets[kLeft].confidences[0] = sets[kRight].confidences[0] = 0.0;  // the hands' wrist keypoints
  const tc::HandSideChanges changes = tc::fix_hand_sides(*small_frank(), &sets);
  TC_REQUIRE(changes.messages.size() == 1);
  TC_CHECK(contains(changes.messages[0], "swapped") && contains(changes.messages[0], "wrist not seen"));
  TC_CHECK(sets[kLeft].targets.bottomRows(20) == frame()[kLeft].targets.bottomRows(20));
}

TC_TEST(lone_mislabelled_hand_is_fitted_as_the_other_side) {
  const std::vector<tc::FrankKeypointSet> all = frame();
  // Only a "left" hand is given, and it is the right one.
  tc::FrankKeypointSet mislabelled = all[kLeft];
  mislabelled.targets = all[kRight].targets;
  const std::vector<tc::FrankKeypointSet> given = {all[0], mislabelled, all[3]};
  std::vector<tc::FrankKeypointSet> sets = given;
  const tc::HandSideChanges changes = tc::fix_hand_sides(*small_frank(), &sets);
  TC_REQUIRE(changes.messages.size() == 1);
  std::printf("    %s\n", changes.messages[0].c_str());
  TC_CHECK(contains(changes.messages[0], "fitted as " + std::string(tc_test::kRightHandKeypoints)));
  TC_CHECK(changes.fitted_as.size() == 1);
  TC_CHECK(changes.fitted_as.at(tc_test::kLeftHandKeypoints) == tc_test::kRightHandKeypoints);
  TC_CHECK(sets[1].name == tc_test::kRightHandKeypoints);
  TC_CHECK(sets[1].regressor.point_ids == all[kRight].regressor.point_ids);
  TC_CHECK(sets[1].targets == all[kRight].targets);

  const tc::FrankFitOptions o;
  const tc::FrameResult r = tc::fit_frank(small_frank(), given, zeros(), o);
  TC_CHECK(r.input_changes == changes.messages);
  // Reported under the name it was given under; the other name was not given.
  TC_CHECK(r.keypoint_positions.count(tc_test::kLeftHandKeypoints) == 1);
  TC_CHECK(r.keypoint_positions.count(tc_test::kRightHandKeypoints) == 0);
  TC_CHECK(r.keypoint_distances.count(tc_test::kRightHandKeypoints) == 0);
  TC_CHECK_LE((r.keypoint_positions.at(tc_test::kLeftHandKeypoints) - mislabelled.targets).rowwise().norm().maxCoeff(),
              o.hand_sigma_m);
  TC_CHECK_LE(off_by(r.params, tc_test::kRightHandKeypoints, all[kRight].targets), o.hand_sigma_m);
}

TC_TEST(second_copy_of_a_hand_is_left_out) {
  std::vector<tc::FrankKeypointSet> sets = frame();
  sets[kRight].targets = sets[kLeft].targets;  // a detector's duplicate of the left hand
  const tc::FrankKeypointSet left = sets[kLeft];
  const tc::HandSideChanges changes = tc::fix_hand_sides(*small_frank(), &sets);
  TC_REQUIRE(changes.messages.size() == 1);
  TC_CHECK(contains(changes.messages[0], "left out"));
  TC_CHECK(changes.fitted_as.empty());
  TC_CHECK(sets[kRight].confidences.isZero(0.0));
  TC_CHECK(same(sets[kLeft], left));
}

TC_TEST(body_with_its_wrists_swapped_leaves_the_hands) {
  // The body's own wrist keypoints swapped, its elbows right: each hand is still a forearm from
  // its elbow, so the hands are right and stay.
  std::vector<tc::FrankKeypointSet> sets = frame();
  const std::vector<std::string>& joints = small_frank()->convention(tc_test::kBodyKeypoints)->joints;
  const int l = static_cast<int>(std::find(joints.begin(), joints.end(), "hand_l") - joints.begin());
  const int r = static_cast<int>(std::find(joints.begin(), joints.end(), "hand_r") - joints.begin());
  TC_REQUIRE(l < static_cast<int>(joints.size()) && r < static_cast<int>(joints.size()));
  const Eigen::RowVector3d wrist_l = sets[0].targets.row(l);
  sets[0].targets.row(l) = sets[0].targets.row(r);
  sets[0].targets.row(r) = wrist_l;
  const std::vector<tc::FrankKeypointSet> given = sets;
  const tc::HandSideChanges changes = tc::fix_hand_sides(*small_frank(), &sets);
  TC_CHECK(changes.fitted_as.empty());
  for (std::size_t i = 0; i < sets.size(); ++i) TC_CHECK(same(sets[i], given[i]));
}

TC_TEST(body_seeing_no_arms_judges_nothing) {
  std::vector<tc::FrankKeypointSet> sets = frame();
  std::swap(sets[kLeft].targets, sets[kRight].targets);
  const std::vector<std::string>& joints = small_frank()->convention(tc_test::kBodyKeypoints)->joints;
  for (std::size_t k = 0; k < joints.size(); ++k) {
    if (joints[k].rfind("hand_", 0) == 0 || joints[k].rfind("lowerarm_", 0) == 0) sets[0].confidences[k] = 0.0;
  }
  const std::vector<tc::FrankKeypointSet> given = sets;
  const tc::HandSideChanges changes = tc::fix_hand_sides(*small_frank(), &sets);
  TC_CHECK(changes.messages.empty() && changes.fitted_as.empty());
  for (std::size_t i = 0; i < sets.size(); ++i) TC_CHECK(same(sets[i], given[i]));
}

TC_TEST(reports_follow_the_names_given) {
  using Targets = tc::KeypointErrorFunction::Targets;
  auto result = [] {
    tc::FrameResult r;
    for (const char* name : {"body15", "hand21_left", "hand21_right"}) {
      const std::string n = name;
      const double tag = n == "hand21_left" ? 1.0 : n == "hand21_right" ? 2.0 : 3.0;  // who is where
      r.keypoint_positions[name] = Targets::Constant(2, 3, tag);
      r.keypoint_distances[name] = Eigen::VectorXd::Constant(2, tag);
      r.missing_keypoints[name] = static_cast<int>(tag);
    }
    return r;
  };
  tc::HandSideChanges swapped;
  swapped.messages = {"hand21_left and hand21_right swapped: ..."};
  swapped.fitted_as = {{"hand21_left", "hand21_right"}, {"hand21_right", "hand21_left"}};
  tc::FrameResult r = result();
  tc::report_as_given(swapped, &r);
  TC_CHECK(r.input_changes == swapped.messages);
  TC_CHECK(r.keypoint_positions.at("hand21_left")(0, 0) == 2.0 && r.keypoint_positions.at("hand21_right")(0, 0) == 1.0);
  TC_CHECK(r.keypoint_distances.at("hand21_left")[0] == 2.0 && r.missing_keypoints.at("hand21_right") == 1);
  TC_CHECK(r.keypoint_positions.at("body15")(0, 0) == 3.0);

  tc::HandSideChanges relabelled;
  relabelled.messages = {"hand21_left fitted as hand21_right: ..."};
  relabelled.fitted_as = {{"hand21_left", "hand21_right"}};
  tc::FrameResult lone = result();
  lone.keypoint_positions.erase("hand21_left");
  lone.keypoint_distances.erase("hand21_left");
  lone.missing_keypoints.erase("hand21_left");
  tc::report_as_given(relabelled, &lone);
  TC_CHECK(lone.keypoint_positions.count("hand21_right") == 0 && lone.missing_keypoints.count("hand21_right") == 0);
  TC_CHECK(lone.keypoint_positions.at("hand21_left")(0, 0) == 2.0 && lone.keypoint_distances.at("hand21_left")[1] == 2.0);

  tc::FrameResult untouched = result();
  tc::report_as_given(tc::HandSideChanges(), &untouched);
  TC_CHECK(untouched.input_changes.empty() && untouched.keypoint_positions.at("hand21_left")(0, 0) == 1.0);
}

}  // namespace
