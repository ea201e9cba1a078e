// A small but complete stitched model (tc::FrankModel) for the solver tests, built in code as
// model/builder/frank_builder.py stitches the real one: a 22-joint body with the rig's joint
// names in an A-pose (elbows bent), a face riding on neck_01 and two 16-joint hands on the
// wrists, each part in its own rest frame (gamma) and cut from the body's own mesh (tubes around
// the bones), with seam rings, attachment skinning, a blending matrix over three rings, Frank's
// parameter blocks, keypoint conventions (group, torso, joints, extent) and the joint limits of
// model/joint_limits.py. Every joint keypoint is the centroid of a ring around its joint, so it
// sits exactly on the joint at any pose and identity.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "model/frank_model.h"
#include "solver/frank_fit.h"

namespace tc_test {

constexpr const char* kBodyKeypoints = "body15";       // group body, torso: neck, shoulders, mid-hip, hips
constexpr const char* kLeftHandKeypoints = "hand21_left";
constexpr const char* kRightHandKeypoints = "hand21_right";
constexpr const char* kFaceKeypoints = "face12";

/// Deterministic; about 1000 unified vertices, 183 parameters. Every part's rest frame is shifted
/// from the body's; the hands' are also turned by `hand_frame_turn_deg` (the real model's are
/// not: the closed-form start writes the fingers' turns in the body's axes).
tc::FrankModel make_small_frank(double hand_frame_turn_deg = 0.0);
/// One shared, finalized instance (hand frames not turned).
std::shared_ptr<const tc::FrankModel> small_frank();

/// The model's keypoints of `convention` at `params`, every one seen: noiseless fit input.
tc::FrankKeypointSet keypoints_at(const tc::FrankModel& model, const std::string& convention,
                                  const Eigen::VectorXd& params);
/// Body, both hands and face.
std::vector<tc::FrankKeypointSet> all_keypoints_at(const tc::FrankModel& model, const Eigen::VectorXd& params);

/// A plausible person: every pose component (in its joint-limit frame) uniform within the
/// limits and within +-spread rad, the root turned by `root` (angle-axis), identities ~ N(0,
/// 0.5^2), expressions in [0.1, 0.9], the given translation.
Eigen::VectorXd plausible_params(const tc::FrankModel& model, std::uint32_t seed, double spread,
                                 const Eigen::Vector3d& root, const Eigen::Vector3d& translation);

/// Positions (n, 3) of point ids at `params`.
tc::RowMatrixX3d points_at(const tc::FrankModel& model, const Eigen::VectorXd& params,
                           const std::vector<std::int32_t>& ids);
/// The unified skin vertices (the body's, ids 0..N_body-1) at `params`.
tc::RowMatrixX3d skin_at(const tc::FrankModel& model, const Eigen::VectorXd& params);

/// Index of a joint of the body, by name.
int body_joint(const tc::FrankModel& model, const std::string& name);

}  // namespace tc_test
