#include "small_adam.h"

#include <algorithm>
#include <map>
#include <random>
#include <stdexcept>

#include "small_frank.h"

namespace tc_test {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr int kIdentity = 4;

/// Per part, the Adam joint of each part joint (-1: the part's root, which rides on the body), and
/// the tree: Frank's pose maps say which part joints have their own block and which share a body
/// joint's rotation.
struct Tree {
  std::vector<std::vector<int>> adam_joint;  // [part][part joint]
  std::vector<int> parents;
  std::vector<std::string> names;
  std::vector<int> block_sizes;
};

Tree joint_tree(const tc::FrankModel& f) {
  Tree t;
  const tc::LbsModel& body = f.parts[0];
  t.names = f.joint_names[0];
  t.parents.assign(body.parents.data(), body.parents.data() + body.num_joints());
  t.adam_joint.resize(tc::FrankModel::kNumParts);
  t.adam_joint[0].resize(body.num_joints());
  for (int j = 0; j < body.num_joints(); ++j) t.adam_joint[0][j] = j;
  t.block_sizes = {body.num_joints(), 0, 0, 0};
  const char* blocks[] = {"body_pose", "face_pose", "left_hand_pose", "right_hand_pose"};
  for (int p = 1; p < tc::FrankModel::kNumParts; ++p) {
    const tc::LbsModel& part = f.parts[p];
    std::vector<int>& ids = t.adam_joint[p];
    ids.assign(part.num_joints(), -1);
    for (const tc::ParameterMap& m : f.maps) {
      if (m.part != p || m.target != tc::PartTarget::kPose) continue;
      for (int k = 0; k < m.count / 3; ++k) {
        const int pj = m.part_offset / 3 + k;
        const int body_pose = f.block("body_pose").offset;
        if (m.block_offset >= body_pose && m.block_offset < body_pose + f.block("body_pose").size) {
          ids[pj] = (m.block_offset - body_pose) / 3 + k;  // shares a body joint's rotation
        }
      }
    }
    for (int b = 1; b < 4; ++b) {
      for (const tc::ParameterMap& m : f.maps) {
        if (m.part != p || m.target != tc::PartTarget::kPose || m.block_offset != f.block(blocks[b]).offset) continue;
        for (int k = 0; k < m.count / 3; ++k) {
          const int pj = m.part_offset / 3 + k, pp = part.parents[pj];
          ids[pj] = static_cast<int>(t.names.size());
          t.names.push_back(f.joint_names[p][pj]);
          t.parents.push_back(pp < 0 || ids[pp] < 0 ? f.attachments[p].body_joint : ids[pp]);
          ++t.block_sizes[b];
        }
      }
    }
  }
  return t;
}

/// The part each stacked source vertex belongs to.
int part_of(const tc::FrankModel& f, int source) {
  int p = 0;
  while (p + 1 < tc::FrankModel::kNumParts && source >= f.source_offset(p + 1)) ++p;
  return p;
}

void add_weights(const tc::FrankModel& f, const Tree& t, tc::LbsModel* m) {
  const int n = f.num_unified();
  std::vector<int> indptr{0}, joints;
  std::vector<double> weights;
  for (int u = 0; u < n; ++u) {
    std::map<int, double> acc;
    for (int k = f.blend_indptr[u]; k < f.blend_indptr[u + 1]; ++k) {
      const int s = f.blend_sources[k], p = part_of(f, s), v = s - f.source_offset(p);
      const tc::LbsModel& part = f.parts[p];
      for (int e = part.skin_indptr[v]; e < part.skin_indptr[v + 1]; ++e) {
        const double w = f.blend_weights[k] * part.skin_weights[e];
        const int j = t.adam_joint[p][part.skin_joints[e]];
        if (j >= 0) {
          acc[j] += w;
          continue;
        }
        const tc::PartAttachment& a = f.attachments[p];
        if (a.skin_indptr.empty()) {
          acc[a.body_joint] += w;
        } else {
          for (int r = a.skin_indptr[v]; r < a.skin_indptr[v + 1]; ++r) acc[a.skin_joints[r]] += w * a.skin_weights[r];
        }
      }
    }
    double total = 0.0;
    for (const auto& kv : acc) total += kv.second;
    for (const auto& kv : acc) {
      joints.push_back(kv.first);
      weights.push_back(kv.second / total);
    }
    indptr.push_back(static_cast<int>(joints.size()));
  }
  m->skin_indptr = Eigen::Map<Eigen::VectorXi>(indptr.data(), static_cast<Eigen::Index>(indptr.size()));
  m->skin_joints = Eigen::Map<Eigen::VectorXi>(joints.data(), static_cast<Eigen::Index>(joints.size()));
  m->skin_weights = Eigen::Map<Eigen::VectorXd>(weights.data(), static_cast<Eigen::Index>(weights.size()));
}

/// Rest joints where Frank places them at rest: a part joint at G (J_f - J_root) + delta + J_a.
void add_joints(const tc::FrankModel& f, const Tree& t, tc::LbsModel* m) {
  const tc::LbsModel& body = f.parts[0];
  m->parents = Eigen::Map<const Eigen::VectorXi>(t.parents.data(), static_cast<Eigen::Index>(t.parents.size()));
  m->joints.resize(static_cast<Eigen::Index>(t.names.size()), 3);
  m->joints.topRows(body.num_joints()) = body.joints;
  for (int p = 1; p < tc::FrankModel::kNumParts; ++p) {
    const tc::LbsModel& part = f.parts[p];
    const tc::PartAttachment& a = f.attachments[p];
    for (int pj = 0; pj < part.num_joints(); ++pj) {
      const int j = t.adam_joint[p][pj];
      if (j < body.num_joints()) continue;
      const Vec3 x = a.gamma_rotation * (part.joints.row(pj) - part.joints.row(0)).transpose() + a.offset +
                     body.joints.row(a.body_joint).transpose();
      m->joints.row(j) = x.transpose();
    }
  }
}

void add_expressions(const tc::FrankModel& f, tc::LbsModel* m) {
  const tc::LbsModel& face = f.parts[1];
  const int n = f.num_unified(), e = face.num_expressions();
  m->expression_basis = tc::RowMatrixXd::Zero(3 * n, e);
  for (int u = 0; u < n; ++u) {
    for (int k = f.blend_indptr[u]; k < f.blend_indptr[u + 1]; ++k) {
      const int s = f.blend_sources[k];
      if (part_of(f, s) != 1) continue;
      const int v = s - f.source_offset(1);
      m->expression_basis.middleRows(3 * u, 3) +=
          f.blend_weights[k] * f.attachments[1].gamma_rotation * face.expression_basis.middleRows(3 * v, 3);
    }
  }
}

/// Smooth fields standing in for PCA components: stretch up, girth, arm span, a forward lean.
Vec3 field(int k, const Vec3& p) {
  switch (k) {
    case 0: return Vec3(0, 0, 0.06 * p.z());
    case 1: return Vec3(0.05 * p.x(), 0.05 * p.y(), 0);
    case 2: return Vec3(0.04 * p.x() * std::abs(p.x()) * 4.0, 0, 0);
    default: return Vec3(0, -0.02 * p.z() * p.z(), 0);
  }
}

void add_identity(tc::LbsModel* m) {
  m->identity_basis.resize(3 * m->num_vertices(), kIdentity);
  m->identity_joint_basis.resize(3 * m->num_joints(), kIdentity);
  for (int k = 0; k < kIdentity; ++k) {
    for (int i = 0; i < m->num_vertices(); ++i) m->identity_basis.block<3, 1>(3 * i, k) = field(k, m->vertices.row(i));
    for (int j = 0; j < m->num_joints(); ++j) m->identity_joint_basis.block<3, 1>(3 * j, k) = field(k, m->joints.row(j));
  }
}

}  // namespace

