// Exponential map and left Jacobian of SO(3).
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "model/rotation.h"
#include "test_harness.h"

namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<Eigen::Vector3d> test_vectors() {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<Eigen::Vector3d> out = {Eigen::Vector3d::Zero()};
  for (double angle : {1e-14, 1e-10, 1e-8, 1e-6, 1e-4, 9.999e-3, 1.0001e-2, 0.1, 0.7, 1.5, 2.9,
                       kPi - 1e-6, kPi, kPi + 0.3}) {
    for (int rep = 0; rep < 3; ++rep) {
      const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
      out.push_back(angle * axis);
    }
  }
  return out;
}

TC_TEST(exp_of_zero_is_identity) {
  TC_CHECK((tc::rotation_from_angle_axis(Eigen::Vector3d::Zero()) - Eigen::Matrix3d::Identity())
               .cwiseAbs()
               .maxCoeff() == 0.0);
  TC_CHECK((tc::left_jacobian_so3(Eigen::Vector3d::Zero()) - Eigen::Matrix3d::Identity())
               .cwiseAbs()
               .maxCoeff() == 0.0);
}

TC_TEST(quarter_turn_about_z_maps_x_to_y) {
  const Eigen::Matrix3d r = tc::rotation_from_angle_axis(Eigen::Vector3d(0, 0, kPi / 2));
  const Eigen::Vector3d y = r * Eigen::Vector3d::UnitX();
  TC_CHECK_NEAR(y.x(), 0.0, 1e-15);
  TC_CHECK_NEAR(y.y(), 1.0, 1e-15);
  TC_CHECK_NEAR(y.z(), 0.0, 1e-15);
}

TC_TEST(exp_matches_eigen_angle_axis_and_is_orthonormal) {
  for (const Eigen::Vector3d& r : test_vectors()) {
    const Eigen::Matrix3d rot = tc::rotation_from_angle_axis(r);
    TC_CHECK_LE((rot.transpose() * rot - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-14);
    TC_CHECK_NEAR(rot.determinant(), 1.0, 1e-14);
    const double angle = r.norm();
    const Eigen::Matrix3d reference =
        angle > 0 ? Eigen::AngleAxisd(angle, r / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    TC_CHECK_LE((rot - reference).cwiseAbs().maxCoeff(), 1e-15 * 4);
  }
}

TC_TEST(left_jacobian_matches_finite_differences_of_exp) {
  // d exp(r)/d r_k = [J_l(r) e_k]_x exp(r), checked by central differences.
  const double h = 1e-6;
  for (const Eigen::Vector3d& r : test_vectors()) {
    const Eigen::Matrix3d rot = tc::rotation_from_angle_axis(r);
    const Eigen::Matrix3d jl = tc::left_jacobian_so3(r);
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d dr = Eigen::Vector3d::Zero();
      dr[k] = h;
      const Eigen::Matrix3d numeric =
          (tc::rotation_from_angle_axis(r + dr) - tc::rotation_from_angle_axis(r - dr)) / (2 * h);
      const Eigen::Matrix3d analytic = tc::skew(jl.col(k)) * rot;
      // FD error: ~eps / h = 1e-10 rounding, ~h^2 truncation.
      TC_CHECK_LE((numeric - analytic).norm(), 1e-9 * std::max(1.0, analytic.norm()));
    }
  }
}

TC_TEST(left_jacobian_small_angle_series_is_continuous_and_accurate) {
  // The series branch (theta < 1e-2) and the closed form agree at the switch
  // (the two angles differ by 2e-16 radians).
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const Eigen::Vector3d r_below = axis * (1e-2 * (1 - 1e-14));
  const Eigen::Vector3d r_above = axis * (1e-2 * (1 + 1e-14));
  TC_REQUIRE(r_below.squaredNorm() < 1e-4 && r_above.squaredNorm() > 1e-4);
  TC_CHECK_LE((tc::left_jacobian_so3(r_below) - tc::left_jacobian_so3(r_above)).cwiseAbs().maxCoeff(), 1e-15);
  TC_CHECK_LE((tc::rotation_from_angle_axis(r_below) - tc::rotation_from_angle_axis(r_above)).cwiseAbs().maxCoeff(),
              1e-15);

  // Against the series summed to convergence in long double.
  using Matrix3l = Eigen::Matrix<long double, 3, 3>;
  for (double angle : {9e-3, 3e-3, 1e-5, 1e-9, 2e-2, 0.3}) {
    const Eigen::Vector3d r = axis * angle;
    const long double t2 = static_cast<long double>(r.squaredNorm());
    // b = sum (-t2)^n / (2n+2)!,  c = sum (-t2)^n / (2n+3)!
    long double b = 0, c = 0, term_b = 0.5L, term_c = 1.0L / 6.0L;
    for (int n = 0; n < 30; ++n) {
      b += term_b;
      c += term_c;
      term_b *= -t2 / ((2 * n + 3) * (2 * n + 4));
      term_c *= -t2 / ((2 * n + 4) * (2 * n + 5));
    }
    const Matrix3l k = tc::skew(r).cast<long double>();
    const Matrix3l expected = Matrix3l::Identity() + b * k + c * k * k;
    const Matrix3l actual = tc::left_jacobian_so3(r).cast<long double>();
    TC_CHECK_LE(static_cast<double>((actual - expected).cwiseAbs().maxCoeff()), 2.5e-16);
  }
}

TC_TEST(left_jacobian_times_angle_axis_is_angle_axis) {
  // J_l(r) r = r for every r (the axis is a fixed direction).
  for (const Eigen::Vector3d& r : test_vectors()) {
    TC_CHECK_LE((tc::left_jacobian_so3(r) * r - r).norm(), 1e-15 * (1 + r.norm()) * 4);
  }
}

}  // namespace
