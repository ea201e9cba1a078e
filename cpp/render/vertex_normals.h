// Vertex normals of a triangle mesh: the area-weighted mean of the normals of the faces around
// each vertex, n_v = normalise(sum_f (b_f - a_f) x (c_f - a_f)), pointing outwards for faces wound
// counter-clockwise seen from outside. Zero for a vertex in no face or only in degenerate ones.
#pragma once

#include "render/depth_buffer.h"

namespace tc {

/// (N, 3) unit normals (or zero rows) of `vertices` (N, 3) under `faces` (F, 3); the caller has
/// checked the face ids.
RowMatrixX3d vertex_normals(const Eigen::Ref<const RowMatrixX3d>& vertices, const Eigen::Ref<const RowMatrixX3i>& faces);

}  // namespace tc
