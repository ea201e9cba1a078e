#include "solver/fit_options.h"

#include <cmath>
#include <stdexcept>

namespace tc {
namespace {

void positive(double v, const char* name) {
  if (!(v > 0) || !std::isfinite(v)) throw std::invalid_argument(std::string("options.") + name + ": must be finite and > 0");
}

void non_negative(double v, const char* name) {
  if (!(v >= 0) || !std::isfinite(v)) throw std::invalid_argument(std::string("options.") + name + ": must be finite and >= 0");
}

void non_negative_count(int v, const char* name) {
  if (v < 0) throw std::invalid_argument(std::string("options.") + name + ": must be >= 0");
}

constexpr std::pair<const char*, ceres::LinearSolverType> kLinearSolvers[] = {
    {"dense", ceres::DENSE_NORMAL_CHOLESKY},
    {"sparse", ceres::SPARSE_NORMAL_CHOLESKY},
    {"dense_schur", ceres::DENSE_SCHUR},
};

}  // namespace

void check_fit_options(const FrankFitOptions& o) {
  positive(o.trust_region_radius, "trust_region_radius");
  positive(o.body_pose_sigma_rad, "body_pose_sigma_rad");
  non_negative_count(o.rigid_iterations, "rigid_iterations");
  non_negative_count(o.body_iterations, "body_iterations");
  non_negative_count(o.parts_iterations, "parts_iterations");
  non_negative_count(o.pose_iterations, "pose_iterations");
  non_negative_count(o.all_iterations, "all_iterations");
  non_negative_count(o.warm_widened_iterations, "warm_widened_iterations");
  positive(o.warm_trust_region_radius, "warm_trust_region_radius");
  non_negative(o.warm_loss_widen_to_median, "warm_loss_widen_to_median");
  non_negative(o.warm_finish_tolerance, "warm_finish_tolerance");
  non_negative(o.function_tolerance, "function_tolerance");
  non_negative(o.body_function_tolerance, "body_function_tolerance");
  non_negative(o.warm_function_tolerance, "warm_function_tolerance");
  non_negative(o.min_cost_change, "min_cost_change");
  if (o.seam_pair_step < 1) throw std::invalid_argument("options.seam_pair_step: must be >= 1");
  if (o.adam_identity_components < -1) {
    throw std::invalid_argument("options.adam_identity_components: must be >= 0, or -1 for all");
  }
  non_negative(o.temporal_pose_sigma_rad, "temporal_pose_sigma_rad");
  non_negative(o.temporal_expression_sigma, "temporal_expression_sigma");
  non_negative(o.hand_hinge_range_fraction, "hand_hinge_range_fraction");
  non_negative(o.body_pose_range_fraction, "body_pose_range_fraction");
  if (!(o.hand_rest_curl >= 0.0 && o.hand_rest_curl <= 1.0)) {
    throw std::invalid_argument("options.hand_rest_curl: must be in [0, 1]");
  }
}

ceres::LinearSolverType linear_solver_from_name(const std::string& name) {
  for (const auto& [n, type] : kLinearSolvers) {
    if (name == n) return type;
  }
  throw std::invalid_argument("expected dense, sparse or dense_schur, got \"" + name + "\"");
}

const char* linear_solver_name(ceres::LinearSolverType type) {
  for (const auto& [n, t] : kLinearSolvers) {
    if (t == type) return n;
  }
  throw std::invalid_argument("a linear solver type without a name");
}

}  // namespace tc
