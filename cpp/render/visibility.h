// Which vertices of a mesh a camera sees, for sampling image motion at their projections
// (tracking, METHOD.md 5). A vertex v with camera-frame position x = R v + t, pixel u and normal n
// is seen when, in this order of the tests:
//   in front:   x_2 > near_m;
//   in image:   u lies image_margin_px or more inside the image's border;
//   facing:     n . (c - v) / |c - v| > min_facing_cos, c the camera centre;
//   not hidden: |z_v(p) - z(p)| <= depth_tolerance_m + depth_tolerance_pixels x_2 s / f, z(p) the
//               z-buffer's depth at the grid pixel p of u (1/s resolution, f = min(f_x, f_y)) and
//               z_v(p) the vertex's, carried to p's centre along its tangent plane;
//   off a rim:  every grid pixel whose centre lies within rim_px (full-resolution pixels, a square
//               window grown by one grid pixel) of u holds a surface within depth_jump_m (along
//               the pixel's ray) of the vertex's tangent plane: no background (the silhouette's
//               rim) and no occlusion edge, while a steep but smooth surface passes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "render/depth_buffer.h"
#include "render/pinhole_camera.h"
#include "util/option_list.h"

namespace tc {

#define TC_VISIBILITY_RASTER_OPTIONS(X)                                                                   \
  X(int, downscale, 2, "Rasterise the z-buffer at 1/downscale of the image's resolution (1: full).")     \
  X(double, near_m, 0.05,                                                                                 \
    "Near plane: triangles are clipped at this camera depth, nearer vertices are not seen, metres.")     \
  X(bool, cull_back_faces, true,                                                                          \
    "Rasterise only triangles wound counter-clockwise towards the camera: exact for a closed mesh wound " \
    "outwards (Frank), half the work; false for meshes of any winding.")

#define TC_VISIBILITY_TEST_OPTIONS(X)                                                                     \
  X(double, image_margin_px, 2.0, "A seen vertex projects at least this far inside the image's border, pixels.") \
  X(double, min_facing_cos, 0.2, "Smallest cosine between a seen vertex's normal and its direction to the camera.") \
  X(double, depth_tolerance_m, 0.005,                                                                      \
    "A seen vertex's depth (at its pixel's centre) lies within this of the z-buffer's, metres...")      \
  X(double, depth_tolerance_pixels, 0.5,                                                                   \
    "...plus this many pixel footprints of the raster (depth x downscale / focal length).")

#define TC_VISIBILITY_RIM_OPTIONS(X)                                                                      \
  X(double, rim_px, 3.0,                                                                                  \
    "No background and no depth jump within this distance of a seen vertex, full-resolution pixels "    \
    "(0: no rim test).")                                                                                 \
  X(double, depth_jump_m, 0.04,                                                                           \
    "Within rim_px, a surface this far off the vertex's tangent plane is an occlusion edge, metres.")

/// Options of visible_vertices, grouped by concern (X-lists above).
struct VisibilityOptions {
  TC_VISIBILITY_RASTER_OPTIONS(TC_DECLARE_OPTION)
  TC_VISIBILITY_TEST_OPTIONS(TC_DECLARE_OPTION)
  TC_VISIBILITY_RIM_OPTIONS(TC_DECLARE_OPTION)
};

/// Refuses options visibility cannot run with; std::invalid_argument naming the option.
void check_visibility_options(const VisibilityOptions& options);

/// Why a vertex is or is not seen: the first test of the header comment it fails.
enum class VertexSight : std::uint8_t { kSeen = 0, kBehind, kOutside, kFacingAway, kHidden, kRim };

/// Name of a VertexSight value ("seen", "behind", "outside", "facing_away", "hidden", "rim").
const char* vertex_sight_name(VertexSight sight);

struct VisibleVertices {
  std::vector<std::int32_t> ids;        // the seen vertices, ascending
  std::vector<Eigen::Vector2d> pixels;  // their ideal pinhole pixels (full resolution)
  std::vector<double> depths;           // their camera-frame depths x_2, metres
  std::vector<VertexSight> sight;       // (N,) every vertex's verdict
};

/// The vertices of the mesh (vertices (N, 3) world metres, faces (F, 3) vertex ids) that `view`
/// sees. normals (N, 3), or 0 rows to compute them from the faces (vertex_normals.h). Throws
/// std::invalid_argument naming "vertices", "faces", "normals", "camera" or the option.
VisibleVertices visible_vertices(const Eigen::Ref<const RowMatrixX3d>& vertices,
                                 const Eigen::Ref<const RowMatrixX3i>& faces,
                                 const Eigen::Ref<const RowMatrixX3d>& normals, const PinholeView& view,
                                 const VisibilityOptions& options = {});

/// The same tests against a z-buffer the caller rendered (and keeps) of these vertices: its
/// downscale, near plane and culling are used, the raster options are not.
VisibleVertices visible_vertices(const DepthBuffer& buffer, const Eigen::Ref<const RowMatrixX3d>& vertices,
                                 const Eigen::Ref<const RowMatrixX3d>& normals, const VisibilityOptions& options = {});

}  // namespace tc
