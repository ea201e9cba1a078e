#include "solver/icp_options.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "util/option_check.h"

namespace tc {
namespace {

const OptionCheck checks("IcpOptions");

void count(int v, int lo, int hi, const char* name) {
  if (v < lo || v > hi) checks.refuse(name, "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", std::to_string(v));
}

void check_schedule(const IcpOptions& o) {
  count(o.searches, 1, 100, "searches");
  count(o.lm_iterations, 1, 1000, "lm_iterations");
  checks.positive(o.start_distance_m, "start_distance_m");
  checks.positive(o.end_distance_m, "end_distance_m");
  if (o.end_distance_m > o.start_distance_m) {
    checks.refuse("end_distance_m", "at most start_distance_m (" + OptionCheck::text(o.start_distance_m) + ")", OptionCheck::text(o.end_distance_m));
  }
  checks.non_negative(o.stop_parameter_change, "stop_parameter_change");
}

// Neighbours of a normal estimate: beyond this the k-nearest search costs minutes and the normal
// blurs over the body.
constexpr int kMaxNormalNeighbours = 100;

void check_matching(const IcpOptions& o) {
  if (!(o.max_normal_angle_deg > 0 && o.max_normal_angle_deg <= 180)) {
    checks.refuse("max_normal_angle_deg", "degrees in (0, 180]", OptionCheck::text(o.max_normal_angle_deg));
  }
  count(o.max_model_points, 1, 10000000, "max_model_points");
  count(o.reverse_points, 0, 10000000, "reverse_points");
  if (!(o.reverse_voxel_m >= 0.001) || !std::isfinite(o.reverse_voxel_m)) {
    checks.refuse("reverse_voxel_m", "metres >= 0.001", OptionCheck::text(o.reverse_voxel_m));
  }
  count(o.normal_neighbours, 3, kMaxNormalNeighbours, "normal_neighbours");
  checks.non_negative(o.boundary_ratio, "boundary_ratio");
}

void check_weights(const IcpOptions& o) {
  checks.positive(o.sigma_m, "sigma_m");
  checks.positive(o.loss_scale_sigmas, "loss_scale_sigmas");
  for (double w : o.part_weights) {
    if (!(w >= 0) || !std::isfinite(w)) checks.refuse("part_weights", "four finite weights >= 0", OptionCheck::text(w));
  }
}

void check_cloud(const IcpOptions& o) {
  checks.non_negative(o.crop_margin_m, "crop_margin_m");
  checks.positive(o.plane_distance_m, "plane_distance_m");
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
