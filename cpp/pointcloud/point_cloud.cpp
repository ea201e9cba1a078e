#include "pointcloud/point_cloud.h"

#include <stdexcept>
#include <string>

namespace tc {

const Eigen::Vector3d* PointCloud::centre_of(int i) const {
  if (sensor_centres.empty()) return nullptr;
  if (sensor_of_point.empty()) return &sensor_centres.front();
  return &sensor_centres[sensor_of_point[i]];
}

void PointCloud::check() const {
  if (!points.allFinite()) throw std::invalid_argument("cloud.points: non-finite coordinates");
  if (normals.rows() != 0 && normals.rows() != points.rows()) {
    throw std::invalid_argument("cloud.normals: " + std::to_string(normals.rows()) + " rows for " +
                                std::to_string(points.rows()) + " points");
  }
  if (normals.rows() != 0 && !normals.allFinite()) throw std::invalid_argument("cloud.normals: non-finite values");
  for (const Eigen::Vector3d& c : sensor_centres) {
    if (!c.allFinite()) throw std::invalid_argument("cloud.sensor_centres: non-finite centre");
  }
  if (!sensor_of_point.empty()) {
    if (static_cast<int>(sensor_of_point.size()) != size()) {
      throw std::invalid_argument("cloud.sensor_index: one entry per point expected");
    }
    for (std::int32_t s : sensor_of_point) {
      if (s < 0 || s >= static_cast<int>(sensor_centres.size())) {
        throw std::invalid_argument("cloud.sensor_index: index outside sensor_centres");
      }
    }
  }
}

}  // namespace tc
