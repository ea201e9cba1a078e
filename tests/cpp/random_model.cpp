#include "random_model.h"

#include <algorithm>

namespace tc_test {

std::vector<int> body_like_parents() {
  // 0 pelvis; 1,2 hips; 3 spine; 4,5 knees; 6 spine2; 7,8 ankles; 9 chest;
  // 10,11 feet; 12 neck; 13,14 collars; 15 head; 16,17 shoulders;
  // 18,19 elbows; 20,21 wrists.
  return {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19};
}

tc::LbsModel make_random_model(const RandomModelSpec& spec, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);

  std::vector<int> parents = spec.parents;
  if (parents.empty()) {
    parents.push_back(-1);
    for (int j = 1; j < spec.num_joints; ++j) {
      // Mostly chains, with branches onto one of the last three joints.
      const int back = static_cast<int>(rng() % static_cast<unsigned>(std::min(j, 3)));
      parents.push_back(j - 1 - back);
    }
  }
  const int num_joints = static_cast<int>(parents.size());
  const int n = spec.num_vertices;
  const int k = spec.num_identity;
  const int e = spec.num_expressions;

  tc::LbsModel m;
  m.parents = Eigen::Map<const Eigen::VectorXi>(parents.data(), num_joints);
  m.joints.resize(num_joints, 3);
  for (int j = 0; j < num_joints; ++j) {
    Eigen::RowVector3d offset(normal(rng), normal(rng), normal(rng));
    offset *= 0.1;
    m.joints.row(j) = parents[j] < 0 ? offset : Eigen::RowVector3d(m.joints.row(parents[j]) + offset);
  }

  // Children lists, to pick neighbouring joints as extra influences.
  std::vector<std::vector<int>> neighbours(num_joints);
  for (int j = 1; j < num_joints; ++j) {
    neighbours[j].push_back(parents[j]);
    neighbours[parents[j]].push_back(j);
  }

  m.vertices.resize(n, 3);
  std::vector<int> indptr{0};
  std::vector<int> skin_joints;
  std::vector<double> skin_weights;
  for (int i = 0; i < n; ++i) {
    const int home = static_cast<int>(rng() % static_cast<unsigned>(num_joints));
    for (int c = 0; c < 3; ++c) m.vertices(i, c) = m.joints(home, c) + 0.05 * normal(rng);
    const int count = 1 + static_cast<int>(rng() % static_cast<unsigned>(spec.max_influences));
    std::vector<int> chosen{home};
    for (int attempt = 0; attempt < 50 && static_cast<int>(chosen.size()) < count; ++attempt) {
      const int base = chosen[rng() % chosen.size()];
      int candidate;
      if (!neighbours[base].empty() && uniform(rng) < 0.8) {
        candidate = neighbours[base][rng() % neighbours[base].size()];
      } else {
        candidate = static_cast<int>(rng() % static_cast<unsigned>(num_joints));
      }
      if (std::find(chosen.begin(), chosen.end(), candidate) == chosen.end()) chosen.push_back(candidate);
    }
    std::vector<double> w(chosen.size());
    double sum = 0.0;
    for (double& x : w) sum += (x = 0.05 + uniform(rng));
    for (std::size_t c = 0; c < chosen.size(); ++c) {
      skin_joints.push_back(chosen[c]);
      skin_weights.push_back(w[c] / sum);
    }
    indptr.push_back(static_cast<int>(skin_joints.size()));
  }
  m.skin_indptr = Eigen::Map<const Eigen::VectorXi>(indptr.data(), n + 1);
  m.skin_joints = Eigen::Map<const Eigen::VectorXi>(skin_joints.data(), skin_joints.size());
  m.skin_weights = Eigen::Map<const Eigen::VectorXd>(skin_weights.data(), skin_weights.size());

  m.faces.resize(spec.num_faces, 3);
  for (int f = 0; f < spec.num_faces; ++f) {
    for (int c = 0; c < 3; ++c) m.faces(f, c) = static_cast<int>(rng() % static_cast<unsigned>(n));
  }

  m.identity_basis.resize(3 * n, k);
  for (Eigen::Index i = 0; i < m.identity_basis.size(); ++i) m.identity_basis.data()[i] = 0.01 * normal(rng);
  m.identity_joint_basis.resize(3 * num_joints, k);
  for (Eigen::Index i = 0; i < m.identity_joint_basis.size(); ++i) {
    m.identity_joint_basis.data()[i] = 0.01 * normal(rng);
  }
  m.expression_basis.resize(3 * n, e);
  for (Eigen::Index i = 0; i < m.expression_basis.size(); ++i) m.expression_basis.data()[i] = 0.005 * normal(rng);
  return m;
}

tc::ModelParameters random_parameters(const tc::LbsModel& model, double pose_scale,
                                      std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  tc::ModelParameters p = tc::ModelParameters::zeros(model);
  for (Eigen::Index i = 0; i < p.pose.size(); ++i) p.pose[i] = pose_scale * normal(rng);
  for (Eigen::Index i = 0; i < p.identity.size(); ++i) p.identity[i] = normal(rng);
  for (Eigen::Index i = 0; i < p.expression.size(); ++i) p.expression[i] = normal(rng);
  for (int i = 0; i < 3; ++i) p.translation[i] = 0.5 * normal(rng);
  return p;
}

}  // namespace tc_test
