// Frank: body, face and hands stitched into one model with one parameter
// vector (docs/DESIGN.md "Frank"; python/totalcapture/model/frank_model.py is
// the numpy reference). Each part rides on a body joint a:
//   v = R_a (G_R (p - J_part_root(phi_part)) + delta) + c_a
// and the unified mesh is V_U = C [V_body; V_face; V_left_hand; V_right_hand].
//
// Points: ids 0..N_U-1 are unified vertices; ids N_U + s address source
// vertex s of the stacked parts directly (the seam term compares a body
// vertex with a part vertex).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "model/forward_kinematics.h"
#include "model/fit_model.h"
#include "model/lbs_model.h"

namespace tc {

enum class PartTarget { kPose, kIdentity, kExpression, kTranslation };

/// Entries [block.offset + block_offset, +count) of the parameter vector drive
/// entries [part_offset, +count) of the part's `target` vector.
struct ParameterMap {
  int block_offset = 0;  // absolute index into the full parameter vector
  int part = 0;          // index into FrankModel::parts
  PartTarget target = PartTarget::kPose;
  int part_offset = 0;
  int count = 0;
};

/// How a part rides on the body. A part vertex p (the part's own skinning, root unrotated) is
/// x = gamma_rotation (p - root) + offset in the body's rest frame relative to joint a =
/// body_joint, then skinned by body joints b with weights w_b (skin_*, CSR per part vertex):
///   v = sum_b w_b (R_b (x + J_a - J_b) + c_b).
/// Near the seam b runs over a and its parents with the weights of the body vertex the part
/// vertex covers, so the part's ring bends with the body's; elsewhere w = {a: 1}, a rigid ride.
/// Empty skin_* arrays: every vertex rides rigidly on a.
struct PartAttachment {
  int body_joint = 0;
  Eigen::Matrix3d gamma_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // delta
  std::vector<std::int32_t> skin_indptr, skin_joints;
  std::vector<double> skin_weights;
};

class FrankModel : public FitModel {
 public:
  static constexpr int kBody = 0;
  static constexpr int kNumParts = 4;  // body, face, left_hand, right_hand
  static constexpr int kMaxRideJoints = 8;  // body joints one part vertex may ride on (PartAttachment)

  std::array<LbsModel, kNumParts> parts;
  std::array<std::string, kNumParts> part_names{{"body", "face", "left_hand", "right_hand"}};
  std::array<std::vector<std::string>, kNumParts> joint_names;
  std::array<PartAttachment, kNumParts> attachments;  // [0] unused (the body)
  // C as CSR over unified vertices; sources index the stacked part vertices.
  std::vector<std::int32_t> blend_indptr, blend_sources;
  RowMatrixX3i faces;  // (F, 3) triangles over unified vertices
  std::vector<double> blend_weights;
  std::vector<ParameterBlock> parameter_blocks;
  // Seam correspondences: body vertex i and vertex j of part p are one point.
  struct Seam {
    int part = 1;
    std::int32_t body_vertex = 0, part_vertex = 0;
  };
  std::vector<Seam> seams;
  // Keypoint conventions and joint limits: FitModel's (over unified vertex ids).
  /// The seams as point ids (N_U + stacked source id) for the seam term.
  std::vector<std::pair<std::int32_t, std::int32_t>> seam_point_pairs() const;
  /// Whether every seam vertex of `part` rides on the body joints of its body vertex with that
  /// vertex's own skinning weights (PartAttachment): its ring then bends exactly as the body's,
  /// and with the identities fixed the seam gap barely moves with the pose.
  bool seam_rides_with_body(int part) const { return seam_rides_with_body_[part]; }
  std::vector<ParameterMap> maps;

  /// Call after filling the fields: checks them (std::invalid_argument naming
  /// the field) and precomputes the index tables and the conventions' bones.
  void finalize();

  int num_params() const override { return num_params_; }
  const std::vector<ParameterBlock>& blocks() const override { return parameter_blocks; }
  int num_points() const override { return num_unified() + num_sources(); }
  void evaluate(const double* params, const std::vector<std::int32_t>& point_ids,
                double* positions, double* jacobian) const override;

  std::vector<int> blocks_moving(const std::vector<std::int32_t>& point_ids) const override;
  void evaluate_columns(const double* params, const std::vector<std::int32_t>& point_ids,
                        const std::vector<int>& columns, double* positions, double* jacobian) const override;

  int num_unified() const { return static_cast<int>(blend_indptr.size()) - 1; }
  int num_sources() const { return source_offset_[kNumParts]; }
  int source_offset(int part) const { return source_offset_[part]; }
  /// Each part's parameters as driven by `params` (parts' own layout).
  std::array<ModelParameters, kNumParts> part_parameters(const double* params) const;
  // FitModel: the body part is the skeleton; the unified mesh is the mesh.
  const LbsModel& skeleton() const override { return parts[kBody]; }
  const std::vector<std::string>& skeleton_joint_names() const override { return joint_names[kBody]; }
  std::vector<std::string> pose_block_joints(const std::string& block) const override;
  int num_mesh_vertices() const override { return num_unified(); }
  const RowMatrixX3i& mesh_faces() const override { return faces; }

 private:
  /// Each keypoint convention's regressor, joints, torso and group against the model.
  void check_conventions() const;
  /// Forward kinematics of one part, reused while the part's pose, identity and translation stay
  /// the same on this thread: within one solver evaluation every residual block poses the model
  /// at the same parameters (FrameSolver evaluates them on the one parameter vector).
  const KinematicState& kinematics(int part, const ModelParameters& params, bool derivatives) const;
  /// The identity-shaped rest vertices v0 + B phi of one part ((N, 3), every vertex of the part),
  /// with at least the `local` ones filled in. They are kept on this thread while the part's
  /// identity stays the same: a tracked person's identity is fixed, so the blend (150 components
  /// for the face) runs once per vertex instead of at every evaluation and for every mesh.
  const double* identity_rest(int part, const ModelParameters& params, const std::vector<std::int32_t>& local) const;
  /// A fresh number per constructed, copied or finalized model: what the kinematics and
  /// identity-rest caches are keyed on (parts must not change after finalize()).
  struct InstanceId {
    InstanceId();
    InstanceId(const InstanceId&);
    InstanceId& operator=(const InstanceId&);
    std::uint64_t value;
  };
  InstanceId instance_;
  std::vector<int> body_depth_;  // joints above each body joint (its ancestor test on one chain)
  std::array<bool, kNumParts> seam_rides_with_body_{};
  int num_params_ = 0;
  std::array<int, kNumParts + 1> source_offset_{};
  // part_to_global_[part][c]: the full-vector index driving packed part
  // parameter c ([pose, identity, expression, translation]), or -1.
  std::array<std::vector<int>, kNumParts> part_to_global_;
};

/// Reads a stitched model (.tcm with kind "stitched"); throws ModelFileError
/// ("<file>: <field>: <what>").
FrankModel load_frank_model(const std::string& path);

}  // namespace tc
