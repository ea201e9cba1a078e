// A point cloud as the ICP sees it: points (metres) with optional normals and
// the sensor centres they were seen from (to orient estimated normals and to
// pick the model vertices that can see data).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace tc {

using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct PointCloud {
  RowMatrixX3d points;                          // (N, 3)
  RowMatrixX3d normals;                         // (N, 3) unit, or 0 rows: estimate them
  std::vector<Eigen::Vector3d> sensor_centres;  // may be empty (unknown)
  std::vector<std::int32_t> sensor_of_point;    // (N,) index into sensor_centres, or empty

  int size() const { return static_cast<int>(points.rows()); }
  bool has_normals() const { return normals.rows() == points.rows() && points.rows() > 0; }
  /// The centre point i was seen from, or nullptr when unknown.
  const Eigen::Vector3d* centre_of(int i) const;
  /// Throws std::invalid_argument naming the field: non-finite points or
  /// normals, sizes that disagree, sensor indices out of range.
  void check() const;
};

}  // namespace tc
