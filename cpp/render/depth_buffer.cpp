#include "render/depth_buffer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tc {
namespace {

constexpr int kSubpixelBits = 8;
constexpr double kSubpixel = 1 << kSubpixelBits;
constexpr std::int64_t kOne = std::int64_t{1} << kSubpixelBits;  // one grid pixel in fixed point
constexpr int kMaxDownscale = 256;
constexpr int kMaxPolygon = 3 + 5;  // a triangle clipped by five planes

/// round(x) for |x| < 2^30 by one truncation (std::llround is a library call): ties round up.
std::int64_t round_fixed(double x) {
  constexpr double kShift = 1073741824.0;  // 2^30: makes the argument positive, so truncation floors
  return static_cast<std::int64_t>(x + (0.5 + kShift)) - static_cast<std::int64_t>(kShift);
}

std::int64_t floor_div(std::int64_t a, std::int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
std::int64_t ceil_div(std::int64_t a, std::int64_t b) { return -floor_div(-a, b); }

/// Whether a pixel centre exactly on edge a -> b belongs to the triangle: true for one of the two
/// directions of every edge, so that of two triangles sharing it exactly one draws the pixel.
bool owns_edge(std::int64_t dx, std::int64_t dy) { return dy > 0 || (dy == 0 && dx < 0); }

double plane_value(const Eigen::Vector4d& plane, const Eigen::Vector3d& x) {
  return plane[0] * x[0] + plane[1] * x[1] + plane[2] * x[2] + plane[3];
}

/// Where segment p q crosses `plane`, computed from the lexicographically smaller end, so that the
/// two triangles sharing the segment get the same point to the bit.
Eigen::Vector3d crossing(const Eigen::Vector4d& plane, Eigen::Vector3d p, Eigen::Vector3d q) {
  if (std::lexicographical_compare(q.data(), q.data() + 3, p.data(), p.data() + 3)) std::swap(p, q);
  const double dp = plane_value(plane, p), dq = plane_value(plane, q);
  return p + (dp / (dp - dq)) * (q - p);
}

}  // namespace

/// 1/z over the image, affine through the three (unsnapped) corners, clamped to the corners' range
/// so that pixel centres the snapped triangle covers just outside the exact one stay sane.
class DepthBuffer::InverseDepthPlane {
 public:
  InverseDepthPlane(const GridPoint& p0, const GridPoint& p1, const GridPoint& p2) {
    const double du1 = p1.u - p0.u, dv1 = p1.v - p0.v, du2 = p2.u - p0.u, dv2 = p2.v - p0.v;
    const double dw1 = p1.inverse_depth - p0.inverse_depth, dw2 = p2.inverse_depth - p0.inverse_depth;
    const double area = du1 * dv2 - dv1 * du2;
    lo_ = std::min({p0.inverse_depth, p1.inverse_depth, p2.inverse_depth});
    hi_ = std::max({p0.inverse_depth, p1.inverse_depth, p2.inverse_depth});
    if (area != 0) {
      du_ = (dw1 * dv2 - dw2 * dv1) / area;
      dv_ = (dw2 * du1 - dw1 * du2) / area;
    }
    origin_u_ = p0.u;
    origin_v_ = p0.v;
    origin_w_ = p0.inverse_depth;
  }
  float at(double u, double v) const {
    const double w = origin_w_ + du_ * (u - origin_u_) + dv_ * (v - origin_v_);
    return static_cast<float>(std::clamp(w, lo_, hi_));
  }

