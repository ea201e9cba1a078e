// Exact nearest-neighbour search over a point cloud: a FLANN single kd-tree
// (float coordinates: half the memory of doubles, and mm-level ICP needs no
// more), built once per frame and queried by every correspondence search.
#pragma once

#include <memory>
#include <vector>

#include "pointcloud/point_cloud.h"

namespace flann {
template <class T> struct L2_Simple;
template <class Distance> class Index;
}  // namespace flann

namespace tc {

class KdTree {
 public:
  /// Throws std::invalid_argument for an empty or non-finite cloud.
  explicit KdTree(const RowMatrixX3d& points, int leaf_size = 12);
  ~KdTree();
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  int size() const { return size_; }
  /// The k nearest points of each of the n queries (n x 3 row-major):
  /// indices and squared distances, n x k row-major, nearest first.
  /// Fewer than k points in the cloud: missing entries are -1 / +inf.
  void knn(const double* queries, int n, int k, std::vector<int>* indices,
           std::vector<double>* squared_distances, int threads = 1) const;

 private:
  int size_ = 0;
  std::vector<float> data_;
  std::unique_ptr<flann::Index<flann::L2_Simple<float>>> index_;
};

}  // namespace tc
