#include "solver/icp_options.h"

#include <cmath>
#include <stdexcept>

namespace tc {

void check_icp_options(const IcpOptions& o) {
  if (o.searches < 1) throw std::invalid_argument("icp.searches: must be >= 1");
  if (o.lm_iterations < 1) throw std::invalid_argument("icp.lm_iterations: must be >= 1");
  if (!(o.start_distance_m > 0) || !(o.end_distance_m > 0) || o.end_distance_m > o.start_distance_m) {
    throw std::invalid_argument("icp distances: need 0 < end_distance_m <= start_distance_m");
  }
  if (!(o.max_normal_angle_deg > 0 && o.max_normal_angle_deg <= 180)) {
    throw std::invalid_argument("icp.max_normal_angle_deg: must be in (0, 180]");
  }
  if (o.max_model_points < 1) throw std::invalid_argument("icp.max_model_points: must be >= 1");
  if (o.reverse_points < 0) throw std::invalid_argument("icp.reverse_points: must be >= 0");
  if (!(o.reverse_voxel_m >= 0.001) || !std::isfinite(o.reverse_voxel_m)) {
    throw std::invalid_argument("icp.reverse_voxel_m: must be >= 0.001 (metres)");
  }
  if (!(o.plane_distance_m > 0) || !std::isfinite(o.plane_distance_m)) {
    throw std::invalid_argument("icp.plane_distance_m: must be finite and > 0");
  }
  if (!(o.sigma_m > 0)) throw std::invalid_argument("icp.sigma_m: must be > 0");
  for (double w : o.part_weights) {
    if (!(w >= 0) || !std::isfinite(w)) throw std::invalid_argument("icp.part_weights: must be finite and >= 0");
  }
}

}  // namespace tc
