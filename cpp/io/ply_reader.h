// Reads the points of a PLY file (ascii, binary little or big endian) as a
// point cloud for ICP: x y z, nx ny nz when present, the sensor centres in
// "comment totalcapture sensor_centre X Y Z" lines and a per-point
// sensor_index (what python/totalcapture/io/ply_file.py writes). Other
// properties are skipped; faces after the vertices are ignored.
#pragma once

#include <stdexcept>
#include <string>

#include "pointcloud/point_cloud.h"

namespace tc {

/// Thrown with "<file>: <field>: <what>".
class PlyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

PointCloud read_ply_cloud(const std::string& path);

}  // namespace tc
