// Options of tracking a sequence (METHOD.md 5, docs/tracking.md): the flow term, temporal
// smoothness, how a person's identity is learned and held, and the offline refinement. Bound to
// Python as totalcapture.TrackOptions. Rates are per second, so they hold at any frame rate.
#pragma once

#include <string>

#include "costs/robust_loss.h"
#include "render/visibility.h"
#include "util/option_list.h"

namespace tc {

// Optical flow at the vertices each camera saw (tracking/optical_flow.py; docs/tracking.md says
// why each default is what it is).
#define TC_OPTICAL_FLOW_METHOD_OPTIONS(X)                                                                  \
  X(std::string, method, "lk", "lk (pyramidal Lucas-Kanade at the points), dis (dense DIS, sampled at the points) or rlof.") \
  X(int, lk_window_px, 21, "Lucas-Kanade (and RLOF) window side, pixels (odd).")                          \
  X(int, lk_levels, 3, "Pyramid levels above the full image for LK and RLOF (0-8).")                      \
  X(int, lk_iterations, 30, "LK iterations per level (stops earlier under a 0.01 px step).")              \
  X(std::string, dis_preset, "medium", "DIS preset: ultrafast, fast or medium.")                          \
  X(double, downscale, 1.0, "DIS only: the dense field on the image shrunk by this factor (>= 1).")       \
  X(double, roi_margin_px, 96.0,                                                                           \
    "Flow on the box round the points grown by this, pixels (more than the largest motion plus the method's context; 0: the whole frame).")

#define TC_OPTICAL_FLOW_CHECK_OPTIONS(X)                                                                   \
  X(double, fb_threshold_px, 2.0, "A point is kept only if its flow forward and back lands within this of its start, pixels.") \
  X(double, min_correlation, 0.8,                                                                          \
    "Its patch round the target must correlate with its patch in the previous image by this (-1: no check): flow under an occluder stays put both ways.") \
  X(int, correlation_window_px, 15, "Side of the patches min_correlation compares, pixels (odd).")         \
  X(double, min_texture, 1.0,                                                                              \
    "Weakest gradient a point needs (RMS grey levels per pixel, the structure tensor's smaller eigenvalue): flat patches and edges are dropped.") \
  X(int, texture_window_px, 9, "Side of the window min_texture is measured over, pixels (odd).")

/// Every option of the optical flow (X-lists above); bound to Python as OpticalFlowOptions.
struct OpticalFlowOptions {
  TC_OPTICAL_FLOW_METHOD_OPTIONS(TC_DECLARE_OPTION)
  TC_OPTICAL_FLOW_CHECK_OPTIONS(TC_DECLARE_OPTION)
};

// The capture's pictures (tracking/camera_frames.py): what a view may differ by and still be used.
#define TC_IMAGE_INPUT_OPTIONS(X)                                                                          \
  X(int, size_tolerance_px, 16,                                                                            \
    "A video up to this many pixels off its calibration's image size (same orientation) is used as it is, with a warning (encoders pad to 16).") \
  X(double, rate_tolerance, 0.01, "A frame rate this fraction off the others' median or the detections' is warned about.")

struct ImageInputOptions {
  TC_IMAGE_INPUT_OPTIONS(TC_DECLARE_OPTION)
};

#define TC_TRACK_FLOW_OPTIONS(X)                                                                           \
  X(bool, flow, true, "Use the image motion between frames (needs the capture's videos or images).")      \
  X(double, flow_sigma_px, 2.0, "Expected error of a flow target from the flow itself, pixels.")           \
  X(double, flow_sigma_mm, 30.0,                                                                           \
    "Expected error of a flow target from the fitted surface lying off the person's (shape, clothes): mm at the view's median depth, added to flow_sigma_px in quadrature per view (0: off).") \
  X(double, flow_points_per_view, 100.0,                                                                   \
    "A view's flow term weighs like this many independent targets, however many it has (N targets: each weighted this / N).") \
  X(RobustLoss, flow_loss, RobustLoss::kCauchy, "Robust loss of the flow term: none, huber or cauchy.")    \
  X(double, flow_loss_scale_sigmas, 3.0, "Scale of that loss, in flow_sigma_px.")                          \
  X(double, flow_cell_px, 5.0, "At most one flow target per cell of this side, pixels (the vertex nearest its centre).") \
  X(OpticalFlowOptions, optical_flow, {}, "How the flow targets are measured in the images.")             \
  X(ImageInputOptions, image_input, {}, "What the capture's videos or image folders may differ by.")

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
  X(int, refine_iterations, 20, "Levenberg-Marquardt iterations of each refinement window.")              \
  X(bool, refine_identity, true,                                                                           \
    "The window's one identity is solved with its frames (every frame sees the same person); false: held at the tracker's.")

/// Every tracking option, grouped by concern (X-lists above).
struct TrackOptions {
  TC_TRACK_FLOW_OPTIONS(TC_DECLARE_OPTION)
  TC_TRACK_VISIBILITY_OPTIONS(TC_DECLARE_OPTION)
  TC_TRACK_TEMPORAL_OPTIONS(TC_DECLARE_OPTION)
  TC_TRACK_IDENTITY_OPTIONS(TC_DECLARE_OPTION)
  TC_TRACK_REFINE_OPTIONS(TC_DECLARE_OPTION)
};

/// Refuse options that cannot run; std::invalid_argument naming the option.
void check_optical_flow_options(const OpticalFlowOptions& options);
void check_image_input_options(const ImageInputOptions& options);
void check_track_options(const TrackOptions& options);

}  // namespace tc
