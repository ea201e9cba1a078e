// Adam: the unified model learned from Frank's fits (METHOD.md section 4). One linear blend
// skinning model (tc::LbsModel) over Frank's unified mesh: one joint tree (the body's joints, then
// the jaw and eyes under the head, then each hand's fingers under its wrist), one set of skinning
// weights, a mean shape with K_A identity components (PCA of registered people, clothes and hair
// included) and Frank's expression units. No parts, no seams.
//
// Its pose vector is cut into Frank's pose blocks, so that the fitter's stages, priors and joint
// limits name the same blocks for either model: [body_pose, face_pose, left_hand_pose,
// right_hand_pose] (the LBS model's pose, joint by joint), "identity", "expression",
// "translation" (docs/DESIGN.md "Adam").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "model/fit_model.h"
#include "model/forward_kinematics.h"
#include "model/keypoint_points.h"
#include "model/lbs_model.h"

namespace tc {

class AdamModel final : public FitModel {
 public:
  /// The pose blocks, in joint order: each takes the next joint_counts[i] joints.
  static constexpr const char* kPoseBlocks[] = {"body_pose", "face_pose", "left_hand_pose", "right_hand_pose"};

  LbsModel lbs;
  std::vector<std::string> joint_names;       // J
  std::vector<std::string> expression_names;  // E
  /// Joints of each pose block of kPoseBlocks (sum = J).
  std::vector<int> pose_block_sizes;
  /// Per mesh vertex: the part of Frank it came from (0 body, 1 face, 2 left hand, 3 right hand),
  /// which ICP weighs by (IcpOptions::part_weights).
  std::vector<std::int32_t> vertex_part;
  /// The first `skin_vertices` vertices are skin (ICP matches them); the others are the eyeballs,
  /// teeth and tongue.
  int skin_vertices = 0;

  /// Call after filling the fields (keypoint conventions included): checks them
  /// (std::invalid_argument naming the field) and precomputes the blocks, which of them move each
  /// point and each convention's keypoints as skinned points.
  void finalize();

  int num_params() const override { return lbs.num_params(); }
  const std::vector<ParameterBlock>& blocks() const override { return blocks_; }
  /// Points: the mesh vertices, then every keypoint of every convention as one skinned point
  /// (model/keypoint_points.h), in the order of keypoint_conventions.
  int num_points() const override { return lbs.num_vertices() + static_cast<int>(keypoint_points_.size()); }
  /// The point of keypoint `k` of `convention`, or -1.
  int keypoint_point_id(const std::string& convention, int k) const;
  void evaluate(const double* params, const std::vector<std::int32_t>& point_ids, double* positions,
                double* jacobian) const override;
  std::vector<int> blocks_moving(const std::vector<std::int32_t>& point_ids) const override;
  void evaluate_columns(const double* params, const std::vector<std::int32_t>& point_ids,
                        const std::vector<int>& columns, double* positions, double* jacobian) const override;

  const LbsModel& skeleton() const override { return lbs; }
  const std::vector<std::string>& skeleton_joint_names() const override { return joint_names; }
  std::vector<std::string> pose_block_joints(const std::string& block) const override;
  int num_mesh_vertices() const override { return lbs.num_vertices(); }
  const RowMatrixX3i& mesh_faces() const override { return lbs.faces; }

 private:
  /// Forward kinematics, reused on this thread while pose, identity and translation stay the same
  /// (every residual block of one solver evaluation poses the model at the same parameters).
  /// With derivatives, the identity's of the first `identity_columns` components at least.
  const KinematicState& kinematics(const ModelParameters& params, bool derivatives, int identity_columns) const;
  /// v0 + B phi of every vertex ((N, 3)), with at least `ids` filled in; kept on this thread while
  /// the identity stays the same (a tracked person's identity is held).
  const double* identity_rest(const ModelParameters& params, const std::vector<std::int32_t>& ids) const;
  void check_points(const double* params, const std::vector<std::int32_t>& point_ids) const;
  void add_keypoint_points(const std::vector<std::uint64_t>& joint_chain, int identity_block, int expression_block,
                           int translation_block);

  std::vector<ParameterBlock> blocks_;
  std::vector<std::uint64_t> vertex_blocks_;  // per point: bit b set when block b moves it
  std::vector<KeypointPoint> keypoint_points_;
  std::vector<int> convention_first_point_;   // per keypoint convention: its first point id
  std::uint64_t instance_ = 0;               // what this thread's caches are keyed on
};

/// Reads a learned model (.tcm with kind "learned"); throws ModelFileError ("<file>: <field>: <what>").
AdamModel load_adam_model(const std::string& path);

}  // namespace tc