 private:
  double du_ = 0, dv_ = 0, origin_u_, origin_v_, origin_w_, lo_, hi_;
};

DepthBuffer::DepthBuffer(const PinholeView& view, int downscale, double near_m, bool cull_back_faces)
    : view_(view), downscale_(downscale), near_(near_m), cull_back_faces_(cull_back_faces) {
  check_pinhole_view(view, "camera");
  if (downscale < 1 || downscale > kMaxDownscale) {
    throw std::invalid_argument("downscale: must be in [1, " + std::to_string(kMaxDownscale) + "], got " +
                                std::to_string(downscale));
  }
  if (!(near_m > 0) || !std::isfinite(near_m)) throw std::invalid_argument("near_m: must be finite and > 0 (metres)");
  grid_ = grid_camera(view.camera, downscale);
  width_ = (view.width + downscale - 1) / downscale;
  height_ = (view.height + downscale - 1) / downscale;
  // u >= -G  <=>  fx x + s y + (cx + G) z >= 0 for z > 0; likewise the other three sides.
  const double g = kGuardPixels;
  planes_[0] = Eigen::Vector4d(0, 0, 1, -near_m);
  planes_[1] = Eigen::Vector4d(grid_.fx, grid_.skew, grid_.cx + g, 0);
  planes_[2] = Eigen::Vector4d(-grid_.fx, -grid_.skew, width_ - 1 + g - grid_.cx, 0);
  planes_[3] = Eigen::Vector4d(0, grid_.fy, grid_.cy + g, 0);
  planes_[4] = Eigen::Vector4d(0, -grid_.fy, height_ - 1 + g - grid_.cy, 0);
}

DepthBuffer::GridPoint DepthBuffer::project(const Eigen::Vector3d& x) const {
  const double iz = 1.0 / x[2];
  return {(grid_.fx * x[0] + grid_.skew * x[1]) * iz + grid_.cx, grid_.fy * x[1] * iz + grid_.cy, iz};
}

unsigned DepthBuffer::outside_mask(const Eigen::Vector3d& x) const {
  unsigned mask = 0;
  for (std::size_t k = 0; k < planes_.size(); ++k) {
    if (!(plane_value(planes_[k], x) >= 0)) mask |= 1u << k;
  }
  return mask;
}

void DepthBuffer::transform(const Eigen::Ref<const RowMatrixX3d>& vertices) {
  const std::size_t n = static_cast<std::size_t>(vertices.rows());
  camera_points_.resize(n);
  outside_.resize(n);
  grid_points_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = vertices.row(static_cast<Eigen::Index>(i)).transpose();
    if (!p.allFinite()) throw std::invalid_argument("vertices: row " + std::to_string(i) + " is not finite");
    camera_points_[i] = view_.camera.rotation * p + view_.camera.translation;
    outside_[i] = outside_mask(camera_points_[i]);
    if (outside_[i] == 0) grid_points_[i] = project(camera_points_[i]);
  }
}

void DepthBuffer::place_window(const Eigen::Ref<const RowMatrixX3i>& faces) {
  double x0 = width_, y0 = height_, x1 = -1, y1 = -1;
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    const int a = faces(f, 0), b = faces(f, 1), c = faces(f, 2);
    if ((outside_[a] & outside_[b] & outside_[c]) != 0) continue;  // wholly outside one plane
    if ((outside_[a] | outside_[b] | outside_[c]) != 0) {          // clipped: may reach anywhere
      x0 = y0 = 0;
      x1 = width_;
      y1 = height_;
      break;
    }
    for (int v : {a, b, c}) {
      x0 = std::min(x0, grid_points_[v].u);
      x1 = std::max(x1, grid_points_[v].u);
      y0 = std::min(y0, grid_points_[v].v);
      y1 = std::max(y1, grid_points_[v].v);
    }
  }
  window_.x0 = static_cast<int>(std::clamp(std::floor(x0), 0.0, double(width_)));
  window_.y0 = static_cast<int>(std::clamp(std::floor(y0), 0.0, double(height_)));
  window_.x1 = static_cast<int>(std::clamp(std::ceil(x1) + 1, 0.0, double(width_)));
  window_.y1 = static_cast<int>(std::clamp(std::ceil(y1) + 1, 0.0, double(height_)));
  if (window_.x1 <= window_.x0 || window_.y1 <= window_.y0) window_ = Window{};
}

void DepthBuffer::render(const Eigen::Ref<const RowMatrixX3d>& vertices, const Eigen::Ref<const RowMatrixX3i>& faces) {
  const int n = static_cast<int>(vertices.rows());
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (faces(f, k) < 0 || faces(f, k) >= n) {
        throw std::invalid_argument("faces: row " + std::to_string(f) + " holds vertex id " +
                                    std::to_string(faces(f, k)) + ", outside [0, " + std::to_string(n) + ")");
      }
    }
  }
  transform(vertices);
  place_window(faces);
  const std::size_t pixels = static_cast<std::size_t>(window_.x1 - window_.x0) * (window_.y1 - window_.y0);
  inverse_depth_.assign(pixels, 0.0f);
  triangle_.assign(pixels, -1);
  if (pixels == 0) return;
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    const int a = faces(f, 0), b = faces(f, 1), c = faces(f, 2);
    const unsigned all = outside_[a] & outside_[b] & outside_[c], any = outside_[a] | outside_[b] | outside_[c];
    const std::int32_t id = static_cast<std::int32_t>(f);
    if (all != 0) continue;
    if (any == 0) {
      draw(grid_points_[a], grid_points_[b], grid_points_[c], id);
    } else {
      draw_clipped({camera_points_[a], camera_points_[b], camera_points_[c]}, any, id);
    }
  }
}