tc::AdamModel make_small_adam() {
  const tc::FrankModel& f = *small_frank();
  const Tree t = joint_tree(f);
  tc::AdamModel adam;
  tc::LbsModel& m = adam.lbs;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(f.num_params());
  std::vector<std::int32_t> ids(f.num_unified());
  for (int i = 0; i < f.num_unified(); ++i) ids[i] = i;
  m.vertices = points_at(f, zero, ids);
  m.faces = f.faces;
  add_joints(f, t, &m);
  add_weights(f, t, &m);
  add_expressions(f, &m);
  add_identity(&m);
  adam.joint_names = t.names;
  adam.pose_block_sizes = t.block_sizes;
  adam.vertex_part.resize(f.num_unified());
  for (int u = 0; u < f.num_unified(); ++u) {
    int best = f.blend_indptr[u];
    for (int k = f.blend_indptr[u]; k < f.blend_indptr[u + 1]; ++k) {
      if (f.blend_weights[k] > f.blend_weights[best]) best = k;
    }
    adam.vertex_part[u] = part_of(f, f.blend_sources[best]);
  }
  adam.skin_vertices = f.parts[0].num_vertices();
  adam.keypoint_conventions = f.keypoint_conventions;
  adam.finalize();
  adam.limits = f.limits;
  return adam;
}

