// Tracking's offline refinement (METHOD.md 5, `totalcapture track --refine`): one solve over a
// window of consecutive frames of one person, every frame's keypoint, flow and prior terms
// together with acceleration and jerk terms on the body's keypoints and surface vertices (and
// acceleration on the hands', face's and expressions' parameters), banded in time as momentum's
// sequence solver is; the identity is shared, held at the given one.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "model/frank_model.h"
#include "solver/fit_options.h"
#include "solver/frank_fit.h"
#include "solver/track_frame.h"
#include "solver/track_options.h"

namespace tc {

/// One frame of the window: its keypoints, its flow targets (from the frame before; empty for
/// the first) and where the tracker left it.
struct RefineFrame {
  std::vector<FrankKeypointSet> sets;
  FlowObservations flow;
  Eigen::VectorXd start;
  Eigen::VectorXd seen_at;  // where the flow's vertices were seen (the tracked frame before); empty: start
};

struct RefineReport {
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0, seconds = 0.0;
  int residual_blocks = 0, parameters = 0;
  std::string termination;
};

/// The refined parameters of every frame (identity blocks: `identity`'s). Frames are
/// `seconds_per_frame` apart. Throws std::invalid_argument on bad input or options.
std::vector<Eigen::VectorXd> refine_window(const std::shared_ptr<const FrankModel>& model,
                                           const std::vector<RefineFrame>& frames, const Eigen::VectorXd& identity,
                                           double seconds_per_frame, const FrankFitOptions& fit,
                                           const TrackOptions& track, RefineReport* report);

}  // namespace tc
