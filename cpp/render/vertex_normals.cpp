#include "render/vertex_normals.h"

#include <Eigen/Geometry>

namespace tc {

RowMatrixX3d vertex_normals(const Eigen::Ref<const RowMatrixX3d>& vertices, const Eigen::Ref<const RowMatrixX3i>& faces) {
  RowMatrixX3d normals = RowMatrixX3d::Zero(vertices.rows(), 3);
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector3d a = vertices.row(faces(f, 0)), b = vertices.row(faces(f, 1)), c = vertices.row(faces(f, 2));
    const Eigen::RowVector3d n = (b - a).cross(c - a).transpose();  // length = twice the area
    for (int k = 0; k < 3; ++k) normals.row(faces(f, k)) += n;
  }
  for (Eigen::Index i = 0; i < normals.rows(); ++i) {
    const double length = normals.row(i).norm();
    if (length > 0) normals.row(i) /= length;
  }
  return normals;
}

}  // namespace tc
