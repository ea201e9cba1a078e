#include "pointcloud/cloud_preparation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include <Eigen/Geometry>
#include <stdexcept>

namespace tc {
namespace {

std::string fmt(const char* f, double a, double b = 0.0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b);
  return buf;
}

/// The q-quantile of column c over every step-th point.
double quantile(const RowMatrixX3d& p, int c, double q, int step) {
  std::vector<double> v;
  for (int i = 0; i < p.rows(); i += step) v.push_back(p(i, c));
  const std::size_t k = static_cast<std::size_t>(q * (v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

/// Points (of `ids`) of the largest plane, if it is a floor or wall: >= 5% of
/// the points, and every keypoint on one side of it (not through the person).
std::vector<int> largest_plane(const RowMatrixX3d& p, const std::vector<int>& ids, const RowMatrixX3d& keypoints,
                               double tol) {
  if (ids.size() < 200) return {};
  std::mt19937 rng(12345);  // deterministic
  std::uniform_int_distribution<std::size_t> pick(0, ids.size() - 1);
  const std::size_t probe_step = std::max<std::size_t>(1, ids.size() / 20000);
  Eigen::Vector3d best_n = Eigen::Vector3d::Zero();
  double best_d = 0.0;
  std::size_t best_count = 0;
  for (int it = 0; it < 150; ++it) {
    const Eigen::Vector3d a = p.row(ids[pick(rng)]).transpose(), b = p.row(ids[pick(rng)]).transpose(),
                          c = p.row(ids[pick(rng)]).transpose();
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    n.normalize();
    const double d = -n.dot(a);
    std::size_t count = 0;
    for (std::size_t k = 0; k < ids.size(); k += probe_step) count += std::abs(n.dot(p.row(ids[k]).transpose()) + d) < tol;
    if (count > best_count) {
      best_count = count;
      best_n = n;
      best_d = d;
    }
  }
  if (best_count * probe_step < ids.size() / 20) return {};
  double lo = 1e9, hi = -1e9;
  for (int k = 0; k < keypoints.rows(); ++k) {
    const double s = best_n.dot(keypoints.row(k).transpose()) + best_d;
    lo = std::min(lo, s);
    hi = std::max(hi, s);
  }
  if (lo < -0.03 && hi > 0.03) return {};  // keypoints on both sides: the plane cuts the person
  std::vector<int> out;
  for (int i : ids) {
    if (std::abs(best_n.dot(p.row(i).transpose()) + best_d) < tol) out.push_back(i);
  }
  return out;
}

}  // namespace

PreparedCloud prepare_cloud(const PointCloud& cloud, const RowMatrixX3d& keypoints, const CloudPreparation& o) {
  if (!(o.crop_margin_m >= 0)) throw std::invalid_argument("icp.crop_margin_m: must be >= 0");
  if (o.max_points < 1) throw std::invalid_argument("icp.max_cloud_points: must be >= 1");
  PreparedCloud out;
  out.points_in = cloud.size();
  if (cloud.size() == 0) {
    out.warnings.push_back("cloud: no usable points; the keypoint fit stands without ICP");
    return out;
  }
  if (keypoints.rows() == 0) throw std::invalid_argument("keypoints: none to place the cloud against");
  const Eigen::RowVector3d lo = keypoints.colwise().minCoeff(), hi = keypoints.colwise().maxCoeff();
  const double body = (hi - lo).norm();
  const int step = std::max(1, cloud.size() / 20000);  // 20k samples place a 2 % quantile well enough for a unit check
  double spread2 = 0.0;
  for (int c = 0; c < 3; ++c) {
    const double d = quantile(cloud.points, c, 0.98, step) - quantile(cloud.points, c, 0.02, step);
    spread2 += d * d;
  }
  const double spread = std::sqrt(spread2);
  if (spread > 100 * std::max(body, 0.3)) {
    out.warnings.push_back(fmt("cloud: spread over %.0f units while the keypoints span %.2f m: the cloud looks like "
                               "millimetres or centimetres (convert it to metres); ICP skipped", spread, body));
    return out;
  }
  std::vector<int> keep;
  for (int i = 0; i < cloud.size(); ++i) {
    bool in = true;
    for (int c = 0; c < 3 && in; ++c) {
      in = cloud.points(i, c) >= lo[c] - o.crop_margin_m && cloud.points(i, c) <= hi[c] + o.crop_margin_m;
    }
    if (in) keep.push_back(i);
  }
  out.points_near = static_cast<int>(keep.size());
  if (keep.size() < 100) {
    out.warnings.push_back(fmt("cloud: only %.0f points within %.2f m of the keypoints' box (the cloud is elsewhere, "
                               "or in other units); ICP skipped", static_cast<double>(keep.size()), o.crop_margin_m));
    return out;
  }
  if (o.remove_plane) {
    const std::vector<int> plane = largest_plane(cloud.points, keep, keypoints, o.plane_distance_m);
    if (!plane.empty()) {
      std::vector<char> drop(cloud.size(), 0);
      for (int i : plane) drop[i] = 1;
      std::vector<int> rest;
      for (int i : keep) {
        if (!drop[i]) rest.push_back(i);
      }
      out.plane_points = static_cast<int>(keep.size() - rest.size());
      keep.swap(rest);
    }
  }
  if (static_cast<int>(keep.size()) > o.max_points) {
    std::vector<int> sub(o.max_points);
    const double stride = static_cast<double>(keep.size()) / o.max_points;
    for (int k = 0; k < o.max_points; ++k) sub[k] = keep[static_cast<std::size_t>(k * stride)];
    out.warnings.push_back(fmt("cloud: %.0f points near the person subsampled evenly to %.0f (icp.max_cloud_points)",
                               static_cast<double>(keep.size()), static_cast<double>(o.max_points)));
    keep.swap(sub);
  }
  PointCloud& c = out.cloud;
  c.points.resize(keep.size(), 3);
  if (cloud.has_normals()) c.normals.resize(keep.size(), 3);
  c.sensor_centres = cloud.sensor_centres;
  if (!cloud.sensor_of_point.empty()) c.sensor_of_point.resize(keep.size());
  for (std::size_t k = 0; k < keep.size(); ++k) {
    c.points.row(k) = cloud.points.row(keep[k]);
    if (cloud.has_normals()) c.normals.row(k) = cloud.normals.row(keep[k]).normalized();
    if (!cloud.sensor_of_point.empty()) c.sensor_of_point[k] = cloud.sensor_of_point[keep[k]];
  }
  return out;
}

}  // namespace tc
