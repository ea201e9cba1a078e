#include "model/skinning.h"

#include <algorithm>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "util/parallel_for.h"

namespace tc {
namespace {

// Two doubles in one SIMD register (SSE2 on x86-64, NEON on arm64), through
// the GCC / Clang vector extension. Loads and stores go through memcpy, so
// no alignment is assumed.
typedef double Double2 __attribute__((vector_size(16)));

inline Double2 load2(const double* p) {
  Double2 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}

inline Double2 splat2(double x) { return Double2{x, x}; }

/// Three dot products of length n sharing the vector b: out[r] = a[r n .. r n + n) . b,
/// for three consecutive rows of a row-major matrix. Two independent
/// two-lane partial sums per row; a fixed summation order, so the result only
/// depends on the inputs.
/// The three dot products of rows a, a + stride, a + 2 stride with b, over the first n entries.
inline void dot3(const double* a, const double* b, int n, int stride, double out[3]) {
  const double* a1 = a + stride;
  const double* a2 = a + 2 * stride;
  Double2 s00 = splat2(0.0), s01 = s00, s10 = s00, s11 = s00, s20 = s00, s21 = s00;
  int k = 0;
  for (; k + 4 <= n; k += 4) {
    const Double2 b0 = load2(b + k);
    const Double2 b1 = load2(b + k + 2);
    s00 += load2(a + k) * b0;
    s01 += load2(a + k + 2) * b1;
    s10 += load2(a1 + k) * b0;
    s11 += load2(a1 + k + 2) * b1;
    s20 += load2(a2 + k) * b0;
    s21 += load2(a2 + k + 2) * b1;
  }
  const Double2 t0 = s00 + s01;
  const Double2 t1 = s10 + s11;
  const Double2 t2 = s20 + s21;
  double r0 = t0[0] + t0[1];
  double r1 = t1[0] + t1[1];
  double r2 = t2[0] + t2[1];
  for (; k < n; ++k) {
    r0 += a[k] * b[k];
    r1 += a1[k] * b[k];
    r2 += a2[k] * b[k];
  }
  out[0] = r0;
  out[1] = r1;
  out[2] = r2;
}

/// v-hat_i = v0_i + B_i phi + E_i psi.
/// How many leading identity and expression coefficients can be non-zero: the blend stops
/// after the last non-zero one (a fit frees 40 of the face's 150 identity components, so the
/// rest of its basis need not be read for every vertex). The zero terms added nothing, so the
/// sum is the same: to the bit when the count is a multiple of 4 (the SIMD lanes), otherwise
/// to rounding.
struct ActiveBlend {
  int identity = 0;
  int expression = 0;
};

inline int nonzero_prefix(const Eigen::VectorXd& x) {
  int n = static_cast<int>(x.size());
  while (n > 0 && x[n - 1] == 0.0) --n;
  return n;
}

inline ActiveBlend active_blend(const ModelParameters& params) {
  return ActiveBlend{nonzero_prefix(params.identity), nonzero_prefix(params.expression)};
}

/// `identity_rest`, when given, holds v0 + B phi of every vertex for params.identity (see
/// skin_vertices_into()): the same sum as computed here, so the result is the same to the bit.
inline void rest_vertex(const LbsModel& model, const ModelParameters& params, const ActiveBlend& active,
                        int vertex, double out[3], const double* identity_rest = nullptr) {
  const std::ptrdiff_t i = vertex;
  const double* v0 = (identity_rest != nullptr ? identity_rest : model.vertices.data()) + 3 * i;
  out[0] = v0[0];
  out[1] = v0[1];
  out[2] = v0[2];
  const int k = model.num_identity();
  if (active.identity > 0 && identity_rest == nullptr) {
    double d[3];
    dot3(model.identity_basis.data() + 3 * i * k, params.identity.data(), active.identity, k, d);
    out[0] += d[0];
    out[1] += d[1];
    out[2] += d[2];
  }
  const int e = model.num_expressions();
  if (active.expression > 0) {
    double d[3];
    dot3(model.expression_basis.data() + 3 * i * e, params.expression.data(), active.expression, e, d);
    out[0] += d[0];
    out[1] += d[1];
    out[2] += d[2];
  }
}

/// Per joint skinning transform [R_j | c_j - R_j J_j] as 12 doubles, row-major
/// 3x4, so that p_ij = R_j v-hat_i + (c_j - R_j J_j) and blending transforms
/// is a short run of two-lane multiply-adds.
std::vector<double> skinning_transforms(const KinematicState& state) {
  const std::size_t num_joints = state.rotations.size();
  std::vector<double> transforms(12 * num_joints);
  for (std::size_t j = 0; j < num_joints; ++j) {
    const Eigen::Matrix3d& r = state.rotations[j];
    const Eigen::Vector3d b = state.positions[j] - r * state.rest_positions[j];
    double* t = transforms.data() + 12 * j;
    for (int row = 0; row < 3; ++row) {
      t[4 * row + 0] = r(row, 0);
      t[4 * row + 1] = r(row, 1);
      t[4 * row + 2] = r(row, 2);
      t[4 * row + 3] = b[row];
    }
  }
  return transforms;
}

/// sum_m w_im T_m, the blended 3x4 transform of one vertex, as six lane
/// pairs: pairs 2r and 2r + 1 hold row r (columns 0-1 and 2-3). Its left 3x3
/// block is M_i = sum_m w_im R_m.
struct BlendedTransform {
  Double2 pair[6];

