// The linear blend skinning model of docs/DESIGN.md: a rest template, a
// joint tree, CSR skinning weights and linear identity / expression bases.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace tc {

static_assert(sizeof(int) == 4, "tc::LbsModel stores int32 indices as int");

using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Arrays of the model (sizes: N vertices, F faces, J joints, K identity
/// components, E expression units, nnz skinning weights).
struct LbsModel {
  RowMatrixX3d vertices;              // (N, 3) rest template v0
  RowMatrixX3i faces;                 // (F, 3) triangles, vertex ids
  Eigen::VectorXi parents;            // (J,)  parents[0] = -1, parents[j] < j
  RowMatrixX3d joints;                // (J, 3) rest joint positions J0
  Eigen::VectorXi skin_indptr;        // (N + 1,) CSR row starts
  Eigen::VectorXi skin_joints;        // (nnz,) joint of each weight
  Eigen::VectorXd skin_weights;       // (nnz,) weights, each row sums to 1
  RowMatrixXd identity_basis;         // (3N, K) = (N, 3, K) row-major
  RowMatrixXd identity_joint_basis;   // (3J, K) = (J, 3, K) row-major
  RowMatrixXd expression_basis;       // (3N, E) = (N, 3, E) row-major

  int num_vertices() const { return static_cast<int>(vertices.rows()); }
  int num_faces() const { return static_cast<int>(faces.rows()); }
  int num_joints() const { return static_cast<int>(parents.size()); }
  int num_identity() const { return static_cast<int>(identity_basis.cols()); }
  int num_expressions() const { return static_cast<int>(expression_basis.cols()); }
  /// P = 3J + K + E + 3, the length of the parameter vector.
  int num_params() const { return 3 * num_joints() + num_identity() + num_expressions() + 3; }

  // Offsets of each block inside the parameter vector
  // [pose (3J), identity (K), expression (E), translation (3)].
  int pose_offset() const { return 0; }
  int identity_offset() const { return 3 * num_joints(); }
  int expression_offset() const { return identity_offset() + num_identity(); }
  int translation_offset() const { return expression_offset() + num_expressions(); }

  /// Checks shapes, index ranges, the joint order, weight sums and finiteness.
  /// Throws std::invalid_argument whose message starts with the field name.
  void validate() const;
};

/// One set of model parameters. Owned copies: they are a few dozen numbers.
struct ModelParameters {
  Eigen::VectorXd pose;         // (3J,) angle-axis per joint, local to parent
  Eigen::VectorXd identity;     // (K,)
  Eigen::VectorXd expression;   // (E,)
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  /// All zeros: the rest pose of the mean identity.
  static ModelParameters zeros(const LbsModel& model);
  /// Splits a parameter vector laid out as [pose, identity, expression, translation].
  static ModelParameters from_vector(const LbsModel& model, const Eigen::VectorXd& packed);
  /// The parameter vector [pose, identity, expression, translation].
  Eigen::VectorXd to_vector() const;

  /// Throws std::invalid_argument naming the field on a wrong size or a
  /// non-finite value.
  void validate(const LbsModel& model) const;
};

}  // namespace tc
