// What a cloud goes through before ICP: a unit check against the keypoints'
// extent, a crop to the keypoints' box grown by a margin (clutter further
// away cannot be the person) and an even subsample of very large clouds.
// A cloud that cannot be used comes back empty with the reason, and the
// keypoint fit stands: bad clouds never stop a fit.
#pragma once

#include <string>
#include <vector>

#include "pointcloud/point_cloud.h"

namespace tc {

struct CloudPreparation {
  double crop_margin_m = 0.3;
  int max_points = 300000;
  /// Drop a floor (or wall): the largest plane of the cropped cloud (RANSAC)
  /// when it holds >= 5% of the points and no keypoint lies behind it; points
  /// within `plane_distance_m` of it go.
  bool remove_plane = true;
  double plane_distance_m = 0.02;
};

struct PreparedCloud {
  PointCloud cloud;                   // empty when ICP should be skipped
  std::vector<std::string> warnings;  // what was dropped, subsampled or why it was skipped
  int points_in = 0, points_near = 0, plane_points = 0;
};

/// `keypoints`: the frame's usable keypoints (rows, metres).
PreparedCloud prepare_cloud(const PointCloud& cloud, const RowMatrixX3d& keypoints, const CloudPreparation& options);

}  // namespace tc