  double rotation(int row, int col) const { return pair[2 * row + col / 2][col % 2]; }

  /// v_i = blend [v-hat_i; 1].
  void apply(const double rest[3], double out[3]) const {
    const Double2 xy = {rest[0], rest[1]};
    const Double2 z1 = {rest[2], 1.0};
    const Double2 r0 = pair[0] * xy + pair[1] * z1;
    const Double2 r1 = pair[2] * xy + pair[3] * z1;
    const Double2 r2 = pair[4] * xy + pair[5] * z1;
    out[0] = r0[0] + r0[1];
    out[1] = r1[0] + r1[1];
    out[2] = r2[0] + r2[1];
  }
};

inline BlendedTransform blend_transforms(const double* transforms, const int* joints,
                                         const double* weights, int begin, int end) {
  BlendedTransform b;
  for (Double2& p : b.pair) p = splat2(0.0);
  for (int e = begin; e < end; ++e) {
    const Double2 w = splat2(weights[e]);
    const double* t = transforms + 12 * joints[e];
    for (int i = 0; i < 6; ++i) b.pair[i] += w * load2(t + 2 * i);
  }
  return b;
}

/// dst[0..n) = x a + y b + z c.
inline void combine3(double* dst, const double* a, const double* b, const double* c, double x,
                     double y, double z, int n) {
  const Double2 xv = splat2(x), yv = splat2(y), zv = splat2(z);
  int i = 0;
  for (; i + 2 <= n; i += 2) {
    const Double2 v = xv * load2(a + i) + yv * load2(b + i) + zv * load2(c + i);
    std::memcpy(dst + i, &v, sizeof(v));
  }
  for (; i < n; ++i) dst[i] = x * a[i] + y * b[i] + z * c[i];
}

/// The identity block of one vertex, all three rows at once, for columns [0, n):
///   dst_r[c] = sum_q M(r, q) B_q[c] + sum_e w_e D_e,r[c],
/// with B_q the vertex's three basis rows (stride k) and D_e the (3, k)
/// block of D_m for its e-th joint. Columns go four at a time with all
/// sums in registers, so each entry is stored once.
inline void identity_block(double* const dst[3], const double* basis, int k, int n,
                           const BlendedTransform& blend, const double* const* offset_blocks,
                           const double* w, int count) {
  const double* b0 = basis;
  const double* b1 = basis + k;
  const double* b2 = basis + 2 * k;
  Double2 m[3][3];
  for (int r = 0; r < 3; ++r) {
    for (int q = 0; q < 3; ++q) m[r][q] = splat2(blend.rotation(r, q));
  }
  int c = 0;
  for (; c + 4 <= n; c += 4) {
    const Double2 x0 = load2(b0 + c), x1 = load2(b0 + c + 2);
    const Double2 y0 = load2(b1 + c), y1 = load2(b1 + c + 2);
    const Double2 z0 = load2(b2 + c), z1 = load2(b2 + c + 2);
    Double2 acc[3][2];
    for (int r = 0; r < 3; ++r) {
      acc[r][0] = m[r][0] * x0 + m[r][1] * y0 + m[r][2] * z0;
      acc[r][1] = m[r][0] * x1 + m[r][1] * y1 + m[r][2] * z1;
    }
    for (int e = 0; e < count; ++e) {
      const Double2 we = splat2(w[e]);
      const double* d = offset_blocks[e] + c;
      acc[0][0] += we * load2(d);
      acc[0][1] += we * load2(d + 2);
      acc[1][0] += we * load2(d + k);
      acc[1][1] += we * load2(d + k + 2);
      acc[2][0] += we * load2(d + 2 * k);
      acc[2][1] += we * load2(d + 2 * k + 2);
    }
    for (int r = 0; r < 3; ++r) {
      std::memcpy(dst[r] + c, &acc[r][0], sizeof(Double2));
      std::memcpy(dst[r] + c + 2, &acc[r][1], sizeof(Double2));
    }
  }
  for (; c < n; ++c) {
    for (int r = 0; r < 3; ++r) {
      double acc = blend.rotation(r, 0) * b0[c] + blend.rotation(r, 1) * b1[c] +
                   blend.rotation(r, 2) * b2[c];
      for (int e = 0; e < count; ++e) acc += w[e] * offset_blocks[e][r * k + c];
      dst[r][c] = acc;
    }
  }
}

/// p = T [v-hat; 1] for one joint's transform.
inline Eigen::Vector3d transform_point(const double* t, const double rest[3]) {
  const Double2 xy = {rest[0], rest[1]};
  const Double2 z1 = {rest[2], 1.0};
  const Double2 r0 = load2(t) * xy + load2(t + 2) * z1;
  const Double2 r1 = load2(t + 4) * xy + load2(t + 6) * z1;
  const Double2 r2 = load2(t + 8) * xy + load2(t + 10) * z1;
  return Eigen::Vector3d(r0[0] + r0[1], r1[0] + r1[1], r2[0] + r2[1]);
}

inline int vertex_at(VertexSelection selection, std::size_t n) {
  return selection.is_all() ? static_cast<int>(n) : selection.ids[n];
}

void check_state(const LbsModel& model, const KinematicState& state, bool need_derivatives) {
  if (static_cast<int>(state.rotations.size()) != model.num_joints()) {
    throw std::invalid_argument("state: kinematic state does not belong to this model");
  }
  if (need_derivatives && !state.has_derivatives) {
    throw std::invalid_argument("state: forward_kinematics() was run without derivatives");
  }
}

}  // namespace

void validate_vertex_selection(const LbsModel& model, VertexSelection selection) {
  if (selection.is_all()) return;
  const int n = model.num_vertices();
  for (std::size_t i = 0; i < selection.count; ++i) {
    const std::int32_t id = selection.ids[i];
    if (id < 0 || id >= n) {
      std::ostringstream msg;
      msg << "vertex_ids: id " << id << " at position " << i << " is outside [0, " << n << ")";
      throw std::invalid_argument(msg.str());
    }
  }
}

void rest_shape_into(const LbsModel& model, const ModelParameters& params,
                     VertexSelection selection, double* out_rest, int threads) {
  const ActiveBlend active = active_blend(params);
  parallel_for(selection.size(model), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t n = begin; n < end; ++n) {
      rest_vertex(model, params, active, vertex_at(selection, n), out_rest + 3 * n);
    }
  });
}

