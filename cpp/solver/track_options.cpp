#include "solver/track_options.h"

#include <cmath>
#include <stdexcept>

namespace tc {
namespace {

void positive(double v, const char* name) {
  if (!(v > 0) || !std::isfinite(v)) throw std::invalid_argument(std::string("track.") + name + ": must be finite and > 0");
}

void non_negative(double v, const char* name) {
  if (!(v >= 0) || !std::isfinite(v)) throw std::invalid_argument(std::string("track.") + name + ": must be finite and >= 0");
}

void at_least(int v, int least, const char* name) {
  if (v < least) throw std::invalid_argument(std::string("track.") + name + ": must be >= " + std::to_string(least));
}

}  // namespace

void check_track_options(const TrackOptions& o) {
  if (o.flow_method != "lk" && o.flow_method != "dis" && o.flow_method != "rlof") {
    throw std::invalid_argument("track.flow_method: expected lk, dis or rlof, got \"" + o.flow_method + "\"");
  }
  positive(o.flow_sigma_px, "flow_sigma_px");
  positive(o.flow_points_per_view, "flow_points_per_view");
  positive(o.flow_loss_scale_sigmas, "flow_loss_scale_sigmas");
  positive(o.flow_cell_px, "flow_cell_px");
  positive(o.flow_round_trip_px, "flow_round_trip_px");
  at_least(o.flow_window_px, 3, "flow_window_px");
  at_least(o.flow_levels, 0, "flow_levels");
  if (!(o.flow_downscale >= 1.0) || !std::isfinite(o.flow_downscale)) {
    throw std::invalid_argument("track.flow_downscale: must be finite and >= 1");
  }
  check_visibility_options(o.visibility);
  non_negative(o.acceleration_pose_sigma, "acceleration_pose_sigma");
  non_negative(o.acceleration_translation_sigma, "acceleration_translation_sigma");
  non_negative(o.acceleration_expression_sigma, "acceleration_expression_sigma");
  at_least(o.identity_frames, 0, "identity_frames");
  at_least(o.max_gap_frames, 1, "max_gap_frames");
  at_least(o.refine_window, 3, "refine_window");
  at_least(o.refine_overlap, 0, "refine_overlap");
  if (o.refine_overlap >= o.refine_window) throw std::invalid_argument("track.refine_overlap: must be < refine_window");
  positive(o.refine_joint_acceleration_sigma, "refine_joint_acceleration_sigma");
  positive(o.refine_joint_jerk_sigma, "refine_joint_jerk_sigma");
  positive(o.refine_vertex_acceleration_sigma, "refine_vertex_acceleration_sigma");
  at_least(o.refine_vertices, 0, "refine_vertices");
  positive(o.refine_vertex_points_per_frame, "refine_vertex_points_per_frame");
  at_least(o.refine_iterations, 1, "refine_iterations");
}

}  // namespace tc
