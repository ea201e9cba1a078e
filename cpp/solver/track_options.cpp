#include "solver/track_options.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "util/option_check.h"

namespace tc {
namespace {

const OptionCheck checks("TrackOptions");

void at_least(int v, int least, const char* name) {
  if (v < least) checks.refuse(name, "an integer >= " + std::to_string(least), std::to_string(v));
}

void odd_window(int v, const char* name) {
  if (v < 3 || v % 2 == 0) throw std::invalid_argument(std::string("OpticalFlowOptions.") + name + ": expected an odd size >= 3");
}

}  // namespace

void check_optical_flow_options(const OpticalFlowOptions& o) {
  if (o.method != "lk" && o.method != "dis" && o.method != "rlof") {
    throw std::invalid_argument("OpticalFlowOptions.method: expected lk, dis or rlof, got \"" + o.method + "\"");
  }
  if (o.dis_preset != "ultrafast" && o.dis_preset != "fast" && o.dis_preset != "medium") {
    throw std::invalid_argument("OpticalFlowOptions.dis_preset: expected ultrafast, fast or medium, got \"" + o.dis_preset + "\"");
  }
  if (!(o.fb_threshold_px > 0) || !std::isfinite(o.fb_threshold_px)) {
    throw std::invalid_argument("OpticalFlowOptions.fb_threshold_px: must be finite and > 0");
  }
  if (!(o.downscale >= 1.0) || !std::isfinite(o.downscale)) throw std::invalid_argument("OpticalFlowOptions.downscale: must be >= 1");
  if (!(o.min_correlation >= -1.0 && o.min_correlation <= 1.0)) {
    throw std::invalid_argument("OpticalFlowOptions.min_correlation: must be in [-1, 1]");
  }
  if (!(o.min_texture >= 0.0) || !(o.roi_margin_px >= 0.0)) {
    throw std::invalid_argument("OpticalFlowOptions.min_texture, roi_margin_px: must be >= 0");
  }
  odd_window(o.lk_window_px, "lk_window_px");
  odd_window(o.texture_window_px, "texture_window_px");
  odd_window(o.correlation_window_px, "correlation_window_px");
  if (o.lk_levels < 0 || o.lk_levels > 8) throw std::invalid_argument("OpticalFlowOptions.lk_levels: must be in 0..8");
  if (o.lk_iterations < 1) throw std::invalid_argument("OpticalFlowOptions.lk_iterations: must be >= 1");
}

void check_image_input_options(const ImageInputOptions& o) {
  if (o.size_tolerance_px < 0 || !(o.rate_tolerance >= 0.0)) {
    throw std::invalid_argument("ImageInputOptions.size_tolerance_px, rate_tolerance: must be >= 0");
  }
}

void check_track_options(const TrackOptions& o) {
  check_optical_flow_options(o.optical_flow);
  check_image_input_options(o.image_input);
  checks.positive(o.flow_sigma_px, "flow_sigma_px");
  checks.non_negative(o.flow_sigma_mm, "flow_sigma_mm");
  checks.positive(o.flow_points_per_view, "flow_points_per_view");
  checks.positive(o.flow_loss_scale_sigmas, "flow_loss_scale_sigmas");
  checks.positive(o.flow_cell_px, "flow_cell_px");
  check_visibility_options(o.visibility);
  checks.non_negative(o.acceleration_pose_sigma, "acceleration_pose_sigma");
  checks.non_negative(o.acceleration_translation_sigma, "acceleration_translation_sigma");
  checks.non_negative(o.acceleration_expression_sigma, "acceleration_expression_sigma");
  at_least(o.identity_frames, 0, "identity_frames");
  at_least(o.max_gap_frames, 1, "max_gap_frames");
  at_least(o.refine_window, 3, "refine_window");
  at_least(o.refine_overlap, 0, "refine_overlap");
  if (o.refine_overlap >= o.refine_window) {
    checks.refuse("refine_overlap", "an integer < refine_window (" + std::to_string(o.refine_window) + ")",
           std::to_string(o.refine_overlap));
  }
  checks.positive(o.refine_joint_acceleration_sigma, "refine_joint_acceleration_sigma");
  checks.positive(o.refine_joint_jerk_sigma, "refine_joint_jerk_sigma");
  checks.positive(o.refine_vertex_acceleration_sigma, "refine_vertex_acceleration_sigma");
  at_least(o.refine_vertices, 0, "refine_vertices");
  checks.positive(o.refine_vertex_points_per_frame, "refine_vertex_points_per_frame");
  at_least(o.refine_iterations, 1, "refine_iterations");
}

}  // namespace tc