namespace {

// Blends each selected vertex's joint transforms and applies them to its rest
// position, which `rest_of(vertex, scratch)` supplies (computed, or read from
// a precomputed rest shape). Shared so both paths stay bit-identical.
template <typename RestOf>
void skin_selected(const LbsModel& model, const KinematicState& state, VertexSelection selection,
                   double* out_vertices, int threads, const RestOf& rest_of) {
  check_state(model, state, false);
  const std::vector<double> transforms = skinning_transforms(state);
  const int* indptr = model.skin_indptr.data();
  const int* joints = model.skin_joints.data();
  const double* weights = model.skin_weights.data();
  parallel_for(selection.size(model), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t n = begin; n < end; ++n) {
      const int vertex = vertex_at(selection, n);
      double scratch[3];
      blend_transforms(transforms.data(), joints, weights, indptr[vertex], indptr[vertex + 1])
          .apply(rest_of(vertex, scratch), out_vertices + 3 * n);
    }
  });
}

}  // namespace

void identity_rest_into(const LbsModel& model, const ModelParameters& params, VertexSelection selection,
                        double* identity_rest) {
  const ActiveBlend active{nonzero_prefix(params.identity), 0};
  for (std::size_t n = 0; n < selection.size(model); ++n) {
    const int vertex = vertex_at(selection, n);
    rest_vertex(model, params, active, vertex, identity_rest + 3 * static_cast<std::ptrdiff_t>(vertex));
  }
}

