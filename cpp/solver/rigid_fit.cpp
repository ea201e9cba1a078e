#include "solver/rigid_fit.h"

#include <set>
#include <stdexcept>

#include <Eigen/Geometry>
#include <Eigen/LU>   // determinant
#include <Eigen/SVD>

#include "solver/fit_error.h"

namespace tc {
namespace {

Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& r) {
  const double angle = r.norm();
  if (angle == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
}

Eigen::Vector3d vector_from_rotation(const Eigen::Matrix3d& m) {
  const Eigen::AngleAxisd aa(m);
  return aa.angle() * aa.axis();
}

/// The seen keypoints of `keypoints` (empty: all seen), or every seen one when too few of those are.
std::vector<int> chosen_keypoints(const KeypointErrorFunction& term, const std::vector<int>& keypoints,
                                  int min_keypoints) {
  const std::vector<int>& used = term.used_keypoints();
  if (keypoints.empty()) return used;
  const std::set<int> usable(used.begin(), used.end());
  std::vector<int> chosen;
  for (int k : keypoints) {
    if (k < 0 || k >= term.num_keypoints()) {
      throw std::invalid_argument("rigid init: keypoint " + std::to_string(k) + " out of range");
    }
    if (usable.count(k)) chosen.push_back(k);
  }
  // Rougher, as the limbs are still at rest, but the stages that follow fix that.
  if (static_cast<int>(chosen.size()) < min_keypoints) chosen = used;
  return chosen;
}

}  // namespace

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

int rigid_align(const SkinnedPoints& model, const KeypointErrorFunction& term, const std::vector<int>& keypoints,
                const BlockRange& rotation, const std::string& translation_block, int min_keypoints,
                Eigen::VectorXd* params) {
  const auto rot = resolve_range(model, rotation);
  if (rot.second - rot.first != 3) throw std::invalid_argument("rigid init: rotation range must have 3 components");
  const ParameterBlock& rot_block = find_block(model, rotation.block);
  const ParameterBlock& t_block = find_block(model, translation_block);
  if (t_block.size != 3) throw std::invalid_argument("rigid init: translation block must have 3 components");
  const std::vector<int> chosen = chosen_keypoints(term, keypoints, min_keypoints);
  if (static_cast<int>(chosen.size()) < min_keypoints) {
    throw FitError("too few keypoints to place the body: " + std::to_string(chosen.size()) + " usable, need " +
                   std::to_string(min_keypoints));
  }

  auto model_kp = term.model_keypoints(params->data());
  std::vector<Eigen::Vector3d> source, target;
  std::vector<double> weights;
  for (int k : chosen) {
    source.push_back(model_kp.row(k).transpose());
    target.push_back(term.targets().row(k).transpose());
    weights.push_back(term.confidences()[k]);
  }
  const RigidFit fit = fit_rigid(source, target, weights);
  const Eigen::Matrix3d& r = fit.rotation;
  const Eigen::Vector3d& my = fit.target_centroid;
  double wsum = 0.0;
  for (double w : weights) wsum += w;

  // Compose onto the global rotation, then fix the centroid with the translation (rotating about
  // any centre and re-centring gives R x + d).
  double* theta = params->data() + rot_block.offset + rot.first;
  const Eigen::Vector3d updated = vector_from_rotation(r * rotation_from_vector(Eigen::Map<Eigen::Vector3d>(theta)));
  for (int c = 0; c < 3; ++c) theta[c] = updated[c];
  model_kp = term.model_keypoints(params->data());
  Eigen::Vector3d mx2 = Eigen::Vector3d::Zero();
  for (int k : chosen) mx2 += term.confidences()[k] * model_kp.row(k).transpose();
  mx2 /= wsum;
  for (int c = 0; c < 3; ++c) (*params)[t_block.offset + c] += my[c] - mx2[c];
  return static_cast<int>(chosen.size());
}

}  // namespace tc
