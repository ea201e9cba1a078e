#include "render/visibility.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "render/vertex_normals.h"

namespace tc {
namespace {

void require(bool ok, const char* option, const char* rule) {
  if (!ok) throw std::invalid_argument(std::string(option) + ": " + rule);
}

/// A vertex's tangent plane seen through the grid: along the ray of grid pixel (a, b) it lies at
/// inverse depth w(a, b) = (n . d(a, b)) / (n . x), affine in (a, b) since d = K^-1 (a, b, 1).
struct TangentPlane {
  double wa, wb, w0;
  double at(double a, double b) const { return wa * a + wb * b + w0; }
};

/// The verdict of one vertex against the buffer; its pixel and depth on the way.
class VertexTests {
 public:
  VertexTests(const DepthBuffer& buffer, const VisibilityOptions& options)
      : buffer_(buffer), camera_(buffer.view().camera), grid_(buffer.grid()), options_(options) {
    const int s = buffer.downscale();
    footprint_ = s / std::min(camera_.fx, camera_.fy);
    // A boundary within rim_px has a pixel centre beyond it within about one grid pixel more.
    window_ = options.rim_px > 0 ? options.rim_px / s + 1.0 : -1.0;
    u_max_ = buffer.view().width - 1 - options.image_margin_px;
    v_max_ = buffer.view().height - 1 - options.image_margin_px;
  }

  VertexSight judge(const Eigen::Vector3d& vertex, const Eigen::Vector3d& normal, Eigen::Vector2d* pixel,
                    double* depth) const {
    const Eigen::Vector3d x = camera_.rotation * vertex + camera_.translation;
    *depth = x[2];
    if (!(x[2] > buffer_.near_m())) return VertexSight::kBehind;
    const double iz = 1.0 / x[2];
    *pixel = Eigen::Vector2d((camera_.fx * x[0] + camera_.skew * x[1]) * iz + camera_.cx, camera_.fy * x[1] * iz + camera_.cy);
    const double m = options_.image_margin_px;
    if (!((*pixel)[0] >= m && (*pixel)[0] <= u_max_ && (*pixel)[1] >= m && (*pixel)[1] <= v_max_)) {
      return VertexSight::kOutside;
    }
    // c - v = -R^T x in the world, so n . (c - v) = -(R n) . x; a zero normal faces nowhere.
    const double length = normal.norm();
    const Eigen::Vector3d n = camera_.rotation * normal / length;
    if (!(length > 0) || !(-n.dot(x) > options_.min_facing_cos * x.norm())) return VertexSight::kFacingAway;
    const TangentPlane plane = tangent_plane(x, n);
    const double gu = (grid_.fx * x[0] + grid_.skew * x[1]) * iz + grid_.cx, gv = grid_.fy * x[1] * iz + grid_.cy;
    if (hidden(gu, gv, x[2], plane)) return VertexSight::kHidden;
    return on_rim(gu, gv, plane) ? VertexSight::kRim : VertexSight::kSeen;
  }

 private:
  TangentPlane tangent_plane(const Eigen::Vector3d& x, const Eigen::Vector3d& n) const {
    const double k = n.dot(x);
    const double along_b = (n[1] - n[0] * grid_.skew / grid_.fx) / grid_.fy;  // d = (a', b', 1), b' = (b - c_y) / f_y
    return {n[0] / grid_.fx / k, along_b / k, (n[2] - n[0] * grid_.cx / grid_.fx - along_b * grid_.cy) / k};
  }

  /// Whether the z-buffer at the vertex's grid pixel lies off the vertex, carried to the pixel's
  /// centre along its tangent plane, by more than the tolerance.
  bool hidden(double gu, double gv, double z, const TangentPlane& plane) const {
    const int a = static_cast<int>(std::lround(gu)), b = static_cast<int>(std::lround(gv));
    const double w = plane.at(a, b);
    const double expected = w > 0 ? 1.0 / w : z;
    const double tolerance = options_.depth_tolerance_m + options_.depth_tolerance_pixels * z * footprint_;
    return !(std::abs(buffer_.depth(a, b) - expected) <= tolerance);
  }

