#include "pointcloud/kd_tree.h"

#include <flann/flann.hpp>

#include <limits>
#include <stdexcept>

namespace tc {

KdTree::KdTree(const RowMatrixX3d& points, int leaf_size) : size_(static_cast<int>(points.rows())) {
  if (size_ == 0) throw std::invalid_argument("cloud: no points");
  if (!points.allFinite()) throw std::invalid_argument("cloud: non-finite coordinates");
  data_.resize(3 * static_cast<std::size_t>(size_));
  for (int i = 0; i < size_; ++i) {
    for (int c = 0; c < 3; ++c) data_[3 * static_cast<std::size_t>(i) + c] = static_cast<float>(points(i, c));
  }
  flann::Matrix<float> m(data_.data(), static_cast<std::size_t>(size_), 3);
  index_ = std::make_unique<flann::Index<flann::L2_Simple<float>>>(m, flann::KDTreeSingleIndexParams(leaf_size));
  index_->buildIndex();
}

KdTree::~KdTree() = default;

void KdTree::knn(const double* queries, int n, int k, std::vector<int>* indices,
                 std::vector<double>* squared_distances, int threads) const {
  if (k < 1) throw std::invalid_argument("knn: k must be >= 1");
  indices->assign(static_cast<std::size_t>(n) * k, -1);
  squared_distances->assign(static_cast<std::size_t>(n) * k, std::numeric_limits<double>::infinity());
  if (n == 0) return;
  const int kk = std::min(k, size_);
  std::vector<float> q(3 * static_cast<std::size_t>(n));
  for (std::size_t i = 0; i < q.size(); ++i) q[i] = static_cast<float>(queries[i]);
  std::vector<int> idx(static_cast<std::size_t>(n) * kk);
  std::vector<float> d2(static_cast<std::size_t>(n) * kk);
  flann::Matrix<float> qm(q.data(), static_cast<std::size_t>(n), 3);
  flann::Matrix<int> im(idx.data(), static_cast<std::size_t>(n), kk);
  flann::Matrix<float> dm(d2.data(), static_cast<std::size_t>(n), kk);
  flann::SearchParams params;
  params.eps = 0.0f;      // exact
  params.sorted = true;
  params.cores = threads;
  index_->knnSearch(qm, im, dm, static_cast<std::size_t>(kk), params);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < kk; ++j) {
      (*indices)[static_cast<std::size_t>(i) * k + j] = idx[static_cast<std::size_t>(i) * kk + j];
      (*squared_distances)[static_cast<std::size_t>(i) * k + j] = d2[static_cast<std::size_t>(i) * kk + j];
    }
  }
}

}  // namespace tc
