#include "model/adam_model.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>
#include <string>

#include "model/keypoint_bones.h"
#include "model/skinning.h"

namespace tc {
namespace {

std::atomic<std::uint64_t> next_instance{1};

bool any_nonzero(const double* row, Eigen::Index n) {
  for (Eigen::Index i = 0; i < n; ++i) {
    if (row[i] != 0.0) return true;
  }
  return false;
}

/// The identity moves every vertex once it moves any joint (the root carries the whole mesh).
bool identity_moves_joints(const LbsModel& m) {
  return m.num_identity() > 0 && any_nonzero(m.identity_joint_basis.data(), m.identity_joint_basis.size());
}

}  // namespace

void AdamModel::finalize() {
  instance_ = next_instance++;
  lbs.validate();
  const int nj = lbs.num_joints(), n = lbs.num_vertices();
  if (static_cast<int>(joint_names.size()) != nj) {
    throw std::invalid_argument("joint_names: expected " + std::to_string(nj) + " names, got " +
                                std::to_string(joint_names.size()));
  }
  if (!expression_names.empty() && static_cast<int>(expression_names.size()) != lbs.num_expressions()) {
    throw std::invalid_argument("expression_names: expected " + std::to_string(lbs.num_expressions()) + " names");
  }
  constexpr int kNumPoseBlocks = sizeof(kPoseBlocks) / sizeof(kPoseBlocks[0]);
  if (static_cast<int>(pose_block_sizes.size()) != kNumPoseBlocks) {
    throw std::invalid_argument("pose_blocks: expected " + std::to_string(kNumPoseBlocks) + " joint counts");
  }
  blocks_.clear();
  std::vector<int> block_of_joint(nj, -1);
  int joint = 0;
  for (int b = 0; b < kNumPoseBlocks; ++b) {
    const int count = pose_block_sizes[b];
    if (count < 0 || joint + count > nj) throw std::invalid_argument("pose_blocks: joint counts do not tile the joints");
    if (count == 0) continue;
    for (int j = joint; j < joint + count; ++j) block_of_joint[j] = static_cast<int>(blocks_.size());
    blocks_.push_back(ParameterBlock{kPoseBlocks[b], 3 * joint, 3 * count});
    joint += count;
  }
  if (joint != nj) throw std::invalid_argument("pose_blocks: joint counts sum to " + std::to_string(joint) +
                                               ", not the " + std::to_string(nj) + " joints");
  if (std::string(kPoseBlocks[0]) != blocks_.front().name) throw std::invalid_argument("pose_blocks: no body joints");
  const int identity_block = lbs.num_identity() > 0 ? static_cast<int>(blocks_.size()) : -1;
  if (identity_block >= 0) blocks_.push_back(ParameterBlock{"identity", lbs.identity_offset(), lbs.num_identity()});
  const int expression_block = lbs.num_expressions() > 0 ? static_cast<int>(blocks_.size()) : -1;
  if (expression_block >= 0) {
    blocks_.push_back(ParameterBlock{"expression", lbs.expression_offset(), lbs.num_expressions()});
  }
  const int translation_block = static_cast<int>(blocks_.size());
  blocks_.push_back(ParameterBlock{"translation", lbs.translation_offset(), 3});
  if (static_cast<int>(vertex_part.size()) != n) {
    throw std::invalid_argument("vertex_part: expected one part per vertex (" + std::to_string(n) + ")");
  }
  for (std::int32_t p : vertex_part) {
    if (p < 0 || p > 3) throw std::invalid_argument("vertex_part: parts are 0 (body) .. 3 (right hand)");
  }
  if (skin_vertices < 0 || skin_vertices > n) throw std::invalid_argument("skin_vertices: outside [0, N]");
  // Which blocks move each vertex: the pose blocks of its joints' chains, the shapes where their
  // rows are not zero, the translation always.
  std::vector<std::uint64_t> joint_chain(nj, 0);
  for (int j = 0; j < nj; ++j) {
    joint_chain[j] = (std::uint64_t{1} << block_of_joint[j]) | (j > 0 ? joint_chain[lbs.parents[j]] : 0);
  }
  const bool identity_everywhere = identity_moves_joints(lbs);
  vertex_blocks_.assign(n, std::uint64_t{1} << translation_block);
  add_keypoint_points(joint_chain, identity_block, expression_block, translation_block);
  for (int i = 0; i < n; ++i) {
    std::uint64_t& bits = vertex_blocks_[i];
    for (int e = lbs.skin_indptr[i]; e < lbs.skin_indptr[i + 1]; ++e) {
      if (lbs.skin_weights[e] != 0.0) bits |= joint_chain[lbs.skin_joints[e]];
    }
    if (identity_block >= 0 && (identity_everywhere || any_nonzero(lbs.identity_basis.data() + 3 * i * lbs.num_identity(),
                                                                   3 * lbs.num_identity()))) {
      bits |= std::uint64_t{1} << identity_block;
    }
    if (expression_block >= 0 &&
        any_nonzero(lbs.expression_basis.data() + 3 * i * lbs.num_expressions(), 3 * lbs.num_expressions())) {
      bits |= std::uint64_t{1} << expression_block;
    }
  }
  measure_convention_bones(this, tree_parents(joint_names, lbs.parents));
}

void AdamModel::add_keypoint_points(const std::vector<std::uint64_t>& joint_chain, int identity_block,
                                    int expression_block, int translation_block) {
  keypoint_points_.clear();
  convention_first_point_.clear();
  for (const KeypointConvention& c : keypoint_conventions) {
    convention_first_point_.push_back(lbs.num_vertices() + static_cast<int>(keypoint_points_.size()));
    const int count = static_cast<int>(c.indptr.size()) - 1;
    if (count < 0 || c.indptr[0] != 0 || c.indptr.back() != static_cast<int>(c.ids.size()) ||
        c.weights.size() != c.ids.size()) {
      throw std::invalid_argument("keypoints." + c.name + ": not a CSR regressor");
    }
    for (std::int32_t id : c.ids) {
      if (id < 0 || id >= lbs.num_vertices()) throw std::invalid_argument("keypoints." + c.name + ".ids: outside the mesh");
    }
    for (int k = 0; k < count; ++k) {
      KeypointPoint p = keypoint_point(lbs, c.ids.data() + c.indptr[k], c.weights.data() + c.indptr[k],
                                       c.indptr[k + 1] - c.indptr[k]);
      std::uint64_t bits = std::uint64_t{1} << translation_block;
      for (int j : p.joints) bits |= joint_chain[j];
      if (identity_block >= 0 && lbs.num_identity() > 0) bits |= std::uint64_t{1} << identity_block;
      if (expression_block >= 0 && p.expression.size() > 0 && any_nonzero(p.expression.data(), p.expression.size())) {
        bits |= std::uint64_t{1} << expression_block;
      }
      vertex_blocks_.push_back(bits);
      keypoint_points_.push_back(std::move(p));
    }
  }
}

int AdamModel::keypoint_point_id(const std::string& convention, int k) const {
  for (std::size_t c = 0; c < keypoint_conventions.size(); ++c) {
    const KeypointConvention& conv = keypoint_conventions[c];
    if (conv.name != convention) continue;
    return k >= 0 && k < static_cast<int>(conv.indptr.size()) - 1 ? convention_first_point_[c] + k : -1;
  }
  return -1;
}

std::vector<std::string> AdamModel::pose_block_joints(const std::string& name) const {
  for (const ParameterBlock& b : blocks_) {
    if (b.name != name) continue;
    if (b.offset >= lbs.identity_offset()) return {};
    return std::vector<std::string>(joint_names.begin() + b.offset / 3, joint_names.begin() + (b.offset + b.size) / 3);
  }
  return {};
}

std::vector<int> AdamModel::blocks_moving(const std::vector<std::int32_t>& point_ids) const {
  std::uint64_t bits = 0;
  for (std::int32_t id : point_ids) {
    if (id >= 0 && id < num_points()) bits |= vertex_blocks_[id];
  }
  std::vector<int> out;
  for (std::size_t b = 0; b < blocks_.size(); ++b) {
    if (bits >> b & 1u) out.push_back(static_cast<int>(b));
  }
  return out;
}

const KinematicState& AdamModel::kinematics(const ModelParameters& params, bool derivatives,
                                            int identity_columns) const {
  struct Entry {
    std::uint64_t model = 0;
    bool derivatives = false;
    int identity_columns = 0;
    Eigen::VectorXd pose, identity;
    Eigen::Vector3d translation = Eigen::Vector3d::Zero();
    KinematicState state;
  };
  thread_local Entry e;
  const bool hit = e.model == instance_ && (!derivatives || (e.derivatives && e.identity_columns >= identity_columns)) &&
                   e.pose.size() == params.pose.size() &&
                   e.identity.size() == params.identity.size() && (e.pose.array() == params.pose.array()).all() &&
                   (e.identity.array() == params.identity.array()).all() && e.translation == params.translation;
  if (!hit) {
    e.model = 0;  // invalid until the new state is in (forward_kinematics may throw)
    e.state = forward_kinematics(lbs, params, derivatives, identity_columns);
    e.pose = params.pose;
    e.identity = params.identity;
    e.translation = params.translation;
    e.derivatives = derivatives;
    e.identity_columns = identity_columns;
    e.model = instance_;
  }
  return e.state;
}

const double* AdamModel::identity_rest(const ModelParameters& params, const std::vector<std::int32_t>& ids) const {
  struct Entry {
    std::uint64_t model = 0;
    Eigen::VectorXd identity;
    std::vector<double> rest;
    std::vector<std::uint32_t> stamp;  // == generation: the vertex's row holds this identity's rest
    std::uint32_t generation = 0;
  };
  thread_local Entry e;
  const std::size_t n = static_cast<std::size_t>(lbs.num_vertices());
  const bool same = e.model == instance_ && e.identity.size() == params.identity.size() &&
                    (e.identity.array() == params.identity.array()).all() && e.rest.size() == 3 * n;
  if (!same) {
    e.model = 0;
    e.rest.resize(3 * n);
    if (e.stamp.size() != n || e.generation == UINT32_MAX) {
      e.stamp.assign(n, 0);
      e.generation = 0;
    }
    ++e.generation;
    e.identity = params.identity;
    e.model = instance_;
  }
  thread_local std::vector<std::int32_t> stale;
  stale.clear();
  for (std::int32_t v : ids) {
    if (e.stamp[v] != e.generation) {
      e.stamp[v] = e.generation;  // once per vertex, however often `ids` repeats it
      stale.push_back(v);
    }
  }
  if (!stale.empty()) {
    e.model = 0;  // invalid until the rows are in
    identity_rest_into(lbs, params, VertexSelection::of(stale), e.rest.data());
    e.model = instance_;
  }
  return e.rest.data();
}

void AdamModel::check_points(const double* params, const std::vector<std::int32_t>& point_ids) const {
  for (std::size_t i = 0; i < point_ids.size(); ++i) {
    if (point_ids[i] < 0 || point_ids[i] >= num_points()) {
      throw std::invalid_argument("point_ids: id " + std::to_string(point_ids[i]) + " at position " +
                                  std::to_string(i) + " is outside [0, " + std::to_string(num_points()) + ")");
    }
  }
  for (int i = 0; i < num_params(); ++i) {
    if (!std::isfinite(params[i])) throw std::invalid_argument("params: non-finite value at index " + std::to_string(i));
  }
}

void AdamModel::evaluate(const double* params, const std::vector<std::int32_t>& point_ids, double* positions,
                         double* jacobian) const {
  std::vector<int> all(num_params());
  for (int c = 0; c < num_params(); ++c) all[c] = c;
  evaluate_columns(params, point_ids, all, positions, jacobian);
}

void AdamModel::evaluate_columns(const double* params, const std::vector<std::int32_t>& point_ids,
                                 const std::vector<int>& columns, double* positions, double* jacobian) const {
  check_points(params, point_ids);
  ModelParameters p;
  p.pose = Eigen::Map<const Eigen::VectorXd>(params + lbs.pose_offset(), 3 * lbs.num_joints());
  p.identity = Eigen::Map<const Eigen::VectorXd>(params + lbs.identity_offset(), lbs.num_identity());
  p.expression = Eigen::Map<const Eigen::VectorXd>(params + lbs.expression_offset(), lbs.num_expressions());
  p.translation = Eigen::Map<const Eigen::Vector3d>(params + lbs.translation_offset());
  const int nv = lbs.num_vertices();
  // Mesh vertices go through the skinning in one batch; keypoint points one by one.
  thread_local std::vector<std::int32_t> vertex_ids;
  thread_local std::vector<std::size_t> vertex_rows;
  vertex_ids.clear();
  vertex_rows.clear();
  for (std::size_t i = 0; i < point_ids.size(); ++i) {
    if (point_ids[i] < nv) {
      vertex_ids.push_back(point_ids[i]);
      vertex_rows.push_back(i);
    }
  }
  const bool all_vertices = vertex_ids.size() == point_ids.size();
  const double* rest = identity_rest(p, vertex_ids);
  int identity_columns = 0;  // the identity derivatives the asked columns need
  for (int c : columns) {
    const int k = c - lbs.identity_offset();
    if (k >= 0 && k < lbs.num_identity()) identity_columns = std::max(identity_columns, k + 1);
  }
  const KinematicState& state = kinematics(p, jacobian != nullptr, identity_columns);
  const std::size_t nc = columns.size();
  thread_local std::vector<double> vpos, vjac;
  double* pos_out = all_vertices ? positions : (vpos.resize(3 * vertex_ids.size()), vpos.data());
  double* jac_out = jacobian == nullptr ? nullptr
                    : all_vertices ? jacobian : (vjac.resize(3 * vertex_ids.size() * nc), vjac.data());
  const VertexSelection selection = VertexSelection::of(vertex_ids);
  if (!vertex_ids.empty()) {
    // Only the asked columns are formed (a cost on a finger needs that hand's chain, the shape and
    // the translation, not the whole parameter vector at every vertex).
    if (jacobian == nullptr) {
      skin_vertices_into(lbs, state, p, selection, pos_out, 1, rest);
    } else {
      skin_vertices_with_column_jacobian_into(lbs, state, p, selection, columns, pos_out, jac_out, rest);
    }
  }
  if (all_vertices) return;
  for (std::size_t r = 0; r < vertex_rows.size(); ++r) {
    std::copy(pos_out + 3 * r, pos_out + 3 * r + 3, positions + 3 * vertex_rows[r]);
    if (jacobian != nullptr) std::copy(jac_out + 3 * r * nc, jac_out + 3 * (r + 1) * nc, jacobian + 3 * vertex_rows[r] * nc);
  }
  thread_local std::vector<int> column_of;
  if (jacobian != nullptr) {
    column_of.assign(num_params(), -1);
    for (std::size_t c = 0; c < nc; ++c) column_of[columns[c]] = static_cast<int>(c);
  }
  for (std::size_t i = 0; i < point_ids.size(); ++i) {
    if (point_ids[i] < nv) continue;
    skin_keypoint_point(lbs, state, p, keypoint_points_[point_ids[i] - nv], column_of, static_cast<int>(nc),
                        positions + 3 * i, jacobian == nullptr ? nullptr : jacobian + 3 * i * nc);
  }
}

}  // namespace tc