void skin_vertices_into(const LbsModel& model, const KinematicState& state,
                        const ModelParameters& params, VertexSelection selection,
                        double* out_vertices, int threads, const double* identity_rest) {
  const ActiveBlend active = active_blend(params);
  skin_selected(model, state, selection, out_vertices, threads, [&](int vertex, double* scratch) {
    rest_vertex(model, params, active, vertex, scratch, identity_rest);
    return static_cast<const double*>(scratch);
  });
}

void skin_rest_shape_into(const LbsModel& model, const KinematicState& state,
                          const double* rest_vertices, VertexSelection selection,
                          double* out_vertices, int threads) {
  skin_selected(model, state, selection, out_vertices, threads, [&](int vertex, double*) {
    return rest_vertices + 3 * static_cast<std::ptrdiff_t>(vertex);
  });
}

void skin_vertices_with_jacobian_into(const LbsModel& model, const KinematicState& state,
                                      const ModelParameters& params, VertexSelection selection,
                                      double* out_vertices, double* out_jacobian, int threads,
                                      const JacobianColumns& columns, const double* identity_rest) {
  check_state(model, state, true);
  const int num_joints = model.num_joints();
  const int k = model.num_identity();
  const int identity_cols = columns.identity < 0 ? k : std::min(columns.identity, k);
  const int num_expr = model.num_expressions();
  const std::ptrdiff_t num_params = model.num_params();
  const int identity_col = model.identity_offset();
  const int expression_col = model.expression_offset();
  const int translation_col = model.translation_offset();
  const int* parents = model.parents.data();
  const int* indptr = model.skin_indptr.data();
  const int* joints = model.skin_joints.data();
  const double* weights = model.skin_weights.data();
  const std::vector<double> transforms = skinning_transforms(state);
  const ActiveBlend active = active_blend(params);

  parallel_for(selection.size(model), threads, [&](std::size_t begin, std::size_t end) {
    // Per-range scratch indexed by joint, all zero between vertices:
    // S_ij (3 per joint), Omega_ij, and whether j is an ancestor-or-self of
    // one of the vertex's joints.
    std::vector<double> subtree_position(3 * static_cast<std::size_t>(num_joints), 0.0);
    std::vector<double> subtree_weight(num_joints, 0.0);
    std::vector<char> touched(num_joints, 0);
    std::vector<const double*> offset_blocks(8);

    for (std::size_t n = begin; n < end; ++n) {
      const int vertex = vertex_at(selection, n);
      const int first = indptr[vertex];
      const int last = indptr[vertex + 1];
      double rest[3];
      rest_vertex(model, params, active, vertex, rest, identity_rest);
      // Same arithmetic as skin_vertices_into(): identical vertices.
      const BlendedTransform blend = blend_transforms(transforms.data(), joints, weights, first, last);
      blend.apply(rest, out_vertices + 3 * n);

      // Each joint's own weighted points; folded into ancestors below.
      int deepest = -1;
      for (int e = first; e < last; ++e) {
        const int m = joints[e];
        const double w = weights[e];
        const Eigen::Vector3d p = transform_point(transforms.data() + 12 * m, rest);
        double* s = subtree_position.data() + 3 * m;
        s[0] += w * p[0];
        s[1] += w * p[1];
        s[2] += w * p[2];
        subtree_weight[m] += w;
        touched[m] = 1;
        deepest = std::max(deepest, m);
      }

      double* rows[3];
      for (int r = 0; r < 3; ++r) {
        rows[r] = out_jacobian + (3 * static_cast<std::ptrdiff_t>(n) + r) * num_params;
        // Joints after the last influencing one cannot be its ancestors.
        std::fill(rows[r] + 3 * (deepest + 1), rows[r] + identity_col, 0.0);
      }

      // Pose: d v / d theta_j = -[S_ij - Omega_ij c_j]_x W_j. Children come
      // after parents, so walking j downwards has every subtree complete
      // when j is reached; j's sums then move up to its parent.
      for (int j = deepest; j >= 0; --j) {
        double* col0 = rows[0] + 3 * j;
        double* col1 = rows[1] + 3 * j;
        double* col2 = rows[2] + 3 * j;
        if (!touched[j]) {
          for (int c = 0; c < 3; ++c) col0[c] = col1[c] = col2[c] = 0.0;
          continue;
        }
        double* s = subtree_position.data() + 3 * j;
        const double omega = subtree_weight[j];
        const Eigen::Vector3d& cj = state.positions[j];
        const double a0 = s[0] - omega * cj[0];
        const double a1 = s[1] - omega * cj[1];
        const double a2 = s[2] - omega * cj[2];
        const Eigen::Matrix3d& w_axes = state.pose_axes[j];
        for (int c = 0; c < 3; ++c) {
          // -(a x W e_c)
          col0[c] = a2 * w_axes(1, c) - a1 * w_axes(2, c);
          col1[c] = a0 * w_axes(2, c) - a2 * w_axes(0, c);
          col2[c] = a1 * w_axes(0, c) - a0 * w_axes(1, c);
        }
        const int p = parents[j];
        if (p >= 0) {
          double* sp = subtree_position.data() + 3 * p;
          sp[0] += s[0];
          sp[1] += s[1];
          sp[2] += s[2];
          subtree_weight[p] += omega;
          touched[p] = 1;
        }
        s[0] = s[1] = s[2] = 0.0;
        subtree_weight[j] = 0.0;
        touched[j] = 0;
      }

      // Identity: d v / d phi = M_i B_i + sum_m w_im D_m.
      if (identity_cols > 0) {
        const double* basis = model.identity_basis.data() + 3 * static_cast<std::ptrdiff_t>(vertex) * k;
        const double* offsets = state.skinning_identity_offset.data();
        const int count = last - first;
        if (offset_blocks.size() < static_cast<std::size_t>(count)) offset_blocks.resize(count);
        for (int e = 0; e < count; ++e) {
          offset_blocks[e] = offsets + 3 * static_cast<std::ptrdiff_t>(joints[first + e]) * k;
        }
        double* const identity_rows[3] = {rows[0] + identity_col, rows[1] + identity_col,
                                          rows[2] + identity_col};
        identity_block(identity_rows, basis, k, identity_cols, blend, offset_blocks.data(), weights + first, count);
      }

      // Expression: d v / d psi = M_i E_i.
      if (num_expr > 0 && columns.expression) {
        const double* basis =
            model.expression_basis.data() + 3 * static_cast<std::ptrdiff_t>(vertex) * num_expr;
        for (int r = 0; r < 3; ++r) {
          combine3(rows[r] + expression_col, basis, basis + num_expr, basis + 2 * num_expr,
                   blend.rotation(r, 0), blend.rotation(r, 1), blend.rotation(r, 2), num_expr);
        }
      }

      // Translation: identity.
      for (int r = 0; r < 3; ++r) {
        double* dst = rows[r] + translation_col;
        dst[0] = dst[1] = dst[2] = 0.0;
        dst[r] = 1.0;
      }
    }
  });
}

