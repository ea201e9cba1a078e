// Checks on a real model file given by the TC_TEST_MODEL environment
// variable; every test is skipped when it is not set.
#include <cstdlib>
#include <iostream>
#include <random>
#include <string>

#include "io/model_file.h"
#include "model/skinning.h"
#include "random_model.h"
#include "test_harness.h"

namespace {

std::string model_path() {
  const char* path = std::getenv("TC_TEST_MODEL");
  if (path == nullptr || *path == '\0') TC_SKIP("TC_TEST_MODEL is not set");
  return path;
}

TC_TEST(real_model_loads_and_rest_pose_is_template) {
  const std::string path = model_path();
  const tc::ModelFile file = tc::load_model_file(path);
  const tc::LbsModel& m = file.model;
  std::cout << "    " << path << ": " << file.name << ", N=" << m.num_vertices()
            << " J=" << m.num_joints() << " K=" << m.num_identity() << " E=" << m.num_expressions()
            << std::endl;
  TC_CHECK(static_cast<int>(file.joint_names.size()) == m.num_joints());
  const tc::RowMatrixX3d v = tc::posed_vertices(m, tc::ModelParameters::zeros(m));
  TC_CHECK_LE((v - m.vertices).cwiseAbs().maxCoeff(), 1e-12);
}

TC_TEST(real_model_jacobian_matches_central_differences) {
  const std::string path = model_path();
  const tc::LbsModel m = tc::load_model_file(path).model;
  std::mt19937 rng(1);
  for (int trial = 0; trial < 3; ++trial) {  // three random poses, identities, expressions
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.2 + 0.3 * trial, rng);
  std::vector<std::int32_t> ids;
  for (int i = 0; i < 40; ++i) ids.push_back(static_cast<std::int32_t>(rng() % m.num_vertices()));
  const tc::VertexSelection sel = tc::VertexSelection::of(ids);
  const tc::PosedVerticesWithJacobian result = tc::posed_vertices_with_jacobian(m, p, sel, 2);
  const Eigen::VectorXd x = p.to_vector();
  const double h = 1e-6;
  double worst = 0.0, worst_norm = 0.0, worst_abs = 0.0;
  int worst_column = -1;
  for (int c = 0; c < m.num_params(); ++c) {
    // Vertices are linear in identity, expression and translation: a large
    // step there is exact and keeps rounding noise (eps |v| / h) small.
    const double step = c < m.identity_offset() ? h : 1e-3;
    Eigen::VectorXd xp = x, xm = x;
    xp[c] += step;
    xm[c] -= step;
    const tc::RowMatrixX3d d = (tc::posed_vertices(m, tc::ModelParameters::from_vector(m, xp), sel) -
                                tc::posed_vertices(m, tc::ModelParameters::from_vector(m, xm), sel)) /
                               (2 * step);
    const Eigen::VectorXd numeric = Eigen::Map<const Eigen::VectorXd>(d.data(), d.size());
    const double err = (result.jacobian.col(c) - numeric).norm() / std::max(numeric.norm(), 1e-6);
    if (err > worst) {
      worst = err;
      worst_column = c;
      worst_norm = numeric.norm();
      worst_abs = (result.jacobian.col(c) - numeric).norm();
    }
  }
  std::cout << "    pose " << trial << ": worst column " << worst_column << ": relative error " << worst
            << " (norm " << worst_norm << ", absolute " << worst_abs << ")" << std::endl;
  TC_CHECK_LE(worst, 1e-6);
  }
}

}  // namespace
