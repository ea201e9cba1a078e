// Tracking one frame (track_frame) on the small Frank of small_frank.h: flow targets of the true
// next pose pull the fit onto it where the keypoints leave it free, the constant-velocity pull
// keeps a joint the data cannot see on its predicted path, each view's flow weighs alike however
// many targets it has, and bad input is refused by name.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "small_frank.h"
#include "solver/sequence_refine.h"
#include "solver/track_frame.h"
#include "test_harness.h"

namespace {

using tc_test::small_frank;
using Vec3 = Eigen::Vector3d;

Eigen::VectorXd person(std::uint32_t seed) {
  return tc_test::plausible_params(*small_frank(), seed, 0.3, Vec3(0.1, -0.05, 1.8), Vec3(0.2, -0.1, 0.05));
}

/// A camera `distance` m from the person's centre at `azimuth`, looking at it, 640x480.
tc::PinholeCamera camera_at(double azimuth, double distance) {
  const Vec3 centre(0.2, -0.1, 1.0);
  const Vec3 eye = centre + distance * Vec3(std::sin(azimuth), -std::cos(azimuth), 0.1);
  const Vec3 forward = (centre - eye).normalized();
  const Vec3 right = forward.cross(Vec3::UnitZ()).normalized();
  const Vec3 down = forward.cross(right);
  tc::PinholeCamera c;
  c.rotation.row(0) = right.transpose();
  c.rotation.row(1) = down.transpose();
  c.rotation.row(2) = forward.transpose();
  c.translation = -c.rotation * eye;
  c.fx = c.fy = 800;
  c.cx = 320;
  c.cy = 240;
  return c;
}

/// Every `stride`-th skin vertex seen by each camera, its target where it projects at `truth`.
tc::FlowObservations flow_at(const Eigen::VectorXd& truth, const std::vector<tc::PinholeCamera>& cameras, int stride) {
  tc::FlowObservations flow;
  flow.cameras = cameras;
  const tc::RowMatrixX3d skin = tc_test::skin_at(*small_frank(), truth);
  for (int c = 0; c < static_cast<int>(cameras.size()); ++c) {
    for (int i = c; i < skin.rows(); i += stride) {
      Eigen::Vector2d u;
      if (tc::project(cameras[c], skin.row(i).transpose(), &u)) flow.pairs.push_back({i, c, u, 1.0});
    }
  }
  return flow;
}

/// Mean distance of the skin at `x` from the skin at `truth`, mm.
double skin_error_mm(const Eigen::VectorXd& x, const Eigen::VectorXd& truth) {
  return 1e3 * (tc_test::skin_at(*small_frank(), x) - tc_test::skin_at(*small_frank(), truth)).rowwise().norm().mean();
}

}  // namespace

TC_TEST(flow_pulls_the_surface_where_the_keypoints_leave_it_free) {
  // Only the body's keypoints are seen at the next frame; the truth also twisted the forearms
  // (which no joint keypoint sees) and moved the expressions. The flow of two views says so.
  const Eigen::VectorXd before = person(31);
  Eigen::VectorXd truth = before;
  const tc::ParameterBlock& bp = small_frank()->block("body_pose");
  for (const char* j : {"lowerarm_l", "lowerarm_r", "upperarm_l"}) truth.segment<3>(bp.offset + 3 * tc_test::body_joint(*small_frank(), j)) += Vec3(0.25, -0.1, 0.15);
  const std::vector<tc::FrankKeypointSet> sets = {tc_test::keypoints_at(*small_frank(), tc_test::kBodyKeypoints, truth)};
  tc::TrackInput in;
  in.previous = before;
  tc::TrackOptions track;
  track.acceleration_pose_sigma = 0.0;  // nothing but the data
  tc::FrankFitOptions fit;
  const tc::FrameResult without = tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, nullptr);
  in.flow = flow_at(truth, {camera_at(0.3, 3.0), camera_at(2.2, 3.0)}, 3);
  tc::FlowReport report;
  const tc::FrameResult with = tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, &report);
  const double e_without = skin_error_mm(without.params, truth), e_with = skin_error_mm(with.params, truth);
  std::printf("    skin error without flow %.2f mm, with flow %.2f mm; flow %.2f -> %.2f px (view 0)\n", e_without, e_with,
              report.start_px[0], report.final_px[0]);
  TC_CHECK(e_with < 0.5 * e_without);
  TC_CHECK(report.pairs.size() == 2 && report.pairs[0] > 50 && report.pairs[1] > 50);
  TC_CHECK(report.final_px[0] < 0.3 * report.start_px[0] && report.final_px[1] < 0.3 * report.start_px[1]);
  TC_CHECK(with.term_costs.count("flow") == 1 && without.term_costs.count("flow") == 0);
  for (const auto& kv : with.term_costs) TC_CHECK(kv.first.rfind("flow_", 0) != 0);  // reported as one term
}

