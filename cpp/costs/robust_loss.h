// Robust losses applied *inside* an error function, per group of residuals
// (e.g. the 3 coordinates of one keypoint), so that one model evaluation
// serves many groups that each get their own robustification.
//
// A group's error e (metres) with s = |e|^2 and loss rho(s) is replaced by
//     e' = f(s) e,   f = sqrt(rho(s) / s),   so that |e'|^2 = rho(s) exactly,
// and its exact derivative
//     d e' / d x = f (I + h n n^T) d e / d x,   n = e / |e|,   h = rho'(s) s / rho(s) - 1.
// The cost Ceres sees, |e'|^2 / 2, is then the robust cost itself and the
// Jacobian is its true derivative, so LM's step acceptance and gradient test
// are consistent. (Rescaling the residual the way ceres::Corrector does,
// sqrt(rho') e, would be wrong here: Ceres computes the cost from the
// residual a cost function returns, so it would minimise rho'(s) s instead
// of rho(s), with a Jacobian that is not the derivative of that residual.)
// For all losses here 1 + h = rho' s / rho lies in (0, 1], so the 3x3 factor
// stays invertible.
#pragma once

#include <string>

namespace tc {

enum class RobustLoss {
  kNone,    // rho(s) = s
  kHuber,   // rho(s) = s for s <= a^2, 2 a sqrt(s) - a^2 beyond
  kCauchy,  // rho(s) = a^2 log(1 + s / a^2)
};

/// "none", "huber", "cauchy"; throws std::invalid_argument listing them.
RobustLoss robust_loss_from_name(const std::string& name);
const char* robust_loss_name(RobustLoss loss);

struct RobustFactors {
  double rho = 0.0;   // rho(s)
  double f = 1.0;     // sqrt(rho / s)
  double h = 0.0;     // rho' s / rho - 1
};

/// Factors for squared norm `s` >= 0 and scale `a` > 0 (metres).
RobustFactors robust_factors(RobustLoss loss, double scale, double s);

}  // namespace tc
