#include "costs/robust_loss.h"

#include <cmath>
#include <stdexcept>

namespace tc {

RobustLoss robust_loss_from_name(const std::string& name) {
  if (name == "none") return RobustLoss::kNone;
  if (name == "huber") return RobustLoss::kHuber;
  if (name == "cauchy") return RobustLoss::kCauchy;
  throw std::invalid_argument("robust loss: unknown name '" + name +
                              "' (known: none, huber, cauchy)");
}

const char* robust_loss_name(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::kNone: return "none";
    case RobustLoss::kHuber: return "huber";
    case RobustLoss::kCauchy: return "cauchy";
  }
  return "?";
}

RobustFactors robust_factors(RobustLoss loss, double scale, double s) {
  RobustFactors out;
  out.rho = s;
  if (loss == RobustLoss::kNone || s <= 0.0) return out;
  const double a2 = scale * scale;
  const double u = s / a2;
  if (loss == RobustLoss::kHuber) {
    if (u <= 1.0) return out;
    const double root = std::sqrt(u);
    out.rho = a2 * (2.0 * root - 1.0);
    out.f = std::sqrt((2.0 * root - 1.0) / u);
    // rho' s / rho = sqrt(u) / (2 sqrt(u) - 1).
    out.h = (1.0 - root) / (2.0 * root - 1.0);
    return out;
  }
  // Cauchy. log1p keeps rho / s accurate for tiny u; h is an O(u) number
  // whose absolute rounding error stays ~1e-16, which is all that matters in
  // I + h n n^T.
  const double log_term = std::log1p(u);
  out.rho = a2 * log_term;
  out.f = std::sqrt(log_term / u);
  out.h = u / ((1.0 + u) * log_term) - 1.0;
  return out;
}

}  // namespace tc
