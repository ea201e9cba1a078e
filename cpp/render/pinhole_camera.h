// The ideal pinhole camera shared by the flow term and the z-buffer: world -> camera
// x = R p + t (metres), then u = (f_x x_0 / x_2 + s x_1 / x_2 + c_x, f_y x_1 / x_2 + c_y) in pixels,
// origin at the centre of the top-left pixel (OpenCV). Lens distortion lives outside it.
#pragma once

#include <Eigen/Core>
#include <string>

namespace tc {

/// World -> camera x = R p + t (metres), pinhole intrinsics in pixels (the flow term's and the z-buffer's camera).
struct PinholeCamera {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double fx = 1.0, fy = 1.0, cx = 0.0, cy = 0.0, skew = 0.0;
};

/// A pinhole camera with the size of its image (full-resolution pixels).
struct PinholeView {
  PinholeCamera camera;
  int width = 0, height = 0;
};

/// Largest image side accepted (pixels): keeps the rasteriser's fixed-point arithmetic exact.
constexpr int kMaxImageSide = 32768;

/// Throws std::invalid_argument starting with `name`: non-finite values, focal lengths <= 0, a
/// rotation that is not one, an image side outside [1, kMaxImageSide].
void check_pinhole_view(const PinholeView& view, const std::string& name);

/// The camera of the image at 1/downscale resolution: grid pixel (i, j) covers full-resolution
/// pixels [s i - 1/2, s (i + 1) - 1/2) in x (and y alike), so u_grid = (u + 1/2) / s - 1/2.
PinholeCamera grid_camera(const PinholeCamera& camera, int downscale);

}  // namespace tc