namespace {

/// Where each parameter goes in a compact Jacobian row (-1: not asked), and the asked identity
/// and expression ranges.
struct CompactColumns {
  std::vector<int> of;   // parameter -> compact column or -1
  int identity_end = 0;  // identity columns [0, identity_end) are formed (some asked)
  bool expression = false;
};

CompactColumns compact_columns(const LbsModel& model, const std::vector<int>& columns) {
  CompactColumns c;
  c.of.assign(model.num_params(), -1);
  for (std::size_t i = 0; i < columns.size(); ++i) {
    const int g = columns[i];
    if (g < 0 || g >= model.num_params() || c.of[g] >= 0) {
      throw std::invalid_argument("columns: outside the parameters or repeated");
    }
    c.of[g] = static_cast<int>(i);
    const int k = g - model.identity_offset(), e = g - model.expression_offset();
    if (k >= 0 && k < model.num_identity()) c.identity_end = std::max(c.identity_end, k + 1);
    if (e >= 0 && e < model.num_expressions()) c.expression = true;
  }
  return c;
}

/// Scatters a formed run of columns (three rows of `n`, stride `stride`) into the compact rows.
void scatter(double* const rows[3], const double* formed, int stride, int n, const int* compact) {
  for (int c = 0; c < n; ++c) {
    if (compact[c] < 0) continue;
    for (int r = 0; r < 3; ++r) rows[r][compact[c]] = formed[r * stride + c];
  }
}

}  // namespace

