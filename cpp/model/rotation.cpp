#include "model/rotation.h"

#include <cmath>

namespace tc {
namespace {

// Below this squared angle the closed forms lose digits to cancellation
// ((theta - sin theta) / theta^3 loses ~6 eps / theta^2 relative), so the
// coefficients come from their Taylor series instead. Truncated after the
// theta^6 term the series error is below theta^8 / 9! ~ 3e-22 here.
constexpr double kSeriesThresholdSquared = 1e-4;  // theta < 1e-2

struct RodriguesCoefficients {
  double sin_over_theta;           // a = sin(t) / t
  double one_minus_cos_over_t2;    // b = (1 - cos t) / t^2
  double t_minus_sin_over_t3;      // c = (t - sin t) / t^3
};

RodriguesCoefficients rodrigues_coefficients(double theta_squared) {
  RodriguesCoefficients k;
  if (theta_squared < kSeriesThresholdSquared) {
    const double t2 = theta_squared;
    k.sin_over_theta = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0));
    k.one_minus_cos_over_t2 = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0));
    k.t_minus_sin_over_t3 = 1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0));
  } else {
    const double theta = std::sqrt(theta_squared);
    const double s = std::sin(theta);
    const double half_sin = std::sin(0.5 * theta);
    k.sin_over_theta = s / theta;
    // 1 - cos t = 2 sin^2(t/2) avoids cancellation for moderate angles.
    k.one_minus_cos_over_t2 = 2.0 * half_sin * half_sin / theta_squared;
    k.t_minus_sin_over_t3 = (theta - s) / (theta_squared * theta);
  }
  return k;
}

}  // namespace

Eigen::Matrix3d skew(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0.0, -a.z(), a.y(),  //
      a.z(), 0.0, -a.x(),   //
      -a.y(), a.x(), 0.0;
  return m;
}

void rotation_and_left_jacobian(const Eigen::Vector3d& r, Eigen::Matrix3d* rotation,
                                Eigen::Matrix3d* left_jacobian) {
  const double theta_squared = r.squaredNorm();
  const RodriguesCoefficients k = rodrigues_coefficients(theta_squared);
  const Eigen::Matrix3d K = skew(r);
  // K^2 = r r^T - |r|^2 I, formed directly (cheaper and exactly symmetric).
  const Eigen::Matrix3d K2 = r * r.transpose() - theta_squared * Eigen::Matrix3d::Identity();
  if (rotation != nullptr) {
    *rotation = Eigen::Matrix3d::Identity() + k.sin_over_theta * K + k.one_minus_cos_over_t2 * K2;
  }
  if (left_jacobian != nullptr) {
    *left_jacobian =
        Eigen::Matrix3d::Identity() + k.one_minus_cos_over_t2 * K + k.t_minus_sin_over_t3 * K2;
  }
}

Eigen::Matrix3d rotation_from_angle_axis(const Eigen::Vector3d& r) {
  Eigen::Matrix3d rotation;
  rotation_and_left_jacobian(r, &rotation, nullptr);
  return rotation;
}

Eigen::Matrix3d left_jacobian_so3(const Eigen::Vector3d& r) {
  Eigen::Matrix3d jacobian;
  rotation_and_left_jacobian(r, nullptr, &jacobian);
  return jacobian;
}

}  // namespace tc
