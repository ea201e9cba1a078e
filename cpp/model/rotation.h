// Rotations given as angle-axis (Rodrigues) vectors: the exponential map of
// SO(3) and its left Jacobian, evaluated together because they share the
// same trigonometric coefficients.
#pragma once

#include <Eigen/Core>

namespace tc {

/// Cross-product matrix: skew(a) * b == a.cross(b).
Eigen::Matrix3d skew(const Eigen::Vector3d& a);

/// exp([r]_x): rotation by |r| radians about r / |r|.
Eigen::Matrix3d rotation_from_angle_axis(const Eigen::Vector3d& r);

/// Left Jacobian of SO(3), J_l(r), such that
///   d exp(r) / d r_k = [J_l(r) e_k]_x exp(r).
Eigen::Matrix3d left_jacobian_so3(const Eigen::Vector3d& r);

/// Both of the above in one pass (either output may be null).
void rotation_and_left_jacobian(const Eigen::Vector3d& r, Eigen::Matrix3d* rotation,
                                Eigen::Matrix3d* left_jacobian);

}  // namespace tc