TC_TEST(the_constant_velocity_pull_keeps_an_unseen_joint_on_its_path) {
  // Frames t-2, t-1 of a steady turn of the head; at t nothing sees the head (body keypoints
  // without the head's): the pull puts it where the turn goes on.
  const tc::FrankModel& m = *small_frank();
  const tc::ParameterBlock& bp = m.block("body_pose");
  const int head = tc_test::body_joint(m, "head");
  Eigen::VectorXd x0 = person(8), x1 = x0;
  x1.segment<3>(bp.offset + 3 * head) += Vec3(0.0, 0.0, 0.04);
  Eigen::VectorXd truth = x1;
  truth.segment<3>(bp.offset + 3 * head) += Vec3(0.0, 0.0, 0.04);
  tc::FrankKeypointSet body = tc_test::keypoints_at(m, tc_test::kBodyKeypoints, truth);
  tc::TrackInput in;
  in.previous = x1;
  in.before_previous = x0;
  tc::TrackOptions track;
  tc::FrankFitOptions fit;
  fit.temporal_pose_sigma_rad = 0.0;  // the pull to the previous frame would hold it back
  const tc::FrameResult r = tc::track_frame(small_frank(), {body}, in, fit, track, nullptr, nullptr, nullptr);
  const Vec3 got = r.params.segment<3>(bp.offset + 3 * head), want = truth.segment<3>(bp.offset + 3 * head);
  std::printf("    head: got %.4f, predicted %.4f, previous %.4f (z)\n", got[2], want[2], x1[bp.offset + 3 * head + 2]);
  TC_CHECK_NEAR(got[2], want[2], 0.01);
  TC_CHECK(r.term_costs.count("acceleration_body_pose") == 1 && r.term_costs.count("acceleration_translation") == 1);
  // The data alone leave the head where it was: the pull is what moved it.
  tc::TrackOptions off = track;
  off.acceleration_pose_sigma = 0.0;
  const tc::FrameResult still = tc::track_frame(small_frank(), {body}, in, fit, off, nullptr, nullptr, nullptr);
  std::printf("    head without the pull: %.4f\n", still.params[bp.offset + 3 * head + 2]);
  TC_CHECK(std::abs(still.params[bp.offset + 3 * head + 2] - want[2]) > 0.02);
  // Without the frame before, no pull.
  in.before_previous.reset();
  const tc::FrameResult plain = tc::track_frame(small_frank(), {body}, in, fit, track, nullptr, nullptr, nullptr);
  TC_CHECK(plain.term_costs.count("acceleration_body_pose") == 0);
}

TC_TEST(each_view_weighs_alike_however_many_targets_it_has) {
  // The flow term's cost at the start is the same for a view with 3x the targets at the same offsets.
  const Eigen::VectorXd x = person(5);
  Eigen::VectorXd moved = x;
  moved.segment<3>(small_frank()->block("translation").offset) += Vec3(0.02, 0.0, 0.0);
  const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(*small_frank(), x);
  tc::TrackOptions track;
  track.flow_loss = tc::RobustLoss::kNone;
  tc::FrankFitOptions fit;
  fit.all_iterations = 0;  // the costs at the start
  fit.warm_loss_widen_to_median = 0.0;
  auto start_cost = [&](int stride) {
    tc::TrackInput in;
    in.previous = x;
    in.flow = flow_at(moved, {camera_at(0.0, 3.0)}, stride);
    return tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, nullptr).term_costs.at("flow");
  };
  const double sparse = start_cost(9), dense = start_cost(3);
  std::printf("    flow cost with every 9th vertex %.4f, every 3rd %.4f\n", sparse, dense);
  TC_CHECK(std::abs(sparse - dense) < 0.1 * dense);
}

TC_TEST(bad_input_is_refused_by_name) {
  const Eigen::VectorXd x = person(2);
  const std::vector<tc::FrankKeypointSet> sets = tc_test::all_keypoints_at(*small_frank(), x);
  tc::TrackInput in;
  in.previous = x;
  tc::TrackOptions track;
  tc::FrankFitOptions fit;
  in.flow.cameras = {camera_at(0.0, 3.0)};
  in.flow.pairs = {{small_frank()->num_unified() + 5, 0, Eigen::Vector2d(1, 2), 1.0}};
  TC_CHECK_THROWS(tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, nullptr), std::invalid_argument,
                  "flow.pairs");
  in.flow.pairs = {{3, 1, Eigen::Vector2d(1, 2), 1.0}};
  TC_CHECK_THROWS(tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, nullptr), std::invalid_argument,
                  "camera");
  in.flow.pairs.clear();
  in.before_previous = Eigen::VectorXd::Zero(3);
  TC_CHECK_THROWS(tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, nullptr), std::invalid_argument,
                  "before_previous");
  in.before_previous.reset();
  in.seconds_since_previous = 0.0;
  TC_CHECK_THROWS(tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, nullptr), std::invalid_argument,
                  "seconds_since_previous");
  in.seconds_since_previous = 1.0 / 30.0;
  track.optical_flow.method = "farneback";
  TC_CHECK_THROWS(tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, nullptr), std::invalid_argument,
                  "OpticalFlowOptions.method");
  track = tc::TrackOptions();
  track.flow_sigma_px = 0.0;
  TC_CHECK_THROWS(tc::track_frame(small_frank(), sets, in, fit, track, nullptr, nullptr, nullptr), std::invalid_argument,
                  "TrackOptions.flow_sigma_px");
}

