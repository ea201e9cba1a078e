#include "render/pinhole_camera.h"

#include <Eigen/LU>

#include <cmath>
#include <stdexcept>

namespace tc {

void check_pinhole_view(const PinholeView& view, const std::string& name) {
  const PinholeCamera& c = view.camera;
  const bool finite = c.rotation.allFinite() && c.translation.allFinite() && std::isfinite(c.fx) &&
                      std::isfinite(c.fy) && std::isfinite(c.cx) && std::isfinite(c.cy) && std::isfinite(c.skew);
  if (!finite) throw std::invalid_argument(name + ": non-finite rotation, translation or intrinsics");
  if (!(c.fx > 0) || !(c.fy > 0)) throw std::invalid_argument(name + ": focal lengths fx, fy must be > 0");
  if ((c.rotation.transpose() * c.rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      c.rotation.determinant() < 0) {
    throw std::invalid_argument(name + ": rotation is not a rotation (R^T R != I or det < 0)");
  }
  if (view.width < 1 || view.height < 1 || view.width > kMaxImageSide || view.height > kMaxImageSide) {
    throw std::invalid_argument(name + ": width and height must be in [1, " + std::to_string(kMaxImageSide) +
                                "], got " + std::to_string(view.width) + " x " + std::to_string(view.height));
  }
}

PinholeCamera grid_camera(const PinholeCamera& c, int downscale) {
  const double s = 1.0 / downscale;
  PinholeCamera g = c;
  g.fx = c.fx * s;
  g.fy = c.fy * s;
  g.skew = c.skew * s;
  g.cx = (c.cx + 0.5) * s - 0.5;
  g.cy = (c.cy + 0.5) * s - 0.5;
  return g;
}

}  // namespace tc
