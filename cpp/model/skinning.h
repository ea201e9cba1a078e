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

/// Low level: writes the posed selected vertices to `out_vertices`
/// (size(selection) x 3, row-major). `state` comes from forward_kinematics()
/// for the same params. The model and the selection must be valid.
void skin_vertices_into(const LbsModel& model, const KinematicState& state,
                        const ModelParameters& params, VertexSelection selection,
                        double* out_vertices, int threads = 1);

/// Low level: as above and also the Jacobian into `out_jacobian`
/// (size(selection) x 3 x P, row-major; every entry is written). `state` must
/// have derivatives.
void skin_vertices_with_jacobian_into(const LbsModel& model, const KinematicState& state,
                                      const ModelParameters& params, VertexSelection selection,
                                      double* out_vertices, double* out_jacobian,
                                      int threads = 1);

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