  /// Whether a grid pixel near (gu, gv) holds no surface, or one off the vertex's tangent plane by
  /// more than depth_jump_m in depth: |w_plane - w| > J w w_plane.
  bool on_rim(double gu, double gv, const TangentPlane& plane) const {
    if (window_ < 0) return false;
    const double jump = options_.depth_jump_m;
    const int x0 = std::max(0, static_cast<int>(std::ceil(gu - window_)));
    const int x1 = std::min(buffer_.width() - 1, static_cast<int>(std::floor(gu + window_)));
    const int y0 = std::max(0, static_cast<int>(std::ceil(gv - window_)));
    const int y1 = std::min(buffer_.height() - 1, static_cast<int>(std::floor(gv + window_)));
    const DepthBuffer::Window& drawn = buffer_.window();  // outside it, background
    if (x0 < drawn.x0 || x1 >= drawn.x1 || y0 < drawn.y0 || y1 >= drawn.y1) return true;
    for (int b = y0; b <= y1; ++b) {
      const float* row = buffer_.inverse_depth_row(x0, b);
      for (int a = x0; a <= x1; ++a) {
        const double w = row[a - x0];  // 0 on background
        const double expected = plane.at(a, b);
        if (!(w > 0) || !(expected > 0) || std::abs(expected - w) > jump * w * expected) return true;
      }
    }
    return false;
  }

  const DepthBuffer& buffer_;
  const PinholeCamera& camera_;
  const PinholeCamera& grid_;
  const VisibilityOptions& options_;
  double footprint_, window_, u_max_, v_max_;
};

void check_normals(const Eigen::Ref<const RowMatrixX3d>& normals, Eigen::Index n) {
  if (normals.rows() != n) {
    throw std::invalid_argument("normals: expected " + std::to_string(n) + " rows (one per vertex), got " +
                                std::to_string(normals.rows()));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!normals.row(i).allFinite()) throw std::invalid_argument("normals: row " + std::to_string(i) + " is not finite");
  }
}

}  // namespace

void check_visibility_options(const VisibilityOptions& o) {
  require(o.downscale >= 1 && o.downscale <= 256, "downscale", "must be in [1, 256]");
  require(o.near_m > 0 && std::isfinite(o.near_m), "near_m", "must be finite and > 0 (metres)");
  require(o.image_margin_px >= 0 && std::isfinite(o.image_margin_px), "image_margin_px", "must be finite and >= 0");
  require(o.min_facing_cos >= -1 && o.min_facing_cos < 1, "min_facing_cos", "must be in [-1, 1)");
  require(o.depth_tolerance_m >= 0 && std::isfinite(o.depth_tolerance_m), "depth_tolerance_m", "must be finite and >= 0");
  require(o.depth_tolerance_pixels >= 0 && std::isfinite(o.depth_tolerance_pixels), "depth_tolerance_pixels",
          "must be finite and >= 0");
  require(o.rim_px >= 0 && o.rim_px <= 64, "rim_px", "must be in [0, 64] (pixels)");
  require(o.depth_jump_m > 0 && std::isfinite(o.depth_jump_m), "depth_jump_m", "must be finite and > 0 (metres)");
}

const char* vertex_sight_name(VertexSight sight) {
  switch (sight) {
    case VertexSight::kSeen: return "seen";
    case VertexSight::kBehind: return "behind";
    case VertexSight::kOutside: return "outside";
    case VertexSight::kFacingAway: return "facing_away";
    case VertexSight::kHidden: return "hidden";
    case VertexSight::kRim: return "rim";
  }
  return "unknown";
}

VisibleVertices visible_vertices(const DepthBuffer& buffer, const Eigen::Ref<const RowMatrixX3d>& vertices,
                                 const Eigen::Ref<const RowMatrixX3d>& normals, const VisibilityOptions& options) {
  check_visibility_options(options);
  check_normals(normals, vertices.rows());
  const VertexTests tests(buffer, options);
  VisibleVertices out;
  out.sight.resize(static_cast<std::size_t>(vertices.rows()));
  for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
    const Eigen::Vector3d v = vertices.row(i).transpose();
    if (!v.allFinite()) throw std::invalid_argument("vertices: row " + std::to_string(i) + " is not finite");
    Eigen::Vector2d pixel;
    double depth;
    const VertexSight sight = tests.judge(v, normals.row(i).transpose(), &pixel, &depth);
    out.sight[static_cast<std::size_t>(i)] = sight;
    if (sight != VertexSight::kSeen) continue;
    out.ids.push_back(static_cast<std::int32_t>(i));
    out.pixels.push_back(pixel);
    out.depths.push_back(depth);
  }
  return out;
}

VisibleVertices visible_vertices(const Eigen::Ref<const RowMatrixX3d>& vertices,
                                 const Eigen::Ref<const RowMatrixX3i>& faces,
                                 const Eigen::Ref<const RowMatrixX3d>& normals, const PinholeView& view,
                                 const VisibilityOptions& options) {
  check_visibility_options(options);
  DepthBuffer buffer(view, options.downscale, options.near_m, options.cull_back_faces);
  buffer.render(vertices, faces);  // checks vertices and faces
  if (normals.rows() == 0) return visible_vertices(buffer, vertices, vertex_normals(vertices, faces), options);
  return visible_vertices(buffer, vertices, normals, options);
}

}  // namespace tc
