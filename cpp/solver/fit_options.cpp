#include "solver/fit_options.h"

#include <cmath>
#include <stdexcept>

#include "util/option_check.h"

namespace tc {
namespace {

const OptionCheck checks("FitOptions");

void fraction(double v, const char* name) {
  if (!(v >= 0.0 && v <= 1.0)) checks.refuse(name, "a number in [0, 1]", OptionCheck::text(v));
}

// Iteration counts beyond this would run for hours and are a typo.
constexpr int kMaxIterations = 100000;

void iterations(int v, const char* name) {
  if (v < 0 || v > kMaxIterations) checks.refuse(name, "an integer in [0, " + std::to_string(kMaxIterations) + "]", std::to_string(v));
}

constexpr std::pair<const char*, ceres::LinearSolverType> kLinearSolvers[] = {
    {"dense", ceres::DENSE_NORMAL_CHOLESKY},
    {"sparse", ceres::SPARSE_NORMAL_CHOLESKY},
    {"dense_schur", ceres::DENSE_SCHUR},
};

constexpr int kMaxThreads = 256;

void check_noise(const FrankFitOptions& o) {
  checks.positive(o.body_sigma_m, "body_sigma_m");
  checks.positive(o.hand_sigma_m, "hand_sigma_m");
  checks.positive(o.face_sigma_m, "face_sigma_m");
  checks.positive(o.loss_scale_sigmas, "loss_scale_sigmas");
  checks.positive(o.seam_sigma_m, "seam_sigma_m");
  if (o.seam_pair_step < 1) checks.refuse("seam_pair_step", "an integer >= 1", std::to_string(o.seam_pair_step));
}

void check_priors(const FrankFitOptions& o) {
  checks.positive(o.body_pose_sigma_rad, "body_pose_sigma_rad");
  checks.non_negative(o.body_pose_range_fraction, "body_pose_range_fraction");
  checks.positive(o.hand_pose_sigma_rad, "hand_pose_sigma_rad");
  fraction(o.hand_rest_curl, "hand_rest_curl");
  checks.non_negative(o.hand_hinge_range_fraction, "hand_hinge_range_fraction");
  checks.positive(o.face_pose_sigma_rad, "face_pose_sigma_rad");
  checks.positive(o.limit_sigma_rad, "limit_sigma_rad");
  checks.non_negative(o.finger_coupling_sigma_rad, "finger_coupling_sigma_rad");
  if (!std::isfinite(o.finger_coupling_ratio)) checks.refuse("finger_coupling_ratio", "a finite number", OptionCheck::text(o.finger_coupling_ratio));
  checks.positive(o.identity_sigma, "identity_sigma");
  checks.positive(o.expression_sigma, "expression_sigma");
  checks.non_negative(o.expression_bound_weight, "expression_bound_weight");
}

void check_stages(const FrankFitOptions& o) {
  iterations(o.rigid_iterations, "rigid_iterations");
  iterations(o.body_iterations, "body_iterations");
  iterations(o.parts_iterations, "parts_iterations");
  iterations(o.pose_iterations, "pose_iterations");
  iterations(o.all_iterations, "all_iterations");
  checks.non_negative(o.function_tolerance, "function_tolerance");
  checks.non_negative(o.body_function_tolerance, "body_function_tolerance");
  checks.non_negative(o.min_cost_change, "min_cost_change");
  checks.positive(o.trust_region_radius, "trust_region_radius");
  if (o.face_identity_components < -1) {
    checks.refuse("face_identity_components", "an integer >= -1 (-1: all)", std::to_string(o.face_identity_components));
  }
  if (o.adam_identity_components < -1) {
    checks.refuse("adam_identity_components", "an integer >= -1 (-1: all)", std::to_string(o.adam_identity_components));
  }
}

void check_warm_start(const FrankFitOptions& o) {
  checks.positive(o.warm_trust_region_radius, "warm_trust_region_radius");
  checks.non_negative(o.warm_function_tolerance, "warm_function_tolerance");
  checks.non_negative(o.warm_loss_widen_to_median, "warm_loss_widen_to_median");
  iterations(o.warm_widened_iterations, "warm_widened_iterations");
  checks.non_negative(o.warm_finish_tolerance, "warm_finish_tolerance");
  checks.non_negative(o.temporal_pose_sigma_rad, "temporal_pose_sigma_rad");
  checks.non_negative(o.temporal_expression_sigma, "temporal_expression_sigma");
}

}  // namespace

void check_fit_options(const FrankFitOptions& o) {
  check_noise(o);
  check_priors(o);
  check_stages(o);
  check_warm_start(o);
  if (o.num_threads < 1 || o.num_threads > kMaxThreads) {
    checks.refuse("num_threads", "an integer in [1, " + std::to_string(kMaxThreads) + "]", std::to_string(o.num_threads));
  }
  check_icp_options(o.icp);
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
