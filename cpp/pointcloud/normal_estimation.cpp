#include "pointcloud/normal_estimation.h"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <stdexcept>

namespace tc {

CloudNormals::CloudNormals(const PointCloud& cloud, const KdTree& tree, const NormalOptions& options)
    : cloud_(cloud), tree_(tree), options_(options) {
  if (options.neighbours < 3) throw std::invalid_argument("normals: neighbours must be >= 3");
  done_.assign(cloud.size(), 0);
  boundary_.assign(cloud.size(), 0);
  normals_.resize(cloud.size(), 3);
}

Eigen::Vector3d CloudNormals::normal(int i) {
  if (cloud_.has_normals()) return cloud_.normals.row(i).transpose().normalized();
  if (!done_[i]) compute(i);
  return normals_.row(i).transpose();
}

bool CloudNormals::on_boundary(int i) {
  if (!done_[i]) compute(i);
  return boundary_[i] != 0;
}

void CloudNormals::prepare(const std::vector<int>& ids, int threads) {
  if (cloud_.has_normals()) return;
  std::vector<int> todo;
  for (int i : ids) {
    if (i >= 0 && i < cloud_.size() && !done_[i]) {
      done_[i] = 2;  // queued: a repeated id is searched once
      todo.push_back(i);
    }
  }
  if (todo.empty()) return;
  const int k = options_.neighbours + 1;  // the point itself comes back first
  RowMatrixX3d queries(todo.size(), 3);
  for (std::size_t q = 0; q < todo.size(); ++q) queries.row(q) = cloud_.points.row(todo[q]);
  std::vector<int> idx;
  std::vector<double> d2;
  tree_.knn(queries.data(), static_cast<int>(todo.size()), k, &idx, &d2, threads);
  for (std::size_t q = 0; q < todo.size(); ++q) compute_from(todo[q], idx.data() + q * k, d2.data() + q * k, k);
}

void CloudNormals::compute(int i) {
  const int k = options_.neighbours + 1;  // the point itself comes back first
  std::vector<int> idx;
  std::vector<double> d2;
  const Eigen::Vector3d p = cloud_.points.row(i).transpose();
  tree_.knn(p.data(), 1, k, &idx, &d2);
  compute_from(i, idx.data(), d2.data(), k);
}

void CloudNormals::compute_from(int i, const int* idx, const double* d2, int k) {
  const Eigen::Vector3d p = cloud_.points.row(i).transpose();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int m = 0;
  double spread = 0.0;
  for (int j = 0; j < k; ++j) {
    if (idx[j] < 0) continue;
    mean += cloud_.points.row(idx[j]).transpose();
    if (idx[j] != i) spread += std::sqrt(d2[j]);
    ++m;
  }
  done_[i] = 1;
  ++computed_;
  if (m < 4) {  // too few points to say: a lone point, treated as a boundary
    Eigen::Vector3d v = Eigen::Vector3d::UnitZ();
    if (const Eigen::Vector3d* c = cloud_.centre_of(i)) v = (*c - p).normalized();
    normals_.row(i) = v.transpose();
    boundary_[i] = 1;
    return;
  }
  mean /= m;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int j = 0; j < k; ++j) {
    if (idx[j] < 0) continue;
    const Eigen::Vector3d d = cloud_.points.row(idx[j]).transpose() - mean;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(cov);
  Eigen::Vector3d n = eig.eigenvectors().col(0);  // smallest eigenvalue first
  if (const Eigen::Vector3d* c = cloud_.centre_of(i)) {
    if (n.dot(*c - p) < 0) n = -n;
  }
  normals_.row(i) = n.transpose();
  const Eigen::Vector3d off = mean - p;
  const double in_plane = (off - off.dot(n) * n).norm();
  boundary_[i] = in_plane > options_.boundary_ratio * spread / (m - 1) ? 1 : 0;
}

}  // namespace tc