void DepthBuffer::draw_clipped(const std::array<Eigen::Vector3d, 3>& corners, unsigned planes, std::int32_t id) {
  std::array<Eigen::Vector3d, kMaxPolygon + 1> polygon, next;
  int n = 3;
  std::copy(corners.begin(), corners.end(), polygon.begin());
  for (std::size_t k = 0; k < planes_.size() && n >= 3; ++k) {
    if ((planes & (1u << k)) == 0) continue;
    int m = 0;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d& p = polygon[i];
      const Eigen::Vector3d& q = polygon[(i + 1) % n];
      const bool p_in = plane_value(planes_[k], p) >= 0, q_in = plane_value(planes_[k], q) >= 0;
      if (p_in) next[m++] = p;
      if (p_in != q_in) {
        next[m] = crossing(planes_[k], p, q);
        if (k == 0) next[m][2] = near_;  // on the near plane exactly
        ++m;
      }
    }
    std::swap(polygon, next);
    n = m;
  }
  if (n < 3) return;
  std::array<GridPoint, kMaxPolygon + 1> points;
  for (int i = 0; i < n; ++i) points[i] = project(polygon[i]);
  for (int i = 1; i + 1 < n; ++i) draw(points[0], points[i], points[i + 1], id);
}

void DepthBuffer::draw(const GridPoint& p0, const GridPoint& p1, const GridPoint& p2, std::int32_t id) {
  std::int64_t X[3] = {round_fixed(p0.u * kSubpixel), round_fixed(p1.u * kSubpixel), round_fixed(p2.u * kSubpixel)};
  std::int64_t Y[3] = {round_fixed(p0.v * kSubpixel), round_fixed(p1.v * kSubpixel), round_fixed(p2.v * kSubpixel)};
  std::int64_t area = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0]);
  // The grid's y points down: a triangle counter-clockwise seen from the camera has area < 0.
  if (area == 0 || (area > 0 && cull_back_faces_)) return;
  if (area < 0) {  // make it clockwise on screen, the orientation the edge functions expect
    std::swap(X[1], X[2]);
    std::swap(Y[1], Y[2]);
    area = -area;
  }
  const std::int64_t x_lo = std::max<std::int64_t>(window_.x0, ceil_div(std::min({X[0], X[1], X[2]}), kOne));
  const std::int64_t x_hi = std::min<std::int64_t>(window_.x1 - 1, floor_div(std::max({X[0], X[1], X[2]}), kOne));
  const std::int64_t y_lo = std::max<std::int64_t>(window_.y0, ceil_div(std::min({Y[0], Y[1], Y[2]}), kOne));
  const std::int64_t y_hi = std::min<std::int64_t>(window_.y1 - 1, floor_div(std::max({Y[0], Y[1], Y[2]}), kOne));
  if (x_lo > x_hi || y_lo > y_hi) return;
  // Edge k runs from corner k+1 to corner k+2 and weighs corner k: E_k(p) = d_x (p_y - a_y) - d_y (p_x - a_x).
  std::int64_t step_x[3], step_y[3], row[3], bias[3];
  for (int k = 0; k < 3; ++k) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    const std::int64_t dx = X[b] - X[a], dy = Y[b] - Y[a];
    step_x[k] = -dy * kOne;
    step_y[k] = dx * kOne;
    row[k] = dx * (y_lo * kOne - Y[a]) - dy * (x_lo * kOne - X[a]);
    bias[k] = owns_edge(dx, dy) ? 0 : -1;
  }
  const InverseDepthPlane plane(p0, p1, p2);
  for (std::int64_t y = y_lo; y <= y_hi; ++y) {
    std::int64_t e0 = row[0], e1 = row[1], e2 = row[2];
    std::size_t at = index(static_cast<int>(x_lo), static_cast<int>(y));
    for (std::int64_t x = x_lo; x <= x_hi; ++x, ++at) {
      if (((e0 + bias[0]) | (e1 + bias[1]) | (e2 + bias[2])) >= 0) {
        const float w = plane.at(static_cast<double>(x), static_cast<double>(y));
        float& stored = inverse_depth_[at];
        if (w > stored || (w == stored && id < triangle_[at])) {
          stored = w;
          triangle_[at] = id;
        }
      }
      e0 += step_x[0];
      e1 += step_x[1];
      e2 += step_x[2];
    }
    row[0] += step_y[0];
    row[1] += step_y[1];
    row[2] += step_y[2];
  }
}

}  // namespace tc
