#include "model/frank_model.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>
#include <string>

#include "model/forward_kinematics.h"
#include "model/keypoint_bones.h"
#include "model/skinning.h"
#include "util/scratch_buffer.h"

namespace tc {
namespace {

int target_offset(const LbsModel& m, PartTarget t) {
  switch (t) {
    case PartTarget::kPose: return m.pose_offset();
    case PartTarget::kIdentity: return m.identity_offset();
    case PartTarget::kExpression: return m.expression_offset();
    case PartTarget::kTranslation: return m.translation_offset();
  }
  return 0;
}

int target_size(const LbsModel& m, PartTarget t) {
  switch (t) {
    case PartTarget::kPose: return 3 * m.num_joints();
    case PartTarget::kIdentity: return m.num_identity();
    case PartTarget::kExpression: return m.num_expressions();
    case PartTarget::kTranslation: return 3;
  }
  return 0;
}

}  // namespace

void FrankModel::check_conventions() const {
  for (const KeypointConvention& c : keypoint_conventions) {
    const std::string at = "keypoints." + c.name + ".";
    const int k = static_cast<int>(c.indptr.size()) - 1;
    if (k < 0 || c.indptr[0] != 0 || c.indptr.back() != static_cast<std::int32_t>(c.ids.size()) ||
        c.weights.size() != c.ids.size()) {
      throw std::invalid_argument(at + "indptr: not a CSR row pointer over ids and weights");
    }
    for (int r = 0; r < k; ++r) {
      if (c.indptr[r + 1] <= c.indptr[r]) throw std::invalid_argument(at + "indptr: keypoint " + std::to_string(r) + " has no points");
    }
    for (std::size_t e = 0; e < c.ids.size(); ++e) {
      if (c.ids[e] < 0 || c.ids[e] >= num_points()) throw std::invalid_argument(at + "ids: point id out of range");
      if (!std::isfinite(c.weights[e])) throw std::invalid_argument(at + "weights: not finite");
    }
    if (!c.joints.empty() && static_cast<int>(c.joints.size()) != k) {
      throw std::invalid_argument(at + "joints: " + std::to_string(c.joints.size()) + " names for " + std::to_string(k) +
                                  " keypoints");
    }
    for (int t : c.torso) {
      if (t < 0 || t >= k) throw std::invalid_argument(at + "torso: keypoint " + std::to_string(t) + " out of range");
    }
    if (c.group != "body" && c.group != "hands" && c.group != "face") {
      throw std::invalid_argument(at + "group: expected body, hands or face, got \"" + c.group + "\"");
    }
  }
}

void FrankModel::finalize() {
  instance_ = InstanceId{};  // the parts may have changed: nothing cached for the old ones applies
  source_offset_[0] = 0;
  for (int p = 0; p < kNumParts; ++p) {
    parts[p].validate();
    source_offset_[p + 1] = source_offset_[p] + parts[p].num_vertices();
  }
  num_params_ = 0;
  for (const ParameterBlock& b : parameter_blocks) {
    if (b.offset != num_params_ || b.size < 0) {
      throw std::invalid_argument("parameter_blocks: block " + b.name + " does not follow the previous one");
    }
    num_params_ += b.size;
  }
  for (int p = 0; p < kNumParts; ++p) part_to_global_[p].assign(parts[p].num_params(), -1);
  for (const ParameterMap& m : maps) {
    const LbsModel& part = parts[m.part];
    if (m.count < 0 || m.block_offset < 0 || m.block_offset + m.count > num_params_ ||
        m.part_offset < 0 || m.part_offset + m.count > target_size(part, m.target)) {
      throw std::invalid_argument("parameter_blocks: a map onto " + part_names[m.part] + " is out of range");
    }
    for (int i = 0; i < m.count; ++i) {
      part_to_global_[m.part][target_offset(part, m.target) + m.part_offset + i] = m.block_offset + i;
    }
  }
  const int nu = num_unified();
  if (nu < 0 || blend_indptr.empty() || blend_indptr[0] != 0 ||
      blend_indptr.back() != static_cast<int>(blend_sources.size()) ||
      blend_weights.size() != blend_sources.size()) {
    throw std::invalid_argument("blend_indptr: not a CSR row pointer over blend_sources");
  }
  for (std::size_t i = 0; i < blend_sources.size(); ++i) {
    if (blend_sources[i] < 0 || blend_sources[i] >= num_sources()) {
      throw std::invalid_argument("blend_sources: source index out of range");
    }
  }
  if (faces.size() > 0 && (faces.minCoeff() < 0 || faces.maxCoeff() >= nu)) {
    throw std::invalid_argument("faces: vertex index outside the unified mesh");
  }
  for (const Seam& s : seams) {
    if (s.part < 1 || s.part >= kNumParts || s.body_vertex < 0 || s.body_vertex >= parts[kBody].num_vertices() ||
        s.part_vertex < 0 || s.part_vertex >= parts[s.part].num_vertices()) {
      throw std::invalid_argument("seam: vertex index out of range");
    }
  }
  const LbsModel& body = parts[kBody];
  body_depth_.assign(body.num_joints(), 0);
  for (int j = 1; j < body.num_joints(); ++j) body_depth_[j] = body_depth_[body.parents[j]] + 1;
  for (int p = 1; p < kNumParts; ++p) {
    const PartAttachment& att = attachments[p];
    if (att.body_joint < 0 || att.body_joint >= body.num_joints()) {
      throw std::invalid_argument("attachments: body joint of " + part_names[p] + " out of range");
    }
    if (att.skin_indptr.empty() && att.skin_joints.empty() && att.skin_weights.empty()) continue;
    const std::string field = "attach." + part_names[p] + ".skin_";
    const std::vector<std::int32_t>& ptr = att.skin_indptr;
    if (ptr.size() != static_cast<std::size_t>(parts[p].num_vertices()) + 1 || ptr[0] != 0 ||
        ptr.back() != static_cast<std::int32_t>(att.skin_joints.size()) ||
        att.skin_weights.size() != att.skin_joints.size()) {
      throw std::invalid_argument(field + "indptr: not a CSR row pointer over the part's vertices");
    }
    // The Jacobian walks a's chain to the root: a vertex may ride on a and its parents only.
    std::vector<char> on_chain(body.num_joints(), 0);
    for (int j = att.body_joint; j >= 0; j = body.parents[j]) on_chain[j] = 1;
    for (std::size_t v = 0; v + 1 < ptr.size(); ++v) {
      if (ptr[v + 1] <= ptr[v]) throw std::invalid_argument(field + "indptr: a vertex rides on no joint");
      if (ptr[v + 1] - ptr[v] > kMaxRideJoints) {
        throw std::invalid_argument(field + "indptr: a vertex rides on more than " + std::to_string(kMaxRideJoints) + " joints");
      }
      double sum = 0.0;
      for (int k = ptr[v]; k < ptr[v + 1]; ++k) {
        const int j = att.skin_joints[k];
        if (j < 0 || j >= body.num_joints() || !on_chain[j]) {
          throw std::invalid_argument(field + "joints: not " + part_names[p] + "'s body joint or one of its parents");
        }
        if (!(att.skin_weights[k] >= 0.0)) throw std::invalid_argument(field + "weights: negative or not a number");
        sum += att.skin_weights[k];
      }
      if (!(std::abs(sum - 1.0) < 1e-9)) throw std::invalid_argument(field + "weights: a row does not sum to 1");
    }
  }
  check_conventions();
  // Seam rings that ride on the body exactly as the body's ring is skinned.
  for (int p = 1; p < kNumParts; ++p) {
    const PartAttachment& att = attachments[p];
    bool same = !att.skin_indptr.empty();
    for (const Seam& s : seams) {
      if (s.part != p || !same) continue;
      std::vector<double> ride(body.num_joints(), 0.0), skin(body.num_joints(), 0.0);
      for (int k = att.skin_indptr[s.part_vertex]; k < att.skin_indptr[s.part_vertex + 1]; ++k) {
        ride[att.skin_joints[k]] += att.skin_weights[k];
      }
      for (int k = body.skin_indptr[s.body_vertex]; k < body.skin_indptr[s.body_vertex + 1]; ++k) {
        skin[body.skin_joints[k]] += body.skin_weights[k];
      }
      for (int j = 0; j < body.num_joints(); ++j) same = same && std::abs(ride[j] - skin[j]) < 1e-9;
    }
    seam_rides_with_body_[p] = same;
  }
  measure_convention_bones(this);
}

std::vector<int> FrankModel::blocks_moving(const std::vector<std::int32_t>& point_ids) const {
  std::array<bool, kNumParts> touched{};
  auto mark = [&](int s) {
    int p = 0;
    while (s >= source_offset_[p + 1]) ++p;
    touched[p] = true;
    touched[kBody] = true;  // every part rides on the body
  };
  const int nu = num_unified();
  for (std::int32_t id : point_ids) {
    if (id < 0 || id >= num_points()) continue;
    if (id < nu) {
      for (int k = blend_indptr[id]; k < blend_indptr[id + 1]; ++k) mark(blend_sources[k]);
    } else {
      mark(id - nu);
    }
  }
  std::vector<int> out;
  for (std::size_t b = 0; b < parameter_blocks.size(); ++b) {
    const ParameterBlock& blk = parameter_blocks[b];
    bool moves = false;
    for (const ParameterMap& m : maps) {
      moves |= touched[m.part] && m.block_offset >= blk.offset && m.block_offset < blk.offset + blk.size;
    }
    if (moves) out.push_back(static_cast<int>(b));
  }
  return out;
}

std::vector<std::pair<std::int32_t, std::int32_t>> FrankModel::seam_point_pairs() const {
  std::vector<std::pair<std::int32_t, std::int32_t>> out;
  const int nu = num_unified();
  for (const Seam& s : seams) {
    out.emplace_back(nu + source_offset_[kBody] + s.body_vertex, nu + source_offset_[s.part] + s.part_vertex);
  }
  return out;
}

std::vector<std::string> FrankModel::pose_block_joints(const std::string& name) const {
  std::vector<std::string> out;
  const ParameterBlock& b = block(name);
  for (const ParameterMap& m : maps) {
    if (m.target != PartTarget::kPose || m.block_offset != b.offset || m.count != b.size) continue;
    for (int j = m.part_offset / 3; j < (m.part_offset + m.count) / 3; ++j) out.push_back(joint_names[m.part][j]);
    return out;
  }
  return out;
}

namespace {
std::atomic<std::uint64_t> next_instance{1};
}  // namespace

FrankModel::InstanceId::InstanceId() : value(next_instance++) {}
FrankModel::InstanceId::InstanceId(const InstanceId&) : value(next_instance++) {}
FrankModel::InstanceId& FrankModel::InstanceId::operator=(const InstanceId&) {
  value = next_instance++;
  return *this;
}

const KinematicState& FrankModel::kinematics(int part, const ModelParameters& params, bool derivatives) const {
  struct Entry {
    std::uint64_t model = 0;
    bool derivatives = false;
    Eigen::VectorXd pose, identity;
    Eigen::Vector3d translation = Eigen::Vector3d::Zero();
    KinematicState state;
  };
  thread_local std::array<Entry, kNumParts> cache;
  Entry& e = cache[part];
  const bool hit = e.model == instance_.value && (e.derivatives || !derivatives) &&
                   e.pose.size() == params.pose.size() && e.identity.size() == params.identity.size() &&
                   (e.pose.array() == params.pose.array()).all() &&
                   (e.identity.array() == params.identity.array()).all() && e.translation == params.translation;
  if (!hit) {
    e.model = 0;  // invalid until the new state is in (forward_kinematics may throw)
    e.state = forward_kinematics(parts[part], params, derivatives);
    e.pose = params.pose;
    e.identity = params.identity;
    e.translation = params.translation;
    e.derivatives = derivatives;
    e.model = instance_.value;
  }
  return e.state;
}

const double* FrankModel::identity_rest(int part, const ModelParameters& params,
                                        const std::vector<std::int32_t>& local) const {
  struct Entry {
    std::uint64_t model = 0;
    Eigen::VectorXd identity;
    std::vector<double> rest;
    std::vector<std::uint32_t> stamp;  // == generation: the vertex's row holds this identity's rest
    std::uint32_t generation = 0;
  };
  thread_local std::array<Entry, kNumParts> cache;
  Entry& e = cache[part];
  const LbsModel& m = parts[part];
  const std::size_t n = static_cast<std::size_t>(m.num_vertices());
  const bool same = e.model == instance_.value && e.identity.size() == params.identity.size() &&
                    (e.identity.array() == params.identity.array()).all();
  if (!same || e.rest.size() != 3 * n) {
    e.model = 0;  // invalid until the key is in
    e.rest.resize(3 * n);
    if (e.stamp.size() != n || e.generation == UINT32_MAX) {
      e.stamp.assign(n, 0);
      e.generation = 0;
    }
    ++e.generation;
    e.identity = params.identity;
    e.model = instance_.value;
  }
  thread_local std::vector<std::int32_t> stale;
  stale.clear();
  for (std::int32_t v : local) {
    if (e.stamp[v] != e.generation) stale.push_back(v);
  }
  if (!stale.empty()) {
    identity_rest_into(m, params, VertexSelection::of(stale), e.rest.data());
    for (std::int32_t v : stale) e.stamp[v] = e.generation;
  }
  return e.rest.data();
}

std::array<ModelParameters, FrankModel::kNumParts> FrankModel::part_parameters(const double* params) const {
  std::array<ModelParameters, kNumParts> out;
  for (int p = 0; p < kNumParts; ++p) {
    Eigen::VectorXd packed = Eigen::VectorXd::Zero(parts[p].num_params());
    for (int c = 0; c < packed.size(); ++c) {
      if (part_to_global_[p][c] >= 0) packed[c] = params[part_to_global_[p][c]];
    }
    out[p] = ModelParameters::from_vector(parts[p], packed);
  }
  return out;
}

void FrankModel::evaluate(const double* params, const std::vector<std::int32_t>& point_ids,
                          double* positions, double* jacobian) const {
  std::vector<int> all(num_params_);
  for (int c = 0; c < num_params_; ++c) all[c] = c;
  evaluate_columns(params, point_ids, all, positions, jacobian);
}

void FrankModel::evaluate_columns(const double* params, const std::vector<std::int32_t>& point_ids,
                                  const std::vector<int>& columns, double* positions,
                                  double* jacobian) const {
  const int nu = num_unified();
  const int np = num_points();
  for (std::size_t i = 0; i < point_ids.size(); ++i) {
    if (point_ids[i] < 0 || point_ids[i] >= np) {
      throw std::invalid_argument("point_ids: id " + std::to_string(point_ids[i]) + " at position " +
                                  std::to_string(i) + " is outside [0, " + std::to_string(np) + ")");
    }
  }
  for (int i = 0; i < num_params_; ++i) {
    if (!std::isfinite(params[i])) {
      throw std::invalid_argument("params: non-finite value at index " + std::to_string(i));
    }
  }
  const bool want_jac = jacobian != nullptr;
  // Scratch reused across calls on this thread: the source Jacobians run to megabytes, which
  // malloc would hand out fresh (and the kernel would page in) on every evaluation.
  struct Scratch {
    std::vector<int> column, slot, slot_part, slot_index;
    std::vector<double> src_pos, src_jac, pos, jac;
  };
  thread_local Scratch scratch;
  // Full parameter index -> column of the compact Jacobian (-1: not asked for).
  std::vector<int>& column = scratch.column;
  column.assign(num_params_, -1);
  int nc = 0;
  for (int g : columns) {
    if (g < 0 || g >= num_params_ || column[g] >= 0) throw std::invalid_argument("columns: outside the parameters or repeated");
    column[g] = nc++;
  }
  // 1. Which source vertices are needed, per part, and where each one lands.
  // `slot` stays all -1 between calls (20k entries: clearing them all each call cost more than
  // the few hundred points a cost poses); the guard resets the ones this call sets.
  std::vector<int>& slot = scratch.slot;
  if (slot.size() != static_cast<std::size_t>(num_sources())) slot.assign(num_sources(), -1);
  std::array<std::vector<std::int32_t>, kNumParts> local;
  struct SlotReset {
    std::vector<int>& slot;
    const std::array<std::vector<std::int32_t>, kNumParts>& local;
    const int* offsets;
    ~SlotReset() {
      for (int p = 0; p < kNumParts; ++p) {
        for (std::int32_t i : local[p]) slot[i + offsets[p]] = -1;
      }
    }
  } reset{slot, local, source_offset_.data()};
  std::vector<int>& slot_part = scratch.slot_part;
  std::vector<int>& slot_index = scratch.slot_index;
  slot_part.clear();
  slot_index.clear();
  auto need = [&](int s) {
    if (slot[s] >= 0) return;
    int p = 0;
    while (s >= source_offset_[p + 1]) ++p;
    const int row = static_cast<int>(slot_part.size());
    local[p].push_back(s - source_offset_[p]);  // first: the guard then always clears what is set
    slot_part.push_back(p);
    slot_index.push_back(static_cast<int>(local[p].size()) - 1);
    slot[s] = row;
  };
  for (std::int32_t id : point_ids) {
    if (id < nu) {
      for (int k = blend_indptr[id]; k < blend_indptr[id + 1]; ++k) need(blend_sources[k]);
    } else {
      need(id - nu);
    }
  }
  // 2. Pose every needed source vertex in the world, with its Jacobian in the
  //    full parameter space (dense rows; columns no block touches stay zero).
  const auto pp = part_parameters(params);
  const LbsModel& body = parts[kBody];
  const KinematicState& body_state = kinematics(kBody, pp[kBody], want_jac);
  const std::size_t ns = slot_part.size();
  std::vector<double>& src_pos = scratch.src_pos;
  scratch_data(src_pos, 3 * ns);  // every row written below
  std::vector<double>& src_jac = scratch.src_jac;
  if (want_jac) src_jac.assign(3 * ns * nc, 0.0);  // accumulated below
  for (int p = 0; p < kNumParts; ++p) {
    if (local[p].empty()) continue;
    const LbsModel& part = parts[p];
    const int n = static_cast<int>(local[p].size());
    const int pp_size = part.num_params();
    const KinematicState& state = p == kBody ? body_state : kinematics(p, pp[p], want_jac);
    std::vector<double>& pos = scratch.pos;
    std::vector<double>& jac = scratch.jac;
    scratch_data(pos, 3 * n);  // the skinning writes every position
    // Attachment frame of a part (the identity transform for the body).
    Eigen::Matrix3d ra = Eigen::Matrix3d::Identity(), rg = Eigen::Matrix3d::Identity(), gamma = Eigen::Matrix3d::Identity();
    Eigen::Vector3d ca = Eigen::Vector3d::Zero(), root = Eigen::Vector3d::Zero(), delta = Eigen::Vector3d::Zero();
    int a = -1;
    const PartAttachment* att = nullptr;
    if (p != kBody) {
      att = &attachments[p];
      a = att->body_joint;
      ra = body_state.rotations[a];
      ca = body_state.positions[a];
      gamma = att->gamma_rotation;
      rg = ra * gamma;
      root = state.rest_positions[0];
      delta = att->offset;
    }
    const std::vector<int>& part_global = part_to_global_[p];
    // The asked-for columns this part's points reach, worked out once for all its points:
    // through the part's own parameters (with the shift of the part root for its identity), and
    // for a part, through the body joints above its attachment, the body identity and translation.
    struct Wanted {
      int c;   // part column (own) or body column (chain)
      int cg;  // compact column
      Eigen::Vector3d vec;  // own: the part root's shift for an identity column; body_shape: the derivative
    };
    thread_local std::vector<Wanted> own, chain, body_shape;
    int body_identity_count = 0;  // body_shape: the body identity columns first, then translation
    own.clear();
    chain.clear();
    body_shape.clear();
    if (want_jac) {
      for (int c = 0; c < pp_size; ++c) {
        const int g = part_global[c];
        if (g < 0 || column[g] < 0) continue;
        Eigen::Vector3d shift = Eigen::Vector3d::Zero();
        const int k = c - part.identity_offset();
        if (p != kBody && k >= 0 && k < part.num_identity()) {  // the part root moves with the part identity
          shift = Eigen::Vector3d(part.identity_joint_basis(0, k), part.identity_joint_basis(1, k),
                                  part.identity_joint_basis(2, k));
        }
        own.push_back(Wanted{c, column[g], shift});
      }
      if (p != kBody) {
        const std::vector<int>& body_global = part_to_global_[kBody];
        for (int j = a; j >= 0; j = body.parents[j]) {
          for (int q = 0; q < 3; ++q) {
            const int g = body_global[3 * j + q];
            if (g >= 0 && column[g] >= 0) chain.push_back(Wanted{3 * j + q, column[g], Eigen::Vector3d::Zero()});
          }
        }
        for (int k = 0; k < body.num_identity(); ++k) {
          const int g = body_global[body.identity_offset() + k];
          if (g < 0 || column[g] < 0) continue;
          body_shape.push_back(Wanted{k, column[g], Eigen::Vector3d(body_state.position_identity_jacobian(3 * a + 0, k),
                                                                   body_state.position_identity_jacobian(3 * a + 1, k),
                                                                   body_state.position_identity_jacobian(3 * a + 2, k))});
        }
        body_identity_count = static_cast<int>(body_shape.size());  // then the translation columns
        for (int r = 0; r < 3; ++r) {
          const int g = body_global[body.translation_offset() + r];
          Eigen::Vector3d unit = Eigen::Vector3d::Zero();
          unit[r] = 1.0;
          if (g >= 0 && column[g] >= 0) body_shape.push_back(Wanted{r, column[g], unit});
        }
      }
    }
    // Only the identity and expression columns asked for are skinned (a warm start holds
    // the identities; the face frees 40 of its 150); the others are never read.
    JacobianColumns wanted{0, false};
    for (const Wanted& w : own) {
      const int k = w.c - part.identity_offset(), e = w.c - part.expression_offset();
      if (k >= 0 && k < part.num_identity()) wanted.identity = std::max(wanted.identity, k + 1);
      if (e >= 0 && e < part.num_expressions()) wanted.expression = true;
    }
    if (want_jac) jac.resize(3 * static_cast<std::size_t>(n) * pp_size);
    const VertexSelection sel = VertexSelection::of(local[p]);
    const double* rest = identity_rest(p, pp[p], local[p]);
    if (want_jac) {
      skin_vertices_with_jacobian_into(part, state, pp[p], sel, pos.data(), jac.data(), 1, wanted, rest);
    } else {
      skin_vertices_into(part, state, pp[p], sel, pos.data(), 1, rest);
    }
    // A part vertex riding on several body joints (near the seam): v = sum_k w_k q_k with
    // q_k = R_k (x + J_a - J_k) + c_k (PartAttachment). Its terms, for the Jacobian below.
    struct Ride {
      int joint;
      double weight;
      Eigen::Vector3d q;
    };
    // On the stack: a thread_local here cost a TLS lookup per vertex and per chain column.
    std::array<Ride, kMaxRideJoints> ride_terms;
    int num_ride = 0;
    for (int i = 0; i < n; ++i) {
      const int s = local[p][i] + source_offset_[p];
      const int row = slot[s];
      Eigen::Map<const Eigen::Vector3d> pi(pos.data() + 3 * i);
      num_ride = 0;
      Eigen::Vector3d v;
      Eigen::Matrix3d rv = rg;  // d v / d p: R_a gamma for a rigid ride
      if (p == kBody) {
        v = pi;
      } else {
        const Eigen::Vector3d x = gamma * (pi - root) + delta;
        const int pv = local[p][i];
        const bool rigid = att->skin_indptr.empty() || (att->skin_indptr[pv + 1] - att->skin_indptr[pv] == 1 &&
                                                        att->skin_joints[att->skin_indptr[pv]] == a);
        if (rigid) {
          v = ra * x + ca;
        } else {
          v.setZero();
          Eigen::Matrix3d rbar = Eigen::Matrix3d::Zero();
          for (int k = att->skin_indptr[pv]; k < att->skin_indptr[pv + 1]; ++k) {
            const int b = att->skin_joints[k];
            const double wk = att->skin_weights[k];
            const Eigen::Vector3d q =
                body_state.rotations[b] * (x + body_state.rest_positions[a] - body_state.rest_positions[b]) +
                body_state.positions[b];
            v += wk * q;
            rbar += wk * body_state.rotations[b];
            ride_terms[num_ride++] = Ride{b, wk, q};
          }
          rv = rbar * gamma;
        }
      }
      for (int c = 0; c < 3; ++c) src_pos[3 * row + c] = v[c];
      if (!want_jac) continue;
      double* out = src_jac.data() + 3 * static_cast<std::size_t>(row) * nc;
      // Through the part's own parameters.
      const double* dp = jac.data() + 3 * static_cast<std::size_t>(i) * pp_size;
      for (const Wanted& w : own) {
        Eigen::Vector3d d(dp[w.c], dp[pp_size + w.c], dp[2 * pp_size + w.c]);
        if (p != kBody) d = rv * (d - w.vec);
        for (int r = 0; r < 3; ++r) out[r * nc + w.cg] += d[r];
      }
      if (p == kBody) continue;
      // Through the body joints the part rides on, the body's shape and translation. Joint j
      // turns the terms of the joints at or below it on a's chain: u = sum w_k (q_k - c_j).
      for (const Wanted& w : chain) {
        const int j = w.c / 3, q = w.c % 3;
        Eigen::Vector3d u = v - body_state.positions[j];
        if (num_ride > 0) {
          u.setZero();
          for (int k = 0; k < num_ride; ++k) {
            const Ride& rk = ride_terms[k];
            if (body_depth_[rk.joint] >= body_depth_[j]) u += rk.weight * (rk.q - body_state.positions[j]);
          }
        }
        const auto axis = body_state.pose_axes[j].col(q);
        out[0 * nc + w.cg] += u.z() * axis.y() - u.y() * axis.z();  // -(u x axis)
        out[1 * nc + w.cg] += u.x() * axis.z() - u.z() * axis.x();
        out[2 * nc + w.cg] += u.y() * axis.x() - u.x() * axis.y();
      }
      for (int t = 0; t < static_cast<int>(body_shape.size()); ++t) {
        const Wanted& w = body_shape[t];
        Eigen::Vector3d d = w.vec;
        if (num_ride > 0 && t < body_identity_count) {
          // d q_k / d phi = R_k dJ_a/dphi + D_k (D_k: the identity derivative of k's skinning offset)
          const int kk = w.c;
          const Eigen::Vector3d dja(body.identity_joint_basis(3 * a + 0, kk), body.identity_joint_basis(3 * a + 1, kk),
                                    body.identity_joint_basis(3 * a + 2, kk));
          d.setZero();
          for (int k = 0; k < num_ride; ++k) {
            const Ride& rk = ride_terms[k];
            const Eigen::Vector3d dk(body_state.skinning_identity_offset(3 * rk.joint + 0, kk),
                                     body_state.skinning_identity_offset(3 * rk.joint + 1, kk),
                                     body_state.skinning_identity_offset(3 * rk.joint + 2, kk));
            d += rk.weight * (body_state.rotations[rk.joint] * dja + dk);
          }
        }
        for (int r = 0; r < 3; ++r) out[r * nc + w.cg] += d[r];
      }
    }
  }
  // 3. Unified points blend their sources; raw source points copy them.
  if (want_jac) std::fill(jacobian, jacobian + 3 * point_ids.size() * nc, 0.0);
  for (std::size_t i = 0; i < point_ids.size(); ++i) {
    const std::int32_t id = point_ids[i];
    double* outp = positions + 3 * i;
    outp[0] = outp[1] = outp[2] = 0.0;
    auto add = [&](int s, double w) {
      const int row = slot[s];
      for (int c = 0; c < 3; ++c) outp[c] += w * src_pos[3 * row + c];
      if (!want_jac) return;
      const double* src = src_jac.data() + 3 * static_cast<std::size_t>(row) * nc;
      double* dst = jacobian + 3 * i * nc;
      for (int k = 0; k < 3 * nc; ++k) dst[k] += w * src[k];
    };
    if (id < nu) {
      for (int k = blend_indptr[id]; k < blend_indptr[id + 1]; ++k) add(blend_sources[k], blend_weights[k]);
    } else {
      add(id - nu, 1.0);
    }
  }
}

}  // namespace tc
