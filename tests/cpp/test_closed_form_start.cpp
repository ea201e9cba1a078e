// The closed-form starting pose (closed_form_start) on the small Frank of small_frank.h: the
// torso gives the global rotation and translation, limbs and fingers point along the
// keypoints' bone directions, an elbow bends about its hinge only, and a frame whose torso is
// not seen leaves the parameters alone.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "model/rotation.h"
#include "small_frank.h"
#include "solver/closed_form_start.h"
#include "test_harness.h"

namespace {

using tc_test::small_frank;
using Vec3 = Eigen::Vector3d;

const Vec3 kRoot(0.3, -0.5, 2.0);          // a large global rotation
const Vec3 kTranslation(0.4, -0.2, 0.1);

/// Rest pose turned by kRoot and moved by kTranslation.
Eigen::VectorXd placed() {
  const tc::FrankModel& m = *small_frank();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(m.num_params());
  x.segment<3>(m.block("body_pose").offset) = kRoot;
  x.segment<3>(m.block("translation").offset) = kTranslation;
  return x;
}

/// The body joint's pose (angle-axis) in `x`.
Eigen::VectorBlock<Eigen::VectorXd, 3> pose_of(Eigen::VectorXd& x, const std::string& name) {
  return x.segment<3>(small_frank()->block("body_pose").offset + 3 * tc_test::body_joint(*small_frank(), name));
}

/// Largest distance (m) between the model's joint keypoints (those standing for a rig joint or a
/// fingertip) at `x` and each set's targets.
double worst_keypoint(const Eigen::VectorXd& x, const std::vector<tc::FrankKeypointSet>& sets) {
  double worst = 0.0;
  for (const tc::FrankKeypointSet& s : sets) {
    const tc::FrankKeypointSet at = tc_test::keypoints_at(*small_frank(), s.name, x);
    const std::vector<std::string>& joints = small_frank()->convention(s.name)->joints;
    for (Eigen::Index k = 0; k < s.targets.rows(); ++k) {
      if (!joints[k].empty()) worst = std::max(worst, (at.targets.row(k) - s.targets.row(k)).norm());
    }
  }
  return worst;
}

/// The elbow's hinge: minus the third axis of the forearm's joint-limit frame.
Vec3 hinge_of(const std::string& elbow) {
  const tc::FrankModel::BlockLimits& l = *small_frank()->limits_of("body_pose");
  return -l.axis(static_cast<std::size_t>(tc_test::body_joint(*small_frank(), elbow)), 2).normalized();
}

TC_TEST(torso_gives_the_global_rotation_and_translation) {
  const tc::FrankModel& m = *small_frank();
  const Eigen::VectorXd truth = placed();
  const std::vector<tc::FrankKeypointSet> sets = {tc_test::keypoints_at(m, tc_test::kBodyKeypoints, truth)};
  Eigen::VectorXd x = Eigen::VectorXd::Zero(m.num_params());
  for (const char* b : {"body_identity", "face_pose", "expression", "left_hand_pose"}) {
    x.segment(m.block(b).offset, m.block(b).size).setConstant(0.01);  // not the closed form's to write
  }
  const Eigen::VectorXd before = x;
  TC_REQUIRE(tc::closed_form_start(m, sets, &x));
  const Eigen::Matrix3d r = tc::rotation_from_angle_axis(x.segment<3>(m.block("body_pose").offset));
  TC_CHECK_LE((r - tc::rotation_from_angle_axis(kRoot)).cwiseAbs().maxCoeff(), 1e-9);
  // The start poses the mean shape: another body identity leaves the translation near.
  TC_CHECK_LE((x.segment<3>(m.block("translation").offset) - kTranslation).norm(), 0.02);
  for (const char* b : {"body_identity", "face_pose", "expression", "left_hand_pose", "face_identity"}) {
    TC_CHECK(x.segment(m.block(b).offset, m.block(b).size) == before.segment(m.block(b).offset, m.block(b).size));
  }
  // At the mean shape the translation is exact, and every keypoint lands.
  Eigen::VectorXd y = Eigen::VectorXd::Zero(m.num_params());
  TC_REQUIRE(tc::closed_form_start(m, sets, &y));
  TC_CHECK_LE((y.segment<3>(m.block("translation").offset) - kTranslation).norm(), 1e-9);
  TC_CHECK_LE(worst_keypoint(y, sets), 1e-9);
}

TC_TEST(elbow_bends_about_its_hinge_to_the_keypoints) {
  Eigen::VectorXd truth = placed();
  pose_of(truth, "upperarm_l") = Vec3(0.3, -0.4, 0.2);  // swung, raised and twisted
  pose_of(truth, "lowerarm_l") = 0.9 * hinge_of("lowerarm_l");
  pose_of(truth, "upperarm_r") = Vec3(-0.2, 0.3, -0.5);
  pose_of(truth, "lowerarm_r") = 0.5 * hinge_of("lowerarm_r");
  pose_of(truth, "thigh_l") = Vec3(-0.6, 0.1, 0.0);     // hip flexed
  pose_of(truth, "calf_l") = Vec3(0.8, 0.0, 0.0);       // knee bent
  const std::vector<tc::FrankKeypointSet> sets = {tc_test::keypoints_at(*small_frank(), tc_test::kBodyKeypoints, truth)};
  Eigen::VectorXd x = Eigen::VectorXd::Zero(small_frank()->num_params());
  const double before = worst_keypoint(x, sets);
  TC_REQUIRE(tc::closed_form_start(*small_frank(), sets, &x));
  const double after = worst_keypoint(x, sets);
  std::printf("    body keypoints off by %.1f mm at rest, %.2g mm from the closed form\n", 1e3 * before, 1e3 * after);
  TC_CHECK_LE(after, 1e-6);
  for (const auto& [elbow, bend] : {std::make_pair("lowerarm_l", 0.9), std::make_pair("lowerarm_r", 0.5)}) {
    const Vec3 e = pose_of(x, elbow);
    TC_CHECK_LE(e.cross(hinge_of(elbow)).norm(), 1e-6);  // about the hinge alone
    TC_CHECK_NEAR(e.dot(hinge_of(elbow)), bend, 1e-6);
  }
}

TC_TEST(limbs_and_fingers_point_along_the_bones) {
  // Any pose of the arms, legs and fingers within their limits (the spine, neck and clavicles
  // straight: the torso then is rigid): every body and hand keypoint is met.
  const tc::FrankModel& m = *small_frank();
  for (std::uint32_t seed : {41u, 42u, 43u}) {
    Eigen::VectorXd truth = tc_test::plausible_params(m, seed, 0.5, kRoot, kTranslation);
    for (const char* id : {"body_identity", "face_identity", "hand_identity"}) {
      truth.segment(m.block(id).offset, m.block(id).size).setZero();
    }
    for (const char* j : {"spine_01", "spine_02", "spine_03", "neck_01", "head", "clavicle_l", "clavicle_r"}) {
      pose_of(truth, j).setZero();
    }
    std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(m, truth);
    sets.pop_back();  // the face has no bones
    Eigen::VectorXd x = Eigen::VectorXd::Zero(m.num_params());
    const double before = worst_keypoint(x, sets);
    TC_REQUIRE(tc::closed_form_start(m, sets, &x));
    const double after = worst_keypoint(x, sets);
    std::printf("    seed %u: keypoints off by %.1f mm at rest, %.2g mm from the closed form\n", seed, 1e3 * before,
                1e3 * after);
    TC_CHECK_LE(after, 1e-6);
    TC_CHECK(before > 0.1);
  }
}

TC_TEST(too_little_torso_leaves_the_parameters) {
  const tc::FrankModel& m = *small_frank();
  std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(m, placed());
  const std::vector<std::string>& joints = m.convention(tc_test::kBodyKeypoints)->joints;
  for (std::size_t k = 0; k < joints.size(); ++k) {
    if (joints[k] == "upperarm_l" || joints[k] == "thigh_r") sets[0].confidences[k] = 0.0;  // 2 of the 4 left
  }
  Eigen::VectorXd x = Eigen::VectorXd::Constant(m.num_params(), 0.02);
  const Eigen::VectorXd before = x;
  TC_CHECK(!tc::closed_form_start(m, sets, &x));
  TC_CHECK(x == before);
  // Three of the four are enough.
  sets[0].confidences.setOnes();
  for (std::size_t k = 0; k < joints.size(); ++k) {
    if (joints[k] == "thigh_r") sets[0].confidences[k] = 0.0;
  }
  TC_CHECK(tc::closed_form_start(m, sets, &x));
}

}  // namespace
