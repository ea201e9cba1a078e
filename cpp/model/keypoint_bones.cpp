#include "model/keypoint_bones.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "model/frank_model.h"

namespace tc {
namespace {

/// A keypoint's joint name, fingertips as '<finger>_tip_<side>'.
std::string joint_of(const std::string& name, const std::string& side) {
  if (name.rfind("tip:", 0) == 0) return name.substr(4) + "_tip_" + side;
  return name;
}

/// Joint -> parent over the body and both hands (a hand's root is the body's wrist, one name).
std::vector<std::pair<std::string, std::string>> rig_parents(const FrankModel& model) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const char* part : {"body", "left_hand", "right_hand"}) {
    const auto at = std::find(model.part_names.begin(), model.part_names.end(), part);
    if (at == model.part_names.end()) continue;
    const int p = static_cast<int>(at - model.part_names.begin());
    const auto pairs = tree_parents(model.joint_names[p], model.parts[p].parents);
    out.insert(out.end(), pairs.begin(), pairs.end());
  }
  return out;
}

/// The identity blocks: Frank's per part ("*_identity"), Adam's one ("identity").
bool shapes_identity(const std::string& name) {
  return name == "identity" || (name.size() > 9 && name.compare(name.size() - 9, 9, "_identity") == 0);
}

}  // namespace

std::vector<std::pair<std::string, std::string>> tree_parents(const std::vector<std::string>& names,
                                                              const Eigen::VectorXi& parents) {
  std::vector<std::pair<std::string, std::string>> out;
  for (int j = 0; j < static_cast<int>(names.size()) && j < static_cast<int>(parents.size()); ++j) {
    if (parents[j] >= 0 && parents[j] < static_cast<int>(names.size())) out.emplace_back(names[j], names[parents[j]]);
  }
  return out;
}

std::vector<std::pair<int, int>> bone_pairs(const std::vector<std::string>& keypoint_joints, const std::string& side,
                                            const std::vector<std::pair<std::string, std::string>>& parents) {
  std::map<std::string, std::string> parent(parents.begin(), parents.end());
  std::vector<std::string> joints;
  for (const std::string& name : keypoint_joints) {
    joints.push_back(joint_of(name, side));
    if (name.rfind("tip:", 0) == 0) parent[joints.back()] = name.substr(4) + "_03_" + side;
  }
  auto parent_of = [&](const std::string& j) {
    const auto it = parent.find(j);
    return it == parent.end() ? std::string() : it->second;
  };
  std::vector<std::pair<int, int>> out;
  for (int a = 0; a < static_cast<int>(joints.size()); ++a) {
    for (int b = a + 1; b < static_cast<int>(joints.size()); ++b) {
      const std::string &ja = joints[a], &jb = joints[b];
      if (ja.empty() || jb.empty() || ja == jb) continue;
      const std::string pa = parent_of(ja), pb = parent_of(jb);
      if (pb == ja || pa == jb || (!pa.empty() && pa == pb)) out.emplace_back(a, b);
    }
  }
  return out;
}

void measure_convention_bones(FrankModel* model) { measure_convention_bones(model, rig_parents(*model)); }

void measure_convention_bones(FitModel* model, const std::vector<std::pair<std::string, std::string>>& parents) {
  std::vector<int> identity;  // parameter columns of the identity blocks
  for (const ParameterBlock& b : model->blocks()) {
    if (shapes_identity(b.name)) {
      for (int i = 0; i < b.size; ++i) identity.push_back(b.offset + i);
    }
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model->num_params());
  for (FitModel::KeypointConvention& c : model->keypoint_conventions) {
    const int k = static_cast<int>(c.indptr.size()) - 1;
    c.bones.clear();
    c.bone_length.clear();
    c.bone_spread.clear();
    c.rest.assign(std::max(k, 0), Eigen::Vector3d::Zero());
    if (k <= 0 || c.ids.empty()) continue;
    const std::string side = c.name.size() > 6 && c.name.compare(c.name.size() - 6, 6, "_right") == 0 ? "r" : "l";
    if (static_cast<int>(c.joints.size()) == k) c.bones = bone_pairs(c.joints, side, parents);
    const int np = model->num_params();
    std::vector<double> pos(3 * c.ids.size()), jac(c.bones.empty() ? 0 : 3 * c.ids.size() * np);
    model->evaluate(zero.data(), c.ids, pos.data(), c.bones.empty() ? nullptr : jac.data());
    std::vector<Eigen::MatrixXd> dk(c.bones.empty() ? 0 : k, Eigen::MatrixXd::Zero(3, identity.size()));
    for (int r = 0; r < k; ++r) {
      for (int e = c.indptr[r]; e < c.indptr[r + 1]; ++e) {
        c.rest[r] += c.weights[e] * Eigen::Vector3d(pos[3 * e], pos[3 * e + 1], pos[3 * e + 2]);
        if (c.bones.empty()) continue;
        for (int a = 0; a < 3; ++a) {
          for (std::size_t i = 0; i < identity.size(); ++i) {
            dk[r](a, i) += c.weights[e] * jac[(3 * static_cast<std::size_t>(e) + a) * np + identity[i]];
          }
        }
      }
    }
    for (const auto& [a, b] : c.bones) {
      const Eigen::Vector3d d = c.rest[b] - c.rest[a];
      const double length = d.norm();
      c.bone_length.push_back(length);
      c.bone_spread.push_back(length > 0 ? (d.transpose() * (dk[b] - dk[a])).norm() / length : 0.0);
    }
  }
}

}  // namespace tc
