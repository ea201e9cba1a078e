// What the per-frame fitter needs of a model besides posing its points (SkinnedPoints): its
// keypoint conventions (regressors over its points, with their group, torso and joints), joint
// limits per pose block, blocks found by name, the body's joint tree (the closed-form start
// aims its bones) and the mesh (ICP poses it and takes its normals). Frank (the stitched model)
// and Adam (one learned LBS model) are FitModels with the same pose block names: "body_pose",
// "face_pose", "left_hand_pose", "right_hand_pose", "expression", "translation".
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "model/lbs_model.h"
#include "model/skinned_points.h"

namespace tc {

class FitModel : public SkinnedPoints {
 public:
  // Keypoint regressors per convention, over mesh vertex ids (CSR), with the group (body, hands,
  // face) and the torso keypoints for the rigid start.
  struct KeypointConvention {
    std::string name, group;
    std::vector<std::int32_t> indptr, ids;
    std::vector<double> weights;
    std::vector<int> torso;
    double extent_lo = 0.0, extent_hi = 1e9;  // plausible spread (m): outside means wrong units
    std::vector<std::string> joints;          // per keypoint: rig joint, "tip:<finger>" or ""
    // Filled by the model's finalize() (model/keypoint_bones.h): keypoint pairs no pose changes the
    // distance of, their length at the mean identity and its spread over identities (m), the rest
    // keypoints.
    std::vector<std::pair<int, int>> bones;
    std::vector<double> bone_length, bone_spread;
    std::vector<Eigen::Vector3d> rest;
  };
  // Joint limits per pose block: frames (n,3,3) row-major, lower/upper (n,3), radians.
  struct BlockLimits {
    std::string block;
    std::vector<double> frames, lower, upper;
    /// Axis `a` of joint `j`'s limit frame (its column a).
    Eigen::Vector3d axis(std::size_t j, int a) const {
      return Eigen::Vector3d(frames[9 * j + a], frames[9 * j + 3 + a], frames[9 * j + 6 + a]);
    }
  };

  std::vector<KeypointConvention> keypoint_conventions;
  std::vector<BlockLimits> limits;

  const BlockLimits* limits_of(const std::string& block) const;  // nullptr: none in the model file
  const KeypointConvention* convention(const std::string& name) const;
  /// The block named `name`; throws std::invalid_argument when there is none.
  const ParameterBlock& block(const std::string& name) const;
  bool has_block(const std::string& name) const;

  /// A joint tree whose first block("body_pose").size / 3 joints are the body's, in that block's
  /// order, with their rest positions at the mean identity (the closed-form start aims them).
  virtual const LbsModel& skeleton() const = 0;
  virtual const std::vector<std::string>& skeleton_joint_names() const = 0;
  /// The joints of a pose block, in its order (3 parameters each); empty for other blocks.
  virtual std::vector<std::string> pose_block_joints(const std::string& block) const = 0;
  /// The mesh: vertices 0..num_mesh_vertices()-1 are points, mesh_faces() triangles over them.
  virtual int num_mesh_vertices() const = 0;
  virtual const RowMatrixX3i& mesh_faces() const = 0;
};

}  // namespace tc