void skin_vertices_with_column_jacobian_into(const LbsModel& model, const KinematicState& state,
                                             const ModelParameters& params, VertexSelection selection,
                                             const std::vector<int>& columns, double* out_vertices,
                                             double* out_jacobian, const double* identity_rest) {
  check_state(model, state, true);
  const CompactColumns cc = compact_columns(model, columns);
  const std::ptrdiff_t nc = static_cast<std::ptrdiff_t>(columns.size());
  const int num_joints = model.num_joints(), k = model.num_identity(), num_expr = model.num_expressions();
  const int* parents = model.parents.data();
  const int* indptr = model.skin_indptr.data();
  const int* joints = model.skin_joints.data();
  const double* weights = model.skin_weights.data();
  const std::vector<double> transforms = skinning_transforms(state);
  const ActiveBlend active = active_blend(params);
  std::vector<double> subtree_position(3 * static_cast<std::size_t>(num_joints), 0.0);
  std::vector<double> subtree_weight(num_joints, 0.0);
  std::vector<char> touched(num_joints, 0);
  std::vector<const double*> offset_blocks(8);
  std::vector<double> formed(3 * static_cast<std::size_t>(std::max(k, num_expr)));
  const int* pose_of = cc.of.data() + model.pose_offset();
  for (std::size_t n = 0; n < selection.size(model); ++n) {
    const int vertex = vertex_at(selection, n);
    const int first = indptr[vertex], last = indptr[vertex + 1];
    double rest[3];
    rest_vertex(model, params, active, vertex, rest, identity_rest);
    const BlendedTransform blend = blend_transforms(transforms.data(), joints, weights, first, last);
    blend.apply(rest, out_vertices + 3 * n);
    double* const rows[3] = {out_jacobian + (3 * static_cast<std::ptrdiff_t>(n)) * nc,
                             out_jacobian + (3 * static_cast<std::ptrdiff_t>(n) + 1) * nc,
                             out_jacobian + (3 * static_cast<std::ptrdiff_t>(n) + 2) * nc};
    std::fill(rows[0], rows[0] + 3 * nc, 0.0);
    // Pose: -[S_ij - Omega_ij c_j]_x W_j along the vertex's chains, as skin_vertices_with_jacobian_into().
    int deepest = -1;
    for (int e = first; e < last; ++e) {
      const int m = joints[e];
      const Eigen::Vector3d p = transform_point(transforms.data() + 12 * m, rest);
      double* sp = subtree_position.data() + 3 * m;
      for (int c = 0; c < 3; ++c) sp[c] += weights[e] * p[c];
      subtree_weight[m] += weights[e];
      touched[m] = 1;
      deepest = std::max(deepest, m);
    }
    for (int j = deepest; j >= 0; --j) {
      if (!touched[j]) continue;
      double* sj = subtree_position.data() + 3 * j;
      const double omega = subtree_weight[j];
      const Eigen::Vector3d& cj = state.positions[j];
      const double a0 = sj[0] - omega * cj[0], a1 = sj[1] - omega * cj[1], a2 = sj[2] - omega * cj[2];
      const Eigen::Matrix3d& w_axes = state.pose_axes[j];
      for (int c = 0; c < 3; ++c) {
        const int col = pose_of[3 * j + c];
        if (col < 0) continue;
        rows[0][col] = a2 * w_axes(1, c) - a1 * w_axes(2, c);
        rows[1][col] = a0 * w_axes(2, c) - a2 * w_axes(0, c);
        rows[2][col] = a1 * w_axes(0, c) - a0 * w_axes(1, c);
      }
      const int p = parents[j];
      if (p >= 0) {
        double* sp = subtree_position.data() + 3 * p;
        for (int c = 0; c < 3; ++c) sp[c] += sj[c];
        subtree_weight[p] += omega;
        touched[p] = 1;
      }
      sj[0] = sj[1] = sj[2] = 0.0;
      subtree_weight[j] = 0.0;
      touched[j] = 0;
    }
    if (cc.identity_end > 0) {   // d v / d phi = M_i B_i + sum_m w_im D_m
      const double* basis = model.identity_basis.data() + 3 * static_cast<std::ptrdiff_t>(vertex) * k;
      const int count = last - first;
      if (offset_blocks.size() < static_cast<std::size_t>(count)) offset_blocks.resize(count);
      for (int e = 0; e < count; ++e) {
        offset_blocks[e] = state.skinning_identity_offset.data() + 3 * static_cast<std::ptrdiff_t>(joints[first + e]) * k;
      }
      double* const dst[3] = {formed.data(), formed.data() + k, formed.data() + 2 * k};
      identity_block(dst, basis, k, cc.identity_end, blend, offset_blocks.data(), weights + first, count);
      scatter(rows, formed.data(), k, cc.identity_end, cc.of.data() + model.identity_offset());
    }
    if (cc.expression && num_expr > 0) {   // d v / d psi = M_i E_i
      const double* basis = model.expression_basis.data() + 3 * static_cast<std::ptrdiff_t>(vertex) * num_expr;
      for (int r = 0; r < 3; ++r) {
        combine3(formed.data() + r * num_expr, basis, basis + num_expr, basis + 2 * num_expr, blend.rotation(r, 0),
                 blend.rotation(r, 1), blend.rotation(r, 2), num_expr);
      }
      scatter(rows, formed.data(), num_expr, num_expr, cc.of.data() + model.expression_offset());
    }
    for (int r = 0; r < 3; ++r) {   // translation: identity
      const int col = cc.of[model.translation_offset() + r];
      if (col >= 0) rows[r][col] = 1.0;
    }
  }
}

