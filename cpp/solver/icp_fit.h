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
#include "pointcloud/point_cloud.h"
#include "solver/frank_fit.h"

namespace tc {

struct IcpOptions {
  int searches = 3;                  // correspondence searches (outer iterations)
  int lm_iterations = 3;             // LM iterations after each search (6 x 6 fitted no better)
  double start_distance_m = 0.10;    // rejection threshold of the first search...
  double end_distance_m = 0.02;      // ...shrinking geometrically to this one
  double max_normal_angle_deg = 50;  // model vs cloud normal
  bool reject_boundary = true;       // drop pairs whose cloud point is on a boundary
  int max_model_points = 2500;       // visible model vertices used per search (even stride)
  /// Reverse pairs: up to this many per search (0 = off), cloud points each to its nearest
  /// model vertex, so that data the model does not reach yet (a loose shirt, a skirt) pulls
  /// the surface too; the same rejections apply. The cloud points are one per voxel of
  /// `reverse_voxel_m` (the one nearest its centre); the pairs that pass are thinned by an even
  /// stride if there are more.
  int reverse_points = 4000;
  double reverse_voxel_m = 0.03;
  double sigma_m = 0.01;             // a point-to-plane residual of one sigma costs 1/2
  RobustLoss loss = RobustLoss::kCauchy;
  double loss_scale_sigmas = 2.0;
  // Per part (body, face, left hand, right hand): vertices mostly of that part.
  // Hands: their 21 keypoints pin them better than a depth sensor at 2 m does.
  std::array<double, FrankModel::kNumParts> part_weights{{1.0, 1.0, 0.0, 0.0}};
  double stop_parameter_change = 1e-4;  // stop when no parameter moves more than this (after the schedule)
  /// Free during ICP: every block the keypoint fit freed (default: 40%
  /// closer to the clothed surface on 4 studio frames, against 36% for the
  /// body's blocks alone), or only the body's (translation, pose, identity).
  bool body_only = false;
  /// Keep the hands' keypoint fit during ICP (their 21 keypoints each pin them
  /// far better than depth at 2 m, and freeing them lets fingers flip between
  /// minima from one cloud to the next).
  bool hold_hands = true;
  NormalOptions normals;             // for clouds without normals
  CloudPreparation preparation;      // crop to the keypoints, subsample huge clouds
};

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

/// The keypoint fit, then ICP against `cloud` (prepared by prepare_cloud: a
/// cloud that cannot be used leaves the keypoint fit, with a warning).
/// Throws std::invalid_argument (bad options, non-finite points) and
/// FitError (the keypoint fit's).
FrameResult fit_frank_icp(std::shared_ptr<const FrankModel> model, const std::vector<FrankKeypointSet>& sets,
                          const Eigen::VectorXd& initial, const FrankFitOptions& options,
                          const PointCloud& cloud, const IcpOptions& icp, IcpReport* report);

}  // namespace tc
