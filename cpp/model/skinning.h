// Linear blend skinning of the model's vertices (docs/DESIGN.md, "Forward"),
// optionally with the dense analytic Jacobian with respect to the parameter
// vector [pose (3J), identity (K), expression (E), translation (3)].
//
// Every vertex is computed by the same code whatever the vertex selection or
// thread count, so results are bit-identical across thread counts and a
// subset equals the corresponding rows of the full evaluation. Nothing is
// cached between calls: all functions are safe to call concurrently.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "model/forward_kinematics.h"
#include "model/lbs_model.h"

namespace tc {

/// Which vertices to evaluate: every vertex in order, or a non-owning list
/// of vertex ids (repeats allowed, may be empty).
struct VertexSelection {
  const std::int32_t* ids = nullptr;
  std::size_t count = 0;
  bool every_vertex = true;

  static VertexSelection all() { return {}; }
  static VertexSelection of(const std::int32_t* ids, std::size_t count) { return {ids, count, false}; }
  static VertexSelection of(const std::vector<std::int32_t>& v) { return of(v.data(), v.size()); }
  bool is_all() const { return every_vertex; }
  std::size_t size(const LbsModel& model) const {
    return is_all() ? static_cast<std::size_t>(model.num_vertices()) : count;
  }
};

/// Throws std::invalid_argument ("vertex_ids: ...") when an id is out of range.
void validate_vertex_selection(const LbsModel& model, VertexSelection selection);

/// Low level: writes the rest shape v-hat = v0 + B phi + E psi of the
/// selected vertices to `out_rest` (size(selection) x 3, row-major). Params,
/// model and selection must be valid.
void rest_shape_into(const LbsModel& model, const ModelParameters& params,
                     VertexSelection selection, double* out_rest, int threads = 1);

/// Low level: skins precomputed rest vertices. `rest_vertices` holds the rest
/// shape of *every* vertex ((N, 3) row-major, e.g. from rest_shape() for the
/// same identity and expression), so a caller tracking a fixed identity pays
/// for the identity blend once. Results are bit-identical to
/// skin_vertices_into() for the same parameters.
void skin_rest_shape_into(const LbsModel& model, const KinematicState& state,
                          const double* rest_vertices, VertexSelection selection,
                          double* out_vertices, int threads = 1);

/// Low level: the identity-shaped rest position v0 + B phi (no expression) of each selected
/// vertex, written to its own row of `identity_rest` ((N, 3) row-major, N = every vertex of the
/// model; other rows are left as they are). The skinning below can read them back instead of
/// blending the identity again: a caller that tracks a person whose identity is fixed
/// pays for the blend (150 components for the face) once.
void identity_rest_into(const LbsModel& model, const ModelParameters& params, VertexSelection selection,
                        double* identity_rest);

/// Low level: writes the posed selected vertices to `out_vertices`
/// (size(selection) x 3, row-major). `state` comes from forward_kinematics()
/// for the same params. The model and the selection must be valid. `identity_rest`, if
/// given, holds identity_rest_into()'s rows for params.identity for every selected vertex
/// (the result is the same to the bit).
void skin_vertices_into(const LbsModel& model, const KinematicState& state,
                        const ModelParameters& params, VertexSelection selection,
                        double* out_vertices, int threads = 1, const double* identity_rest = nullptr);

/// Which identity and expression columns skin_vertices_with_jacobian_into() fills: the
/// first `identity` identity columns (-1: all of them) and the expression columns if
/// `expression`. A fit that holds the identity, or frees only its leading components, then
/// does not pay for the whole identity block (150 wide for the face) on every vertex.
struct JacobianColumns {
  int identity = -1;
  bool expression = true;
};

/// Low level: as above and also the Jacobian into `out_jacobian`
/// (size(selection) x 3 x P, row-major). Every entry is written except the identity and
/// expression columns `columns` leaves out, which are left as they were. `state` must have
/// derivatives. `identity_rest` as for skin_vertices_into().
void skin_vertices_with_jacobian_into(const LbsModel& model, const KinematicState& state,
                                      const ModelParameters& params, VertexSelection selection,
                                      double* out_vertices, double* out_jacobian,
                                      int threads = 1, const JacobianColumns& columns = {},
                                      const double* identity_rest = nullptr);

/// Low level: as skin_vertices_with_jacobian_into(), but the Jacobian holds only `columns`
/// (ascending parameter indices): (size(selection) x 3 x columns.size()), every entry written.
/// Only the asked pose columns of each vertex's joint chain, the asked identity and expression
/// columns and the asked translation columns are formed: a cost that needs one limb's chain and
/// the shape does not pay for the whole parameter vector per vertex. Positions are those of
/// skin_vertices_into(), bit for bit.
void skin_vertices_with_column_jacobian_into(const LbsModel& model, const KinematicState& state,
                                             const ModelParameters& params, VertexSelection selection,
                                             const std::vector<int>& columns, double* out_vertices,
                                             double* out_jacobian, const double* identity_rest = nullptr);

/// Rest shape v-hat of the selected vertices, (n, 3). Validates params and ids.
RowMatrixX3d rest_shape(const LbsModel& model, const ModelParameters& params,
                        VertexSelection selection = VertexSelection::all(), int threads = 1);

/// Posed vertices, (n, 3). Validates params and ids.
RowMatrixX3d posed_vertices(const LbsModel& model, const ModelParameters& params,
                            VertexSelection selection = VertexSelection::all(), int threads = 1);

struct PosedVerticesWithJacobian {
  RowMatrixX3d vertices;  // (n, 3)
  RowMatrixXd jacobian;   // (3n, P): row 3i + r is d v_i[r] / d params
};

/// Posed vertices and their Jacobian. Validates params and ids.
PosedVerticesWithJacobian posed_vertices_with_jacobian(
    const LbsModel& model, const ModelParameters& params,
    VertexSelection selection = VertexSelection::all(), int threads = 1);

}  // namespace tc
