// Point clouds: the FLANN kd-tree against brute force, normals and boundary
// flags on a known surface.
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "pointcloud/kd_tree.h"
#include "pointcloud/normal_estimation.h"
#include "test_harness.h"

namespace {

tc::RowMatrixX3d random_points(int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  tc::RowMatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), u(rng);
  return p;
}

}  // namespace

TC_TEST(kd_tree_matches_brute_force) {
  std::mt19937 rng(3);
  const tc::RowMatrixX3d cloud = random_points(5000, rng);
  const tc::RowMatrixX3d queries = random_points(200, rng);
  const tc::KdTree tree(cloud);
  std::vector<int> idx;
  std::vector<double> d2;
  tree.knn(queries.data(), 200, 4, &idx, &d2);
  int wrong = 0;
  for (int q = 0; q < 200; ++q) {
    std::vector<std::pair<double, int>> all;
    for (int i = 0; i < cloud.rows(); ++i) all.push_back({(cloud.row(i) - queries.row(q)).squaredNorm(), i});
    std::partial_sort(all.begin(), all.begin() + 4, all.end());
    for (int j = 0; j < 4; ++j) {
      wrong += idx[4 * q + j] != all[j].second;
      TC_CHECK_NEAR(d2[4 * q + j], all[j].first, 1e-6);  // float coordinates inside the tree
    }
  }
  TC_CHECK(wrong == 0);
  // More neighbours asked than there are points: the rest is marked missing.
  const tc::KdTree tiny(cloud.topRows(2));
  tiny.knn(queries.data(), 1, 3, &idx, &d2);
  TC_CHECK(idx[0] >= 0 && idx[1] >= 0 && idx[2] == -1 && std::isinf(d2[2]));
  TC_CHECK_THROWS(tc::KdTree(tc::RowMatrixX3d(0, 3)), std::invalid_argument, "no points");
}

TC_TEST(normals_face_the_sensor_and_boundaries_are_flagged) {
  // A 41 x 41 grid on a plane tilted 30 degrees about x, seen from above.
  tc::PointCloud cloud;
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitX()).toRotationMatrix();
  cloud.points.resize(41 * 41, 3);
  for (int i = 0; i < 41; ++i) {
    for (int j = 0; j < 41; ++j) {
      cloud.points.row(41 * i + j) = (tilt * Eigen::Vector3d(0.01 * (i - 20), 0.01 * (j - 20), 0.0)).transpose();
    }
  }
  cloud.sensor_centres.push_back(Eigen::Vector3d(0.0, 0.0, 2.0));
  const tc::KdTree tree(cloud.points);
  tc::CloudNormals normals(cloud, tree, tc::NormalOptions{});
  const Eigen::Vector3d expected = tilt * Eigen::Vector3d::UnitZ();
  const int centre = 41 * 20 + 20, corner = 0, edge = 41 * 20;
  for (int i : {centre, corner, edge, 41 * 10 + 30}) {
    TC_CHECK_NEAR(normals.normal(i).dot(expected), 1.0, 1e-9);  // towards the sensor above
  }
  TC_CHECK(!normals.on_boundary(centre));
  TC_CHECK(!normals.on_boundary(41 * 10 + 30));
  TC_CHECK(normals.on_boundary(corner));
  TC_CHECK(normals.on_boundary(edge));
  TC_CHECK(normals.computed() == 4);  // only what was asked for
  // Seen from below, the same plane's normals flip.
  cloud.sensor_centres[0] = Eigen::Vector3d(0.0, 0.0, -2.0);
  tc::CloudNormals below(cloud, tree, tc::NormalOptions{});
  TC_CHECK_NEAR(below.normal(centre).dot(expected), -1.0, 1e-9);
}

TC_TEST(batched_normals_equal_one_search_per_point) {
  // A noisy bumpy sheet: prepare() must give each point exactly the normal and boundary flag
  // that asking for it alone gives, compute a repeated id once, and skip ids outside the cloud.
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.002);
  tc::PointCloud cloud;
  cloud.points.resize(30 * 30, 3);
  for (int i = 0; i < 30; ++i) {
    for (int j = 0; j < 30; ++j) {
      const double x = 0.01 * i, y = 0.01 * j;
      cloud.points.row(30 * i + j) << x, y, 0.02 * std::sin(20 * x) * std::cos(15 * y) + noise(rng);
    }
  }
  cloud.sensor_centres.push_back(Eigen::Vector3d(0.1, 0.1, 1.5));
  const tc::KdTree tree(cloud.points);
  tc::CloudNormals batched(cloud, tree, tc::NormalOptions{});
  tc::CloudNormals single(cloud, tree, tc::NormalOptions{});
  std::vector<int> ids;
  for (int i = 0; i < cloud.size(); i += 7) ids.push_back(i);
  ids.push_back(ids.front());
  ids.push_back(-1);
  ids.push_back(cloud.size());
  batched.prepare(ids, 2);
  TC_CHECK(batched.computed() == static_cast<int>(ids.size()) - 3);
  for (std::size_t k = 0; k + 3 < ids.size(); ++k) {
    const int i = ids[k];
    TC_CHECK(batched.normal(i) == single.normal(i));
    TC_CHECK(batched.on_boundary(i) == single.on_boundary(i));
  }
  TC_CHECK(batched.computed() == static_cast<int>(ids.size()) - 3);  // nothing computed twice
}