TC_TEST(refinement_smooths_a_noisy_track_towards_the_truth) {
  // A smooth 16-frame swing of the arms and the spine at 30 fps, seen by noisy body keypoints:
  // the frames tracked one by one, then refined together. The refined skin's acceleration error
  // against the truth falls, and its position error does not grow.
  const tc::FrankModel& m = *small_frank();
  const tc::ParameterBlock& bp = m.block("body_pose");
  const int frames = 16;
  const double dt = 1.0 / 30.0;
  std::vector<Eigen::VectorXd> truth;
  for (int t = 0; t < frames; ++t) {
    Eigen::VectorXd x = person(44);
    const double s = std::sin(M_PI * t / frames);  // half a swing over the window: 1 Hz
    for (const char* j : {"upperarm_l", "upperarm_r", "spine_02"}) x.segment<3>(bp.offset + 3 * tc_test::body_joint(m, j)) += Vec3(0.3 * s, 0.1 * s, 0.0);
    x.segment<3>(m.block("translation").offset) += Vec3(0.01 * t, 0.0, 0.0);
    truth.push_back(x);
  }
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::vector<std::vector<tc::FrankKeypointSet>> sets;
  for (const Eigen::VectorXd& x : truth) {
    tc::FrankKeypointSet body = tc_test::keypoints_at(m, tc_test::kBodyKeypoints, x);
    for (Eigen::Index k = 0; k < body.targets.size(); ++k) body.targets.data()[k] += noise(rng);
    sets.push_back({body});
  }
  tc::FrankFitOptions fit;
  tc::TrackOptions track;
  std::vector<Eigen::VectorXd> tracked = {tc::fit_frank(small_frank(), sets[0], truth[0], [] { tc::FrankFitOptions o; o.warm_start = true; return o; }()).params};
  for (int t = 1; t < frames; ++t) {
    tc::TrackInput in;
    in.previous = tracked.back();
    if (t > 1) in.before_previous = tracked[t - 2];
    in.seconds_since_previous = in.seconds_before_previous = dt;
    tracked.push_back(tc::track_frame(small_frank(), sets[t], in, fit, track, nullptr, nullptr, nullptr).params);
  }
  std::vector<tc::RefineFrame> window;
  for (int t = 0; t < frames; ++t) window.push_back({sets[t], {}, tracked[t]});
  tc::RefineReport report;
  tc::FrankFitOptions verbose = fit;
  verbose.log_progress = std::getenv("TC_REFINE_LOG") != nullptr;
  const std::vector<Eigen::VectorXd> refined = tc::refine_window(small_frank(), window, tracked.back(), dt, verbose, track, &report);
  auto skins = [&](const std::vector<Eigen::VectorXd>& xs) {
    std::vector<tc::RowMatrixX3d> out;
    for (const Eigen::VectorXd& x : xs) out.push_back(tc_test::skin_at(m, x));
    return out;
  };
  const auto st = skins(truth), sk = skins(tracked), sr = skins(refined);
  auto accel_error = [&](const std::vector<tc::RowMatrixX3d>& s) {
    double sum = 0.0;
    for (int t = 1; t + 1 < frames; ++t) sum += ((s[t + 1] - 2 * s[t] + s[t - 1]) - (st[t + 1] - 2 * st[t] + st[t - 1])).rowwise().norm().mean();
    return 1e3 * sum / (frames - 2);
  };
  auto position_error = [&](const std::vector<tc::RowMatrixX3d>& s) {
    double sum = 0.0;
    for (int t = 0; t < frames; ++t) sum += (s[t] - st[t]).rowwise().norm().mean();
    return 1e3 * sum / frames;
  };
  std::printf("    acceleration error: tracked %.2f, refined %.2f mm/frame^2; position error %.2f -> %.2f mm; "
              "%d iterations, %.2f s, %s\n", accel_error(sk), accel_error(sr), position_error(sk), position_error(sr),
              report.iterations, report.seconds, report.termination.c_str());
  TC_CHECK(accel_error(sr) < 0.6 * accel_error(sk));
  TC_CHECK(position_error(sr) < 1.05 * position_error(sk));
  TC_CHECK(report.iterations > 0 && report.final_cost < report.initial_cost);
  TC_CHECK_THROWS(tc::refine_window(small_frank(), {window[0], window[1]}, tracked.back(), dt, fit, track, nullptr),
                  std::invalid_argument, "at least 3");
}
