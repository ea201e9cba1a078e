// Normals of a cloud from its k nearest neighbours (the smallest principal
// axis of each neighbourhood), turned towards the sensor that saw the point,
// and a flag for points on the cloud's boundary (depth edges, hole rims),
// whose nearest neighbour is a poor stand-in for the surface behind them.
// Computed on demand and cached: ICP only ever asks about the few thousand
// points that are some model vertex's nearest, not the whole cloud.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "pointcloud/kd_tree.h"
#include "pointcloud/point_cloud.h"

namespace tc {

struct NormalOptions {
  int neighbours = 12;
  /// A point is on the boundary when its neighbours' centroid, within the
  /// tangent plane, lies more than this fraction of the mean neighbour
  /// distance away from it (inside a surface the centroid is at the point).
  double boundary_ratio = 0.35;
};

class CloudNormals {
 public:
  /// `tree` must be built on cloud.points; both must outlive this object.
  /// Throws std::invalid_argument for neighbours < 3.
  CloudNormals(const PointCloud& cloud, const KdTree& tree, const NormalOptions& options);

  /// Unit normal of point i (towards its sensor when the centre is known,
  /// else of arbitrary sign; the cloud's own normals when it has them).
  Eigen::Vector3d normal(int i);
  bool on_boundary(int i);
  /// Computes the normals of `ids` not yet known in one batched neighbour search (the same
  /// neighbours, so the same normals, as one search per point); `threads` for the search.
  void prepare(const std::vector<int>& ids, int threads = 1);
  int computed() const { return computed_; }

 private:
  void compute(int i);
  // Normal and boundary flag of point i from its k nearest neighbours (indices, squared distances).
  void compute_from(int i, const int* idx, const double* d2, int k);
  const PointCloud& cloud_;
  const KdTree& tree_;
  NormalOptions options_;
  std::vector<char> done_;
  std::vector<char> boundary_;
  RowMatrixX3d normals_;
  int computed_ = 0;
};

}  // namespace tc