std::shared_ptr<const tc::AdamModel> small_adam() {
  static const std::shared_ptr<const tc::AdamModel> model = std::make_shared<tc::AdamModel>(make_small_adam());
  return model;
}

std::vector<tc::KeypointSet> adam_keypoints_at(const tc::AdamModel& model, const Eigen::VectorXd& params) {
  std::vector<tc::KeypointSet> out;
  for (const tc::FitModel::KeypointConvention& c : model.keypoint_conventions) {
    tc::KeypointSet s;
    s.name = c.name;
    s.group = c.group;
    s.torso = c.torso;
    s.regressor.row_begin.assign(c.indptr.begin(), c.indptr.end());
    s.regressor.point_ids = c.ids;
    s.regressor.weights = c.weights;
    const int k = static_cast<int>(c.indptr.size()) - 1;
    std::vector<double> pos(3 * c.ids.size());
    model.evaluate(params.data(), c.ids, pos.data(), nullptr);
    s.targets = tc::KeypointErrorFunction::Targets::Zero(k, 3);
    for (int r = 0; r < k; ++r) {
      for (int e = c.indptr[r]; e < c.indptr[r + 1]; ++e) {
        s.targets.row(r) += c.weights[e] * Eigen::Map<const Eigen::RowVector3d>(pos.data() + 3 * e);
      }
    }
    s.confidences = Eigen::VectorXd::Ones(k);
    out.push_back(std::move(s));
  }
  return out;
}

Eigen::VectorXd plausible_adam_params(const tc::AdamModel& model, std::uint32_t seed, double spread,
                                      const Eigen::Vector3d& root, const Eigen::Vector3d& translation) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 0.5);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(model.num_params());
  for (const tc::FitModel::BlockLimits& bl : model.limits) {
    const tc::ParameterBlock& b = model.block(bl.block);
    for (int j = 0; j < b.size / 3; ++j) {
      Vec3 theta = Vec3::Zero();
      for (int a = 0; a < 3; ++a) {
        const double lo = std::max(bl.lower[3 * j + a], -spread), hi = std::min(bl.upper[3 * j + a], spread);
        const double u = lo < hi ? std::uniform_real_distribution<double>(lo, hi)(rng) : 0.0;
        theta += u * bl.axis(j, a);
      }
      x.segment<3>(b.offset + 3 * j) = theta;
    }
  }
  x.segment<3>(model.block("body_pose").offset) = root;
  for (int k = 0; k < model.block("identity").size; ++k) x[model.block("identity").offset + k] = normal(rng);
  std::uniform_real_distribution<double> expr(0.1, 0.9);
  for (int k = 0; k < model.block("expression").size; ++k) x[model.block("expression").offset + k] = expr(rng);
  x.segment<3>(model.block("translation").offset) = translation;
  return x;
}

}  // namespace tc_test
