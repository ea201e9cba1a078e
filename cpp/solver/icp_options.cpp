#include "solver/icp_options.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tc {
namespace {

std::string text(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

[[noreturn]] void refuse(const char* name, const std::string& range, const std::string& value) {
  throw std::invalid_argument(std::string("IcpOptions.") + name + ": expected " + range + ", got " + value);
}

void positive(double v, const char* name) {
  if (!(v > 0) || !std::isfinite(v)) refuse(name, "a finite number > 0", text(v));
}

void non_negative(double v, const char* name) {
  if (!(v >= 0) || !std::isfinite(v)) refuse(name, "a finite number >= 0", text(v));
}

void count(int v, int lo, int hi, const char* name) {
  if (v < lo || v > hi) refuse(name, "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", std::to_string(v));
}

void check_schedule(const IcpOptions& o) {
  count(o.searches, 1, 100, "searches");
  count(o.lm_iterations, 1, 1000, "lm_iterations");
  positive(o.start_distance_m, "start_distance_m");
  positive(o.end_distance_m, "end_distance_m");
  if (o.end_distance_m > o.start_distance_m) {
    refuse("end_distance_m", "at most start_distance_m (" + text(o.start_distance_m) + ")", text(o.end_distance_m));
  }
  non_negative(o.stop_parameter_change, "stop_parameter_change");
}

// Neighbours of a normal estimate: beyond this the k-nearest search costs minutes and the normal
// blurs over the body.
constexpr int kMaxNormalNeighbours = 100;

void check_matching(const IcpOptions& o) {
  if (!(o.max_normal_angle_deg > 0 && o.max_normal_angle_deg <= 180)) {
    refuse("max_normal_angle_deg", "degrees in (0, 180]", text(o.max_normal_angle_deg));
  }
  count(o.max_model_points, 1, 10000000, "max_model_points");
  count(o.reverse_points, 0, 10000000, "reverse_points");
  if (!(o.reverse_voxel_m >= 0.001) || !std::isfinite(o.reverse_voxel_m)) {
    refuse("reverse_voxel_m", "metres >= 0.001", text(o.reverse_voxel_m));
  }
  count(o.normal_neighbours, 3, kMaxNormalNeighbours, "normal_neighbours");
  non_negative(o.boundary_ratio, "boundary_ratio");
}

void check_weights(const IcpOptions& o) {
  positive(o.sigma_m, "sigma_m");
  positive(o.loss_scale_sigmas, "loss_scale_sigmas");
  for (double w : o.part_weights) {
    if (!(w >= 0) || !std::isfinite(w)) refuse("part_weights", "four finite weights >= 0", text(w));
  }
}

void check_cloud(const IcpOptions& o) {
  non_negative(o.crop_margin_m, "crop_margin_m");
  positive(o.plane_distance_m, "plane_distance_m");
  count(o.max_cloud_points, 1, 100000000, "max_cloud_points");
}

}  // namespace

void check_icp_options(const IcpOptions& o) {
  check_schedule(o);
  check_matching(o);
  check_weights(o);
  check_cloud(o);
}

}  // namespace tc
