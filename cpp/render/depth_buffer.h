// A z-buffer of a triangle mesh in one pinhole camera: per pixel of the image at 1/downscale
// resolution, the camera-frame depth of the nearest surface through the pixel centre and the
// triangle it belongs to.
//
// - Coverage: pixel centres are tested against edge functions in fixed point (8 fractional bits,
//   exact in 64-bit integers), with a tie rule on each edge that is antisymmetric in its
//   direction: a pixel centre on an edge that two triangles share is drawn by exactly one of
//   them (no cracks, no double draw). Both windings are drawn unless back faces are culled
//   (exact for a closed mesh wound outwards, as the front surface hides the back one anyway, and
//   half the work).
// - Near plane: triangles are clipped in camera space at z = near (Sutherland-Hodgman, the new
//   corners on a shared edge computed alike for both triangles, so clipped meshes stay
//   watertight), and against a guard band kGuardPixels outside the image, so that projected
//   corners stay within the fixed-point range; nothing is dropped but what lies wholly outside.
// - Depth: 1/z is affine in the image, so it is interpolated linearly between the (unsnapped)
//   corners: the depth of the triangle's plane along the pixel centre's ray, stored as float 1/z.
// - Deterministic: the nearest surface wins, an exact tie goes to the smaller triangle id, so the
//   result does not depend on the order triangles are drawn in.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include "render/pinhole_camera.h"

namespace tc {

using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

class DepthBuffer {
 public:
  /// Grid pixels beyond the image's border up to which triangles are kept unclipped.
  static constexpr double kGuardPixels = 4096.0;

  /// An empty z-buffer of `view`'s image rasterised on a ceil(width / downscale) x
  /// ceil(height / downscale) grid, clipping at camera depth near_m (metres). cull_back_faces:
  /// draw only the triangles whose corners run counter-clockwise seen from the camera (the front
  /// of an outward-wound mesh). Throws std::invalid_argument naming "camera", "downscale" or "near_m".
  DepthBuffer(const PinholeView& view, int downscale, double near_m, bool cull_back_faces = false);

  /// Clears the buffer and draws every triangle of the mesh (vertices (N, 3) world metres, faces
  /// (F, 3) vertex ids). Throws std::invalid_argument naming "vertices" or "faces". Storage is kept
  /// between calls.
  void render(const Eigen::Ref<const RowMatrixX3d>& vertices, const Eigen::Ref<const RowMatrixX3i>& faces);

  /// Size of the grid (pixels at 1/downscale resolution).
  int width() const { return width_; }
  int height() const { return height_; }
  int downscale() const { return downscale_; }
  bool culls_back_faces() const { return cull_back_faces_; }
  double near_m() const { return near_; }
  const PinholeView& view() const { return view_; }
  /// Projects world points into grid pixel coordinates (grid_camera of pinhole_camera.h).
  const PinholeCamera& grid() const { return grid_; }

  /// 1 / depth at grid pixel (x, y); 0 where no surface (or outside the grid).
  float inverse_depth(int x, int y) const {
    return in_window(x, y) ? inverse_depth_[index(x, y)] : 0.0f;
  }
  /// Depth (metres) at grid pixel (x, y); +inf where no surface.
  double depth(int x, int y) const {
    const float w = inverse_depth(x, y);
    return w > 0 ? 1.0 / w : std::numeric_limits<double>::infinity();
  }
  /// The 1 / depth of row y from column x on, for (x, y) inside window() (unchecked).
  const float* inverse_depth_row(int x, int y) const { return inverse_depth_.data() + index(x, y); }
  /// Triangle (face row) at grid pixel (x, y); -1 where no surface.
  std::int32_t triangle(int x, int y) const { return in_window(x, y) ? triangle_[index(x, y)] : -1; }

  /// The grid pixels [x0, x1) x [y0, y1) the mesh may cover; every pixel outside is empty.
  struct Window {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  };
  const Window& window() const { return window_; }

 private:
  struct GridPoint {
    double u, v, inverse_depth;
  };
  class InverseDepthPlane;

  bool in_window(int x, int y) const { return x >= window_.x0 && x < window_.x1 && y >= window_.y0 && y < window_.y1; }
  std::size_t index(int x, int y) const {
    return static_cast<std::size_t>(y - window_.y0) * static_cast<std::size_t>(window_.x1 - window_.x0) +
           static_cast<std::size_t>(x - window_.x0);
  }
  GridPoint project(const Eigen::Vector3d& x) const;
  unsigned outside_mask(const Eigen::Vector3d& x) const;
  void transform(const Eigen::Ref<const RowMatrixX3d>& vertices);
  void place_window(const Eigen::Ref<const RowMatrixX3i>& faces);
  void draw_clipped(const std::array<Eigen::Vector3d, 3>& corners, unsigned planes, std::int32_t id);
  void draw(const GridPoint& a, const GridPoint& b, const GridPoint& c, std::int32_t id);

  PinholeView view_;
  PinholeCamera grid_;
  int downscale_, width_, height_;
  double near_;
  bool cull_back_faces_;
  std::array<Eigen::Vector4d, 5> planes_;  // n . x + d >= 0 inside: the near plane, then the guard band's four
  Window window_;
  std::vector<float> inverse_depth_;
  std::vector<std::int32_t> triangle_;
  // Per vertex of the last render: camera-frame position, clip planes it is outside of, grid point.
  std::vector<Eigen::Vector3d> camera_points_;
  std::vector<unsigned> outside_;
  std::vector<GridPoint> grid_points_;
};

}  // namespace tc