RowMatrixX3d rest_shape(const LbsModel& model, const ModelParameters& params,
                        VertexSelection selection, int threads) {
  params.validate(model);
  validate_vertex_selection(model, selection);
  RowMatrixX3d out(static_cast<Eigen::Index>(selection.size(model)), 3);
  rest_shape_into(model, params, selection, out.data(), threads);
  return out;
}

RowMatrixX3d posed_vertices(const LbsModel& model, const ModelParameters& params,
                            VertexSelection selection, int threads) {
  validate_vertex_selection(model, selection);
  const KinematicState state = forward_kinematics(model, params, false);
  RowMatrixX3d out(static_cast<Eigen::Index>(selection.size(model)), 3);
  skin_vertices_into(model, state, params, selection, out.data(), threads);
  return out;
}

PosedVerticesWithJacobian posed_vertices_with_jacobian(const LbsModel& model,
                                                       const ModelParameters& params,
                                                       VertexSelection selection, int threads) {
  validate_vertex_selection(model, selection);
  const KinematicState state = forward_kinematics(model, params, true);
  const Eigen::Index n = static_cast<Eigen::Index>(selection.size(model));
  PosedVerticesWithJacobian result;
  result.vertices.resize(n, 3);
  result.jacobian.resize(3 * n, model.num_params());
  skin_vertices_with_jacobian_into(model, state, params, selection, result.vertices.data(),
                                   result.jacobian.data(), threads);
  return result;
}

}  // namespace tc
