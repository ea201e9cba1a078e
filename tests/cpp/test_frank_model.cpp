// The small stitched model the solver tests fit (small_frank.h), and FrankModel's evaluation on
// it, also with the hands' rest frames turned from the body's: the rest mesh is the body's
// template, joint keypoints are rigid with their bones, seams stay closed under pose, and the
// Jacobian (full and by columns) matches central differences.
#include <cmath>

#include <Eigen/Geometry>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "small_frank.h"
#include "test_harness.h"

namespace {

using tc_test::small_frank;

/// The small Frank with its hands' rest frames turned 40 degrees from the body's.
const tc::FrankModel& turned_frank() {
  static const tc::FrankModel model = tc_test::make_small_frank(40.0);
  return model;
}

Eigen::VectorXd posed(const tc::FrankModel& m, std::uint32_t seed) {
  return tc_test::plausible_params(m, seed, 0.4, Eigen::Vector3d(0.3, -0.2, 1.1), Eigen::Vector3d(0.2, -0.1, 0.05));
}

/// The seams' gaps (m) at `params`.
std::vector<double> seam_gaps(const tc::FrankModel& m, const Eigen::VectorXd& params) {
  std::vector<std::int32_t> ids;
  for (const auto& [a, b] : m.seam_point_pairs()) {
    ids.push_back(a);
    ids.push_back(b);
  }
  const tc::RowMatrixX3d p = tc_test::points_at(m, params, ids);
  std::vector<double> gaps;
  for (Eigen::Index i = 0; i + 1 < p.rows(); i += 2) gaps.push_back((p.row(i) - p.row(i + 1)).norm());
  return gaps;
}

TC_TEST(small_frank_is_complete) {
  const tc::FrankModel& m = *small_frank();
  std::printf("    %d unified vertices, %d sources, %d parameters, %zu seam pairs\n", m.num_unified(), m.num_sources(),
              m.num_params(), m.seams.size());
  TC_CHECK(m.num_params() == 183);
  const std::vector<std::string> blocks = {"translation", "body_pose", "body_identity", "face_pose", "face_identity",
                                           "expression", "left_hand_pose", "right_hand_pose", "hand_identity"};
  TC_REQUIRE(m.parameter_blocks.size() == blocks.size());
  for (std::size_t b = 0; b < blocks.size(); ++b) TC_CHECK(m.parameter_blocks[b].name == blocks[b]);
  for (const char* c : {tc_test::kBodyKeypoints, tc_test::kLeftHandKeypoints, tc_test::kRightHandKeypoints,
                        tc_test::kFaceKeypoints}) {
    TC_CHECK(m.convention(c) != nullptr);
  }
  TC_CHECK(m.convention(tc_test::kBodyKeypoints)->group == "body");
  TC_CHECK(m.convention(tc_test::kLeftHandKeypoints)->group == "hands");
  TC_CHECK(m.convention(tc_test::kFaceKeypoints)->group == "face");
  for (const char* b : {"body_pose", "face_pose", "left_hand_pose", "right_hand_pose"}) {
    TC_REQUIRE(m.limits_of(b) != nullptr);
    TC_CHECK(static_cast<int>(m.limits_of(b)->lower.size()) == m.block(b).size);
  }
  // The hands' seam rings ride on the body as the body's ring is skinned; the face's does not.
  TC_CHECK(m.seam_rides_with_body(2) && m.seam_rides_with_body(3));
  TC_CHECK(!m.seam_rides_with_body(1));
  // Parts sit in their own rest frames: shifted, and for the turned variant the hands turned.
  for (int p = 1; p < tc::FrankModel::kNumParts; ++p) {
    TC_CHECK(m.attachments[p].gamma_rotation.isIdentity(0.0));
    TC_CHECK((m.parts[p].joints.row(0) - m.parts[0].joints.row(m.attachments[p].body_joint)).norm() > 0.1);
  }
  TC_CHECK_NEAR(Eigen::AngleAxisd(turned_frank().attachments[2].gamma_rotation).angle(), 40.0 * M_PI / 180.0, 1e-12);
  // At rest the unified skin is the body's template, whichever part each vertex blends.
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(m.num_params());
  TC_CHECK_LE((tc_test::skin_at(m, zero) - m.parts[0].vertices).cwiseAbs().maxCoeff(), 1e-12);
}

TC_TEST(joint_keypoints_are_rigid_with_their_bones) {
  for (const tc::FrankModel* model : {small_frank().get(), &turned_frank()}) {
  const tc::FrankModel& m = *model;
  Eigen::VectorXd x = posed(m, 1);
  for (const char* id : {"body_identity", "face_identity", "hand_identity"}) {
    x.segment(m.block(id).offset, m.block(id).size).setZero();
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(m.num_params());
  const tc::LbsModel& body = m.parts[0];
  const std::vector<std::string>& names = m.joint_names[0];
  for (const char* conv : {tc_test::kBodyKeypoints, tc_test::kLeftHandKeypoints}) {
    const tc::FrankKeypointSet rest = tc_test::keypoints_at(m, conv, zero), now = tc_test::keypoints_at(m, conv, x);
    const std::vector<std::string>& joints = m.convention(conv)->joints;
    int pairs = 0;
    for (std::size_t a = 0; a < joints.size(); ++a) {
      for (std::size_t b = 0; b < joints.size(); ++b) {
        if (joints[a].empty() || joints[b].empty() || a == b) continue;
        // Bones: a body joint and its parent, or consecutive keypoints of one finger.
        bool bone = false;
        for (int j = 1; j < body.num_joints(); ++j) {
          bone |= names[j] == joints[b] && names[body.parents[j]] == joints[a];
        }
        bone |= std::string(conv) != tc_test::kBodyKeypoints && b == a + 1 && a % 4 != 0;
        if (!bone) continue;
        ++pairs;
        TC_CHECK_NEAR((now.targets.row(b) - now.targets.row(a)).norm(), (rest.targets.row(b) - rest.targets.row(a)).norm(),
                      1e-12);
      }
    }
    TC_CHECK(pairs >= 8);
  }
  }
}

TC_TEST(seams_stay_closed_under_pose) {
  // The hands' rings ride exactly as the body's; so does the face's at the body's mean identity.
  // Another body identity moves the body's head joint against its neck, the face's does not:
  // with the head turned the face's ring then opens a little (as in the real model).
  for (const tc::FrankModel* model : {small_frank().get(), &turned_frank()}) {
  const tc::FrankModel& m = *model;
  for (std::uint32_t seed : {2u, 3u}) {
    Eigen::VectorXd x = posed(m, seed);
    const std::vector<double> gaps = seam_gaps(m, x);
    x.segment(m.block("body_identity").offset, m.block("body_identity").size).setZero();
    const std::vector<double> mean_body = seam_gaps(m, x);
    for (std::size_t i = 0; i < gaps.size(); ++i) {
      TC_CHECK_LE(mean_body[i], 1e-12);
      TC_CHECK_LE(gaps[i], m.seams[i].part == 1 ? 2e-3 : 1e-12);
    }
  }
  }
}

TC_TEST(jacobian_matches_central_differences) {
  for (const tc::FrankModel* model : {small_frank().get(), &turned_frank()}) {
  const tc::FrankModel& m = *model;
  const Eigen::VectorXd x = posed(m, 4);
  // Body, blended, seam-riding, finger, eye (extra unified) and raw source vertices.
  std::vector<std::int32_t> ids;
  std::mt19937 rng(5);
  for (int i = 0; i < 24; ++i) ids.push_back(static_cast<std::int32_t>(rng() % static_cast<unsigned>(m.num_unified())));
  for (const auto& [a, b] : m.seam_point_pairs()) {
    if (ids.size() < 40) {
      ids.push_back(a);
      ids.push_back(b);
    }
  }
  ids.push_back(m.num_unified() - 1);
  // The left hand's palm rings as the hand part poses them: they ride on the wrist and forearm.
  for (int i = 0; i < 16; ++i) ids.push_back(m.num_unified() + m.source_offset(2) + i);
  const int n = static_cast<int>(ids.size()), p = m.num_params();
  tc::RowMatrixXd jac(3 * n, p);
  tc::RowMatrixX3d pos(n, 3);
  m.evaluate(x.data(), ids, pos.data(), jac.data());
  double worst = 0.0;
  const double h = 1e-6;
  for (int c = 0; c < p; ++c) {
    Eigen::VectorXd a = x, b = x;
    a[c] += h;
    b[c] -= h;
    const tc::RowMatrixX3d fa = tc_test::points_at(m, a, ids), fb = tc_test::points_at(m, b, ids);
    for (int i = 0; i < n; ++i) {
      for (int r = 0; r < 3; ++r) worst = std::max(worst, std::abs((fa(i, r) - fb(i, r)) / (2 * h) - jac(3 * i + r, c)));
    }
  }
  std::printf("    worst Jacobian error %.3g over %d points x %d parameters\n", worst, n, p);
  TC_CHECK_LE(worst, 1e-6);
  // A few columns alone: the same numbers.
  const std::vector<int> columns = {0, 5, m.block("body_identity").offset + 1, m.block("expression").offset,
                                    m.block("left_hand_pose").offset + 7, m.block("hand_identity").offset + 1};
  tc::RowMatrixXd some(3 * n, static_cast<int>(columns.size()));
  m.evaluate_columns(x.data(), ids, columns, pos.data(), some.data());
  for (std::size_t k = 0; k < columns.size(); ++k) {
    TC_CHECK_LE((some.col(static_cast<int>(k)) - jac.col(columns[k])).cwiseAbs().maxCoeff(), 1e-12);
  }
  }
}

}  // namespace

