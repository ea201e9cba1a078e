// ICP after the keypoint fit (fit_frank_icp) on the small Frank of small_frank.h, against clouds
// sampled from its own surface at known parameters: the girth the keypoints cannot see is
// pulled towards the cloud's (with the cloud's normals or estimated ones), the hands stay as the
// keypoints put them, pairs whose normals disagree or whose cloud point is on a boundary are
// rejected, an unusable cloud leaves the keypoint fit with a reason, and bad options are named.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "small_frank.h"
#include "solver/icp_fit.h"
#include "test_harness.h"

namespace {

using tc_test::small_frank;
using Vec3 = Eigen::Vector3d;

constexpr double kGirth = 1.5;  // the person's girth component: 37% wider tubes

Eigen::VectorXd person() {
  const tc::FrankModel& m = *small_frank();
  Eigen::VectorXd x = tc_test::plausible_params(m, 51, 0.3, Vec3(0.05, -0.1, 0.7), Vec3(0.1, 0.2, 0.0));
  x[m.block("body_identity").offset + 1] = kGirth;
  return x;
}

Eigen::VectorXd zeros() { return Eigen::VectorXd::Zero(small_frank()->num_params()); }

/// Points on the skin's triangles at `params` (four per triangle) with the triangles' normals.
tc::PointCloud surface_cloud(const Eigen::VectorXd& params) {
  const tc::FrankModel& m = *small_frank();
  const tc::RowMatrixX3d v = tc_test::skin_at(m, params);
  std::vector<Vec3> points, normals;
  const double bary[4][3] = {{1.0 / 3, 1.0 / 3, 1.0 / 3}, {2.0 / 3, 1.0 / 6, 1.0 / 6}, {1.0 / 6, 2.0 / 3, 1.0 / 6},
                             {1.0 / 6, 1.0 / 6, 2.0 / 3}};
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    if (m.faces.row(f).maxCoeff() >= v.rows()) continue;  // not skin (an eye)
    const Vec3 a = v.row(m.faces(f, 0)), b = v.row(m.faces(f, 1)), c = v.row(m.faces(f, 2));
    const Vec3 n = (b - a).cross(c - a).normalized();
    for (const auto& w : bary) {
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

/// The cloud's points for which `keep(point, normal)` holds.
tc::PointCloud subset(const tc::PointCloud& cloud, const std::function<bool(const Vec3&, const Vec3&)>& keep) {
  std::vector<int> ids;
  for (int i = 0; i < cloud.size(); ++i) {
    if (keep(cloud.points.row(i).transpose(), cloud.normals.row(i).transpose())) ids.push_back(i);
  }
  tc::PointCloud out;
  out.points.resize(static_cast<Eigen::Index>(ids.size()), 3);
  out.normals.resize(static_cast<Eigen::Index>(ids.size()), 3);
  for (std::size_t k = 0; k < ids.size(); ++k) {
    out.points.row(static_cast<Eigen::Index>(k)) = cloud.points.row(ids[k]);
    out.normals.row(static_cast<Eigen::Index>(k)) = cloud.normals.row(ids[k]);
  }
  return out;
}

tc::IcpOptions icp_options() { return tc::IcpOptions(); }

/// Mean distance (m) of the skin vertices mostly of the body or the face from where they are at
/// `truth` (the hands are the keypoints' to place).
double surface_error(const Eigen::VectorXd& params, const Eigen::VectorXd& truth) {
  const tc::FrankModel& m = *small_frank();
  const tc::RowMatrixX3d a = tc_test::skin_at(m, params), b = tc_test::skin_at(m, truth);
  double sum = 0.0;
  int n = 0;
  for (int u = 0; u < a.rows(); ++u) {
    int part = 0;
    double best = -1.0;
    for (int k = m.blend_indptr[u]; k < m.blend_indptr[u + 1]; ++k) {
      if (m.blend_weights[k] <= best) continue;
      best = m.blend_weights[k];
      part = 0;
      while (part + 1 < tc::FrankModel::kNumParts && m.blend_sources[k] >= m.source_offset(part + 1)) ++part;
    }
    if (part >= 2) continue;
    sum += (a.row(u) - b.row(u)).norm();
    ++n;
  }
  return sum / n;
}

double girth(const Eigen::VectorXd& x) { return x[small_frank()->block("body_identity").offset + 1]; }

Eigen::VectorXd block_of(const Eigen::VectorXd& x, const std::string& name) {
  const tc::ParameterBlock& b = small_frank()->block(name);
  return x.segment(b.offset, b.size);
}

struct Fits {
  std::vector<tc::FrankKeypointSet> sets;
  Eigen::VectorXd truth;
  tc::FrameResult keypoints_only;
};

const Fits& fits() {
  static const Fits f = [] {
    Fits out;
    out.truth = person();
    out.sets = tc_test::all_keypoints_at(*small_frank(), out.truth);
    out.keypoints_only = tc::fit_frank(small_frank(), out.sets, zeros(), tc::FrankFitOptions());
    return out;
  }();
  return f;
}

tc::FrameResult icp(const tc::PointCloud& cloud, const tc::IcpOptions& icp, tc::IcpReport* report) {
  tc::FrankFitOptions options;
  options.icp = icp;
  return tc::fit_frank_icp(small_frank(), fits().sets, zeros(), options, cloud, report);
}

void print(const char* what, const tc::FrameResult& r, const tc::IcpReport& rep) {
  std::printf("    %s: surface %.1f mm off (keypoints only %.1f mm), girth %.2f (keypoints only %.2f, true %.2f)\n", what,
              1e3 * surface_error(r.params, fits().truth), 1e3 * surface_error(fits().keypoints_only.params, fits().truth),
              girth(r.params), girth(fits().keypoints_only.params), kGirth);
  for (const tc::IcpSearchReport& s : rep.searches) {
    std::printf("      search at %.3f m: %d candidates, %d pairs (%d reverse), %.2f mm mean, %d iterations\n", s.threshold_m,
                s.candidates, s.pairs, s.reverse_pairs, 1e3 * s.mean_distance_m, s.iterations);
  }
}

void check_pulled_closer(const tc::FrameResult& r, const tc::IcpReport& rep) {
  TC_CHECK(rep.applied);
  TC_CHECK(rep.skipped_reason.empty());
  TC_REQUIRE(!rep.searches.empty());
  TC_CHECK(rep.searches.front().pairs > 100);
  const double before = surface_error(fits().keypoints_only.params, fits().truth);
  TC_CHECK(before > 0.01);  // the keypoints cannot see the girth
  TC_CHECK_LE(surface_error(r.params, fits().truth), 0.5 * before);
  TC_CHECK_LE(std::abs(girth(r.params) - kGirth), 0.5 * std::abs(girth(fits().keypoints_only.params) - kGirth));
  bool icp_stage = false;
  for (const tc::StageReport& st : r.stages) icp_stage |= st.name == "icp0";
  TC_CHECK(icp_stage);
}

TC_TEST(icp_pulls_the_surface_onto_the_cloud) {
  tc::IcpReport rep;
  const tc::FrameResult r = icp(surface_cloud(fits().truth), icp_options(), &rep);
  print("cloud normals", r, rep);
  check_pulled_closer(r, rep);
  // The keypoints still hold, and the hands are theirs.
  const tc::FrankFitOptions o;
  for (const auto& [name, d] : r.keypoint_distances) TC_CHECK_LE(d.maxCoeff(), 2.0 * o.body_sigma_m);
  for (const char* b : {"left_hand_pose", "right_hand_pose", "hand_identity"}) {
    TC_CHECK(block_of(r.params, b) == block_of(fits().keypoints_only.params, b));
  }
}

TC_TEST(icp_estimates_normals_facing_the_sensors) {
  // No normals: four sensors around the person, each point seen by the one it faces most.
  const tc::PointCloud full = surface_cloud(fits().truth);
  tc::PointCloud cloud;
  cloud.points = full.points;
  const Vec3 centre = full.points.colwise().mean().transpose();
  for (int s = 0; s < 4; ++s) {
    const double a = M_PI / 2 * s + 0.3;
    cloud.sensor_centres.push_back(centre + Vec3(3.0 * std::cos(a), 3.0 * std::sin(a), 0.5));
  }
  for (int i = 0; i < full.size(); ++i) {
    int best = 0;
    double facing = -2.0;
    for (int s = 0; s < 4; ++s) {
      const double f = full.normals.row(i).dot((cloud.sensor_centres[s] - full.points.row(i).transpose()).normalized());
      if (f > facing) {
        facing = f;
        best = s;
      }
    }
    cloud.sensor_of_point.push_back(best);
  }
  tc::IcpReport rep;
  const tc::FrameResult r = icp(cloud, icp_options(), &rep);
  print("estimated normals", r, rep);
  check_pulled_closer(r, rep);
  TC_CHECK(rep.normals_computed > 0);
}

TC_TEST(body_only_icp_frees_only_the_body) {
  tc::IcpOptions o = icp_options();
  o.body_only = true;
  tc::IcpReport rep;
  const tc::FrameResult r = icp(surface_cloud(fits().truth), o, &rep);
  TC_CHECK(rep.applied);
  for (const tc::ParameterBlock& b : small_frank()->blocks()) {
    const bool body = b.name == "translation" || b.name == "body_pose" || b.name == "body_identity";
    TC_CHECK(body == (block_of(r.params, b.name) != block_of(fits().keypoints_only.params, b.name)));
  }
}

/// One correspondence search at the start distance.
tc::IcpSearchReport first_search(const tc::PointCloud& cloud, const tc::IcpOptions& options) {
  tc::IcpOptions o = options;
  o.searches = 1;
  o.end_distance_m = o.start_distance_m;
  tc::IcpReport rep;
  icp(cloud, o, &rep);
  if (rep.searches.size() != 1) throw std::logic_error("expected one search");
  return rep.searches[0];
}

int first_pairs(const tc::PointCloud& cloud, const tc::IcpOptions& options) { return first_search(cloud, options).pairs; }

TC_TEST(pairs_whose_normals_disagree_are_rejected) {
  const tc::PointCloud cloud = surface_cloud(fits().truth);
  tc::PointCloud flipped = cloud;
  flipped.normals = -flipped.normals;  // every cloud normal points into the body
  tc::IcpOptions any = icp_options();
  any.max_normal_angle_deg = 180.0;
  const int agree = first_pairs(cloud, icp_options()), disagree = first_pairs(flipped, icp_options()),
            unchecked = first_pairs(flipped, any);
  // The few left: vertices where two tubes overlap, near the other tube's inward-turned points.
  std::printf("    pairs: %d with the cloud's normals, %d with them flipped, %d flipped and any angle allowed\n", agree,
              disagree, unchecked);
  TC_CHECK(disagree < agree / 20);
  TC_CHECK(unchecked > agree * 9 / 10);
}

TC_TEST(pairs_on_the_cloud_boundary_are_rejected) {
  // Only the front halves of the tubes: their rims are the cloud's boundary.
  const Vec3 forward = Eigen::AngleAxisd(0.7, Vec3::UnitZ()) * Vec3(0, -1, 0);  // the person's root turns ~0.7 rad
  const tc::PointCloud front =
      subset(surface_cloud(fits().truth), [&](const Vec3&, const Vec3& n) { return n.dot(forward) > 0.2; });
  tc::IcpOptions keep_boundary = icp_options();
  keep_boundary.reject_boundary = false;
  const tc::IcpSearchReport kept = first_search(front, icp_options()), all = first_search(front, keep_boundary);
  // Both directions: model -> cloud, and cloud -> model.
  const int kept_forward = kept.pairs - kept.reverse_pairs, all_forward = all.pairs - all.reverse_pairs;
  std::printf("    front half cloud, pairs model -> cloud: %d with the boundary rejected, %d without; "
              "cloud -> model: %d, %d\n", kept_forward, all_forward, kept.reverse_pairs, all.reverse_pairs);
  TC_CHECK(kept_forward > 0 && kept.reverse_pairs > 0);
  TC_CHECK(kept_forward < all_forward);
  TC_CHECK(kept.reverse_pairs < all.reverse_pairs);
}

TC_TEST(unusable_clouds_leave_the_keypoint_fit_with_a_reason) {
  const tc::PointCloud good = surface_cloud(fits().truth);
  tc::PointCloud millimetres = good, elsewhere = good;
  millimetres.points *= 1000.0;
  elsewhere.points.rowwise() += Eigen::RowVector3d(20.0, 0.0, 0.0);
  const std::vector<std::pair<tc::PointCloud, std::string>> cases = {
      {tc::PointCloud(), "no usable points"}, {millimetres, "millimetres"}, {elsewhere, "within"}};
  for (const auto& [cloud, reason] : cases) {
    tc::IcpReport rep;
    const tc::FrameResult r = icp(cloud, icp_options(), &rep);
    std::printf("    %s\n", rep.skipped_reason.c_str());
    TC_CHECK(!rep.applied);
    TC_CHECK(rep.skipped_reason.find(reason) != std::string::npos);
    TC_CHECK(rep.searches.empty());
    TC_CHECK(r.params == fits().keypoints_only.params);
    TC_CHECK(r.stages.size() == fits().keypoints_only.stages.size());
  }
}

TC_TEST(bad_icp_options_and_clouds_are_refused_by_name) {
  const tc::PointCloud cloud = surface_cloud(fits().truth);
  auto refused = [&](const std::function<void(tc::IcpOptions&)>& edit, const std::string& name) {
    tc::IcpOptions o = icp_options();
    edit(o);
    TC_CHECK_THROWS(icp(cloud, o, nullptr), std::invalid_argument, name);
  };
  refused([](tc::IcpOptions& o) { o.searches = 0; }, "IcpOptions.searches");
  refused([](tc::IcpOptions& o) { o.lm_iterations = 0; }, "IcpOptions.lm_iterations");
  refused([](tc::IcpOptions& o) { o.end_distance_m = 0.5; }, "end_distance_m");
  refused([](tc::IcpOptions& o) { o.max_normal_angle_deg = 0.0; }, "IcpOptions.max_normal_angle_deg");
  refused([](tc::IcpOptions& o) { o.max_model_points = 0; }, "IcpOptions.max_model_points");
  refused([](tc::IcpOptions& o) { o.reverse_voxel_m = 0.0; }, "IcpOptions.reverse_voxel_m");
  refused([](tc::IcpOptions& o) { o.sigma_m = 0.0; }, "IcpOptions.sigma_m");
  refused([](tc::IcpOptions& o) { o.part_weights[1] = -1.0; }, "IcpOptions.part_weights");
  tc::PointCloud broken = cloud;
  broken.points(3, 1) = std::nan("");
  TC_CHECK_THROWS(icp(broken, icp_options(), nullptr), std::invalid_argument, "cloud.points");
}

}  // namespace
