#include "solver/rigid_fit.h"

#include <Eigen/LU>   // determinant
#include <Eigen/SVD>

namespace tc {

RigidFit fit_rigid(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target,
                   const std::vector<double>& weights) {
  RigidFit fit;
  double wsum = 0.0;
  for (std::size_t i = 0; i < source.size(); ++i) {
    wsum += weights[i];
    fit.source_centroid += weights[i] * source[i];
    fit.target_centroid += weights[i] * target[i];
  }
  fit.source_centroid /= wsum;
  fit.target_centroid /= wsum;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < source.size(); ++i) {
    h += weights[i] * (source[i] - fit.source_centroid) * (target[i] - fit.target_centroid).transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0) d(2, 2) = -1.0;  // no reflection
  fit.rotation = svd.matrixV() * d * svd.matrixU().transpose();
  return fit;
}

}  // namespace tc
