// ICP on top of the keypoint fit (METHOD.md section 3, E_icp): after the
// keypoint stages, alternate a correspondence search (each visible model
// vertex to its nearest cloud point, rejected when too far, when the normals
// disagree or when the point lies on the cloud's boundary) with a few LM
// steps of keypoints + point-to-plane + seams + priors, under a shrinking
// distance threshold, until the parameters stop moving. See docs/icp.md.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "pointcloud/cloud_preparation.h"
#include "pointcloud/normal_estimation.h"
#include "costs/point_to_plane_error_function.h"
#include "pointcloud/point_cloud.h"
#include "solver/fit_problem.h"
#include "solver/fit_stages.h"
#include "solver/frank_fit.h"
#include "solver/icp_options.h"

namespace tc {

struct IcpSearchReport {
  double threshold_m = 0.0;
  int candidates = 0;   // visible model vertices queried
  int pairs = 0;        // kept after rejection (both directions)
  int reverse_pairs = 0;  // of which cloud -> model
  double mean_distance_m = 0.0;  // |n^T (p - y)| over the pairs after the LM steps
  int iterations = 0;
};

struct IcpReport {
  bool applied = false;
  std::string skipped_reason;
  std::vector<std::string> warnings;  // from the cloud's preparation
  int points_in = 0, points_used = 0;
  double kd_tree_seconds = 0.0, query_seconds = 0.0, solve_seconds = 0.0;  // query: search, normals, rejection
  int normals_computed = 0;  // cloud normals estimated (on demand, for matched points only)
  std::vector<IcpSearchReport> searches;
};

/// The model ICP refines, as the searches see it.
struct IcpModel {
  std::shared_ptr<const FitModel> model;
  int skin = 0;                            // mesh vertices 0..skin-1 may pair (not eyes, teeth, tongue)
  std::vector<int> part;                   // per skin vertex: its part (IcpOptions::part_weights)
  /// Per skin vertex: the blocks that move it (bits) and the joint that moves it most; pairs with
  /// one signature share a point-to-plane term, which so spans one limb's chain of joints and
  /// keeps the problem block sparse.
  std::vector<std::uint64_t> signature;
};

/// A keypoint problem's final stage turned into ICP's: every block it frees (the identities too:
/// the surface tells girth), less what `icp` holds (the hands; all but the `body` blocks with
/// body_only), for lm_iterations, no rigid start.
void as_icp_problem(const IcpOptions& icp, const BodyBlocks& body, FitProblem* problem);

/// ICP from the keypoint fit `result` (problem: as_icp_problem's, its keypoint terms those of
/// `sets`): alternate searches (options.icp) and LM steps; the result with ICP's stages appended.
/// A cloud that cannot be used leaves `result`, with the reason in `report`.
FrameResult refine_with_icp(const IcpModel& model, const FitProblem& problem, const std::vector<KeypointSet>& sets,
                            const FrankFitOptions& options, const PointCloud& cloud, FrameResult result,
                            IcpReport* report);

/// The keypoint fit, then ICP against `cloud` with options.icp (prepared by prepare_cloud: a
/// cloud that cannot be used leaves the keypoint fit, with a warning).
/// `extra`: more terms on top of Frank's own, in the keypoint fit and the ICP stages alike.
/// Throws std::invalid_argument (bad options, non-finite points) and
/// FitError (the keypoint fit's).
FrameResult fit_frank_icp(std::shared_ptr<const FrankModel> model, const std::vector<FrankKeypointSet>& sets,
                          const Eigen::VectorXd& initial, const FrankFitOptions& options,
                          const PointCloud& cloud, IcpReport* report, const FrameTerms& extra = {});

}  // namespace tc
