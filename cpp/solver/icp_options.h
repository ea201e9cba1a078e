// Options of ICP after the keypoint fit (METHOD.md section 3, E_icp; docs/icp.md).
#pragma once

#include <array>

#include "costs/robust_loss.h"
#include "pointcloud/cloud_preparation.h"
#include "pointcloud/normal_estimation.h"
#include "util/option_list.h"

namespace tc {

/// ICP's weight per part (body, face, left hand, right hand), for vertices mostly of that part.
using PartWeights = std::array<double, 4>;

#define TC_ICP_SCHEDULE_OPTIONS(X)                                                                         \
  X(int, searches, 3, "Correspondence searches (outer ICP iterations).")                                  \
  X(int, lm_iterations, 3, "Levenberg-Marquardt iterations after each search.")                           \
  X(double, start_distance_m, 0.10, "Rejection distance of the first search, metres...")                 \
  X(double, end_distance_m, 0.02, "...shrinking geometrically to this one at the last search, metres.")  \
  X(double, stop_parameter_change, 1e-4,                                                                  \
    "After the schedule, stop when no parameter moves more than this between searches.")

#define TC_ICP_MATCHING_OPTIONS(X)                                                                         \
  X(double, max_normal_angle_deg, 50.0, "Largest angle between model and cloud normal of a pair, degrees.") \
  X(bool, reject_boundary, true, "Drop pairs whose cloud point lies on a depth edge or a hole's rim.")     \
  X(int, max_model_points, 2500, "Visible model vertices queried per search (an even stride).")           \
  X(int, reverse_points, 4000,                                                                            \
    "Cloud-to-model pairs per search, so that data the model does not reach yet (a loose shirt) "        \
    "pulls the surface too (0: off).")                                                                    \
  X(double, reverse_voxel_m, 0.03, "The reverse pairs' cloud points: one per voxel of this side, metres.") \
  X(int, normal_neighbours, NormalOptions{}.neighbours, "Neighbours of the normal estimate, for clouds without normals.") \
  X(double, boundary_ratio, NormalOptions{}.boundary_ratio,                                               \
    "A cloud point is on a boundary when its neighbours' centroid lies this fraction of their mean "     \
    "distance off it.")

#define TC_ICP_WEIGHT_OPTIONS(X)                                                                           \
  X(double, sigma_m, 0.01, "Expected point-to-plane residual (sensor noise and clothing), metres.")      \
  X(RobustLoss, loss, RobustLoss::kCauchy, "Robust loss of the point-to-plane terms: none, huber or cauchy.") \
  X(double, loss_scale_sigmas, 2.0, "Scale of that loss, in sigma_m.")                                    \
  X(PartWeights, part_weights, (PartWeights{{1.0, 1.0, 0.0, 0.0}}),                                       \
    "Weight of body, face, left hand and right hand vertices (the hands' keypoints pin them better "     \
    "than depth at 2 m).")                                                                                \
  X(bool, body_only, false, "Free only translation, body pose and body identity during ICP.")            \
  X(bool, hold_hands, true,                                                                               \
    "Keep the hands' keypoint fit during ICP (fingers would flip between minima from cloud to cloud).")

#define TC_ICP_CLOUD_OPTIONS(X)                                                                            \
  X(double, crop_margin_m, CloudPreparation{}.crop_margin_m,                                              \
    "Keep cloud points within the keypoints' box grown by this, metres.")                                \
  X(double, plane_distance_m, CloudPreparation{}.plane_distance_m,                                        \
    "Points this close to the floor plane (RANSAC) are dropped, metres.")                                \
  X(int, max_cloud_points, CloudPreparation{}.max_points, "Larger clouds are subsampled evenly, with a warning.")

/// Every ICP option, grouped by concern: X-lists above, bound to Python as totalcapture.IcpOptions.
struct IcpOptions {
  TC_ICP_SCHEDULE_OPTIONS(TC_DECLARE_OPTION)
  TC_ICP_MATCHING_OPTIONS(TC_DECLARE_OPTION)
  TC_ICP_WEIGHT_OPTIONS(TC_DECLARE_OPTION)
  TC_ICP_CLOUD_OPTIONS(TC_DECLARE_OPTION)

  NormalOptions normals() const {
    NormalOptions n;
    n.neighbours = normal_neighbours;
    n.boundary_ratio = boundary_ratio;
    return n;
  }
  CloudPreparation preparation() const {
    CloudPreparation p;
    p.crop_margin_m = crop_margin_m;
    p.plane_distance_m = plane_distance_m;
    p.max_points = max_cloud_points;
    return p;
  }
};

/// Refuses options ICP cannot run with; std::invalid_argument naming the option.
void check_icp_options(const IcpOptions& options);

}  // namespace tc
