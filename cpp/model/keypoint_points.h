// A keypoint regressed from an LBS mesh, x = Σ_i r_i v_i, skinned as one point. With v_i =
// Σ_j w_ij (R_j v̂_i + t_j) (t_j = c_j − R_j J_j) and v̂_i = v0_i + B_i φ + E_i ψ,
//   x = Σ_j (R_j a_j + ω_j t_j),   a_j = Σ_i r_i w_ij v̂_i = a0_j + A_j φ + F_j ψ,   ω_j = Σ_i r_i w_ij,
// one term per joint the keypoint's vertices are skinned by: a learned regressor over two dozen
// vertices costs a fit what a vertex on two or three joints costs. Derivatives (docs/DESIGN.md):
//   ∂x/∂θ_m = −[Σ_{j ∈ subtree(m)} p_j − Ω_m c_m]_× W_m  (p_j = R_j a_j + ω_j t_j, Ω_m = Σ ω_j),
//   ∂x/∂φ = Σ_j (R_j A_j + ω_j D_j),   ∂x/∂ψ = Σ_j R_j F_j,   ∂x/∂t = Σ_j ω_j I.
#pragma once

#include <cstdint>
#include <vector>

#include "model/forward_kinematics.h"
#include "model/lbs_model.h"

namespace tc {

struct KeypointPoint {
  std::vector<int> joints;     // ascending
  std::vector<double> omega;   // ω_j
  RowMatrixX3d rest;           // (n, 3) a0_j
  RowMatrixXd identity;        // (3n, K) A_j
  RowMatrixXd expression;      // (3n, E) F_j
};

/// The skinned point of one regressor row (vertex ids and weights) of `model`.
KeypointPoint keypoint_point(const LbsModel& model, const std::int32_t* ids, const double* weights, int count);

/// Position of `p` (3) and, when `jacobian` is not null, its derivative with respect to the
/// `columns` of the parameter vector (3 x columns.size(), row-major); `column_of[g]` is parameter
/// g's place in `columns` or -1. `state` must have derivatives when `jacobian` is asked for.
void skin_keypoint_point(const LbsModel& model, const KinematicState& state, const ModelParameters& params,
                         const KeypointPoint& p, const std::vector<int>& column_of, int num_columns,
                         double* position, double* jacobian);

}  // namespace tc
