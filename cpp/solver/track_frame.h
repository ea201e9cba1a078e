// Tracking one frame of a sequence (METHOD.md 5): the keypoint fit warm-started from the person's
// previous frame, with the image motion of every view (flow residuals on the vertices seen at the
// previous frame) and temporal smoothness (each joint angle, the root translation and the
// expressions near a constant-velocity prediction from the two previous frames). ICP joins when
// the frame has a point cloud. The identity is the caller's to hold (hold_identity).
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "costs/flow_error_function.h"
#include "model/frank_model.h"
#include "pointcloud/point_cloud.h"
#include "solver/fit_options.h"
#include "solver/frank_fit.h"
#include "solver/icp_fit.h"
#include "solver/track_options.h"

namespace tc {

/// Where the image motion took the vertices seen at the previous frame, per view.
struct FlowObservations {
  std::vector<PinholeCamera> cameras;
  std::vector<FlowPair> pairs;  // unified vertex ids; targets in ideal pinhole pixels; weights ignored
};

/// What a frame is tracked from.
struct TrackInput {
  Eigen::VectorXd previous;                       // the person's fit at the previous frame
  std::optional<Eigen::VectorXd> before_previous;  // and the one before (for the acceleration prior)
  double seconds_since_previous = 1.0 / 30.0;
  double seconds_before_previous = 1.0 / 30.0;    // between before_previous and previous
  bool hold_identity = true;
  FlowObservations flow;
};

/// Per view: flow targets used and their mean distance (pixels) at the start and the result.
struct FlowReport {
  std::vector<int> pairs;
  std::vector<double> start_px, final_px;
};

/// The flow residuals of `flow` added to `terms`, each view weighted to count like
/// flow_points_per_view targets with the view's spread (flow_sigma_px and flow_sigma_mm at the
/// median depth of its vertices posed at `seen_at`, the parameters they were seen at), grouped
/// by the parameters that move their vertices (one term per group: "flow_<key>"). Returns the
/// costs, for reporting.
std::vector<std::shared_ptr<FlowErrorFunction>> add_flow_terms(const std::shared_ptr<const FrankModel>& model,
                                                                const FlowObservations& flow, const TrackOptions& o,
                                                                const Eigen::VectorXd& seen_at, FrameTerms* terms);

/// Per view of `flow`, the spread of its targets in pixels (see add_flow_terms).
std::vector<double> flow_sigmas_px(const FrankModel& model, const FlowObservations& flow, const TrackOptions& o,
                                   const Eigen::VectorXd& seen_at);

/// Throws std::invalid_argument (bad input or options) and FitError (the keypoint fit's).
FrameResult track_frame(const std::shared_ptr<const FrankModel>& model, const std::vector<FrankKeypointSet>& sets,
                        const TrackInput& input, const FrankFitOptions& fit, const TrackOptions& track,
                        const PointCloud* cloud, IcpReport* icp_report, FlowReport* flow_report);

}  // namespace tc
