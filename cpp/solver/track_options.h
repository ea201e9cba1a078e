// Options of tracking a sequence (METHOD.md 5, docs/tracking.md): the flow term, temporal
// smoothness, how a person's identity is learned and held, and the offline refinement. Bound to
// Python as totalcapture.TrackOptions. Rates are per second, so they hold at any frame rate.
#pragma once

#include <string>

#include "costs/robust_loss.h"
#include "render/visibility.h"
#include "util/option_list.h"

namespace tc {

#define TC_TRACK_FLOW_OPTIONS(X)                                                                           \
  X(bool, flow, true, "Use the image motion between frames (needs the capture's videos or images).")      \
  X(std::string, flow_method, "lk", "Optical flow: lk (pyramidal Lucas-Kanade at the visible vertices), dis (dense) or rlof.") \
  X(double, flow_sigma_px, 2.0, "Expected error of a flow target, pixels.")                                \
  X(double, flow_points_per_view, 100.0,                                                                   \
    "A view's flow term weighs like this many independent targets, however many it has (N targets: each weighted this / N).") \
  X(RobustLoss, flow_loss, RobustLoss::kCauchy, "Robust loss of the flow term: none, huber or cauchy.")    \
  X(double, flow_loss_scale_sigmas, 3.0, "Scale of that loss, in flow_sigma_px.")                          \
  X(double, flow_cell_px, 5.0, "At most one flow target per cell of this side, pixels (the vertex nearest its centre).") \
  X(double, flow_round_trip_px, 2.0, "A flow target is kept only if the backward flow returns within this, pixels.") \
  X(int, flow_window_px, 21, "Lucas-Kanade window side, pixels.")                                          \
  X(int, flow_levels, 3, "Pyramid levels of Lucas-Kanade.")                                                \
  X(double, flow_downscale, 1.0, "Images are scaled down by this before dense flow (>= 1).")

#define TC_TRACK_VISIBILITY_OPTIONS(X) \
  X(VisibilityOptions, visibility, {}, "Which vertices of the previous fit each camera sees (render/visibility.h).")

#define TC_TRACK_TEMPORAL_OPTIONS(X)                                                                       \
  X(double, acceleration_pose_sigma, 60.0,                                                                 \
    "Joint angle acceleration a frame may have against a constant-velocity prediction, rad/s^2 (0: off).") \
  X(double, acceleration_translation_sigma, 8.0, "The same for the root translation, m/s^2 (0: off).")     \
  X(double, acceleration_expression_sigma, 100.0, "The same for the expressions, 1/s^2 (0: off).")

#define TC_TRACK_IDENTITY_OPTIONS(X)                                                                       \
  X(int, identity_frames, 10, "A person's identity is refined over their first this many fitted frames, then held.") \
  X(int, max_gap_frames, 2, "A person seen again within this many frames is tracked on; after a longer gap, a cold start.")

#define TC_TRACK_REFINE_OPTIONS(X)                                                                         \
  X(int, refine_window, 60, "Frames solved together by the offline refinement.")                          \
  X(int, refine_overlap, 10, "Frames shared by neighbouring windows (their results are blended).")        \
  X(double, refine_joint_acceleration_sigma, 4.0, "Refinement: acceleration of a joint's position, m/s^2.") \
  X(double, refine_joint_jerk_sigma, 150.0, "Refinement: jerk of a joint's position, m/s^3.")              \
  X(double, refine_vertex_acceleration_sigma, 6.0, "Refinement: acceleration of a surface vertex, m/s^2.") \
  X(int, refine_vertices, 50, "Surface vertices the refinement's acceleration term follows (an even spread).") \
  X(double, refine_vertex_points_per_frame, 20.0,                                                          \
    "The vertices' acceleration weighs like this many independent points, however many there are (they move together).") \
  X(int, refine_iterations, 20, "Levenberg-Marquardt iterations of each refinement window.")

/// Every tracking option, grouped by concern (X-lists above).
struct TrackOptions {
  TC_TRACK_FLOW_OPTIONS(TC_DECLARE_OPTION)
  TC_TRACK_VISIBILITY_OPTIONS(TC_DECLARE_OPTION)
  TC_TRACK_TEMPORAL_OPTIONS(TC_DECLARE_OPTION)
  TC_TRACK_IDENTITY_OPTIONS(TC_DECLARE_OPTION)
  TC_TRACK_REFINE_OPTIONS(TC_DECLARE_OPTION)
};

/// Refuses options tracking cannot run with; std::invalid_argument naming the option.
void check_track_options(const TrackOptions& options);

}  // namespace tc
