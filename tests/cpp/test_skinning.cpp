// Linear blend skinning: rest shape, analytic Jacobian against central
// differences, vertex subsets, thread-count determinism, validation.
#include <cmath>
#include <cstring>
#include <iostream>
#include <random>
#include <vector>

#include "model/rotation.h"
#include "model/skinning.h"
#include "random_model.h"
#include "test_harness.h"

namespace {

constexpr double kPi = 3.14159265358979323846;

tc_test::RandomModelSpec default_spec() { return {}; }  // 200 vertices, 8 joints, K=5, E=3

tc::LbsModel default_model() { return tc_test::make_random_model(default_spec(), 2024); }

/// Central-difference Jacobian of the selected posed vertices, (3n, P).
tc::RowMatrixXd numeric_jacobian(const tc::LbsModel& m, const tc::ModelParameters& p,
                                 tc::VertexSelection ids, double h) {
  const Eigen::VectorXd x = p.to_vector();
  const Eigen::Index n = static_cast<Eigen::Index>(ids.size(m));
  tc::RowMatrixXd jac(3 * n, m.num_params());
  for (int c = 0; c < m.num_params(); ++c) {
    // Vertices are linear in identity, expression and translation: a large
    // step there is exact and keeps rounding noise (eps |v| / h) small.
    const double step = c < m.identity_offset() ? h : 1e-3;
    Eigen::VectorXd xp = x, xm = x;
    xp[c] += step;
    xm[c] -= step;
    const tc::RowMatrixX3d vp = tc::posed_vertices(m, tc::ModelParameters::from_vector(m, xp), ids);
    const tc::RowMatrixX3d vm = tc::posed_vertices(m, tc::ModelParameters::from_vector(m, xm), ids);
    const tc::RowMatrixX3d d = (vp - vm) / (2 * step);
    jac.col(c) = Eigen::Map<const Eigen::VectorXd>(d.data(), 3 * n);
  }
  return jac;
}

/// Worst column-wise relative error ||a_c - f_c|| / max(||f_c||, floor).
double worst_column_error(const tc::RowMatrixXd& analytic, const tc::RowMatrixXd& numeric,
                          int* worst_column) {
  double worst = 0.0;
  for (Eigen::Index c = 0; c < analytic.cols(); ++c) {
    const double err = (analytic.col(c) - numeric.col(c)).norm() / std::max(numeric.col(c).norm(), 1e-6);
    if (err > worst) {
      worst = err;
      *worst_column = static_cast<int>(c);
    }
  }
  return worst;
}

/// Pose with every joint at `angle` radians about a random axis.
tc::ModelParameters fixed_angle_parameters(const tc::LbsModel& m, double angle, std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  tc::ModelParameters p = tc_test::random_parameters(m, 0.0, rng);
  for (int j = 0; j < m.num_joints(); ++j) {
    const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    p.pose.segment<3>(3 * j) = angle * axis;
  }
  return p;
}

TC_TEST(rest_pose_reproduces_template) {
  const tc::LbsModel m = default_model();
  tc::ModelParameters p = tc::ModelParameters::zeros(m);
  const tc::RowMatrixX3d v = tc::posed_vertices(m, p);
  TC_CHECK_LE((v - m.vertices).cwiseAbs().maxCoeff(), 1e-12);
  p.translation << 0.3, -1.0, 2.0;
  const tc::RowMatrixX3d vt = tc::posed_vertices(m, p);
  TC_CHECK_LE((vt.rowwise() - p.translation.transpose() - m.vertices).cwiseAbs().maxCoeff(), 1e-12);
}

TC_TEST(rest_pose_with_identity_and_expression_is_blended_template) {
  const tc::LbsModel m = default_model();
  std::mt19937 rng(3);
  tc::ModelParameters p = tc_test::random_parameters(m, 0.0, rng);
  p.translation.setZero();
  const tc::RowMatrixX3d v = tc::posed_vertices(m, p);
  const Eigen::VectorXd blended = Eigen::Map<const Eigen::VectorXd>(m.vertices.data(), 3 * m.num_vertices()) +
                                  m.identity_basis * p.identity + m.expression_basis * p.expression;
  TC_CHECK_LE((Eigen::Map<const Eigen::VectorXd>(v.data(), v.size()) - blended).cwiseAbs().maxCoeff(),
              1e-12);
}

TC_TEST(single_joint_rotation_rotates_rigidly_bound_vertices) {
  // Vertices weighted only to the root rotate about the root joint.
  const tc::LbsModel m = default_model();
  tc::ModelParameters p = tc::ModelParameters::zeros(m);
  p.pose.segment<3>(0) << 0.2, -0.4, 1.1;
  const Eigen::Matrix3d r = tc::rotation_from_angle_axis(p.pose.segment<3>(0));
  const tc::RowMatrixX3d v = tc::posed_vertices(m, p);
  int checked = 0;
  for (int i = 0; i < m.num_vertices(); ++i) {
    if (m.skin_indptr[i + 1] - m.skin_indptr[i] != 1 || m.skin_joints[m.skin_indptr[i]] != 0) continue;
    const Eigen::Vector3d j0 = m.joints.row(0).transpose();
    const Eigen::Vector3d expected = r * (m.vertices.row(i).transpose() - j0) + j0;
    TC_CHECK_LE((v.row(i).transpose() - expected).norm(), 1e-14);
    ++checked;
  }
  // Every joint is the home of ~25 vertices, a quarter of them single-influence.
  TC_CHECK(checked > 0);
}

TC_TEST(jacobian_matches_central_differences) {
  const tc::LbsModel m = default_model();
  std::mt19937 rng(99);
  std::vector<tc::ModelParameters> cases;
  cases.push_back(tc::ModelParameters::zeros(m));               // exact rest pose
  cases.push_back(tc_test::random_parameters(m, 1e-9, rng));     // near zero angles
  cases.push_back(tc_test::random_parameters(m, 0.5, rng));      // typical
  cases.push_back(tc_test::random_parameters(m, 1.2, rng));      // large
  cases.push_back(fixed_angle_parameters(m, kPi - 1e-3, rng));   // about pi
  cases.push_back(fixed_angle_parameters(m, kPi, rng));          // exactly pi
  cases.push_back(fixed_angle_parameters(m, 5e-3, rng));         // small-angle series branch
  for (std::size_t c = 0; c < cases.size(); ++c) {
    const tc::PosedVerticesWithJacobian result = tc::posed_vertices_with_jacobian(m, cases[c]);
    const tc::RowMatrixXd numeric = numeric_jacobian(m, cases[c], tc::VertexSelection::all(), 1e-6);
    int column = -1;
    const double err = worst_column_error(result.jacobian, numeric, &column);
    std::cout << "    case " << c << ": worst column " << column << ", relative error " << err << "\n";
    if (!(err <= 1e-6)) {
      std::ostringstream what;
      what << "case " << c << ": column " << column << " relative error " << err;
      tc_test::record_failure(__FILE__, __LINE__, what.str());
    }
    // The vertices returned with the Jacobian are the forward vertices.
    TC_CHECK(result.vertices == tc::posed_vertices(m, cases[c]));
  }
}

TC_TEST(jacobian_of_a_model_without_identity_or_expression) {
  tc_test::RandomModelSpec spec;
  spec.num_identity = 0;
  spec.num_expressions = 0;
  spec.num_vertices = 60;
  const tc::LbsModel m = tc_test::make_random_model(spec, 8);
  TC_CHECK(m.num_params() == 3 * 8 + 3);
  std::mt19937 rng(5);
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.7, rng);
  const tc::PosedVerticesWithJacobian result = tc::posed_vertices_with_jacobian(m, p);
  int column = -1;
  TC_CHECK_LE(worst_column_error(result.jacobian, numeric_jacobian(m, p, tc::VertexSelection::all(), 1e-6),
                                 &column),
              1e-6);
}

TC_TEST(subset_equals_rows_of_full_evaluation) {
  const tc::LbsModel m = default_model();
  std::mt19937 rng(12);
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.6, rng);
  const std::vector<std::int32_t> ids = {199, 0, 17, 17, 42, 3, 150, 42};
  const tc::RowMatrixX3d full = tc::posed_vertices(m, p);
  const tc::RowMatrixX3d sub = tc::posed_vertices(m, p, tc::VertexSelection::of(ids));
  const tc::PosedVerticesWithJacobian full_j = tc::posed_vertices_with_jacobian(m, p);
  const tc::PosedVerticesWithJacobian sub_j =
      tc::posed_vertices_with_jacobian(m, p, tc::VertexSelection::of(ids));
  TC_REQUIRE(sub.rows() == static_cast<Eigen::Index>(ids.size()));
  for (std::size_t r = 0; r < ids.size(); ++r) {
    TC_CHECK(sub.row(r) == full.row(ids[r]));
    TC_CHECK(sub_j.vertices.row(r) == full.row(ids[r]));
    TC_CHECK(sub_j.jacobian.middleRows<3>(3 * r) == full_j.jacobian.middleRows<3>(3 * ids[r]));
  }
  const std::vector<std::int32_t> none;
  TC_CHECK(tc::posed_vertices(m, p, tc::VertexSelection::of(none)).rows() == 0);
}

TC_TEST(precomputed_rest_shape_gives_identical_vertices) {
  const tc::LbsModel m = default_model();
  std::mt19937 rng(21);
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.7, rng);
  const tc::RowMatrixX3d rest = tc::rest_shape(m, p);
  const tc::KinematicState state = tc::forward_kinematics(m, p, false);
  tc::RowMatrixX3d from_rest(m.num_vertices(), 3);
  tc::skin_rest_shape_into(m, state, rest.data(), tc::VertexSelection::all(), from_rest.data(), 2);
  const tc::RowMatrixX3d direct = tc::posed_vertices(m, p);
  TC_CHECK(std::memcmp(from_rest.data(), direct.data(), sizeof(double) * direct.size()) == 0);
  // Forward and forward-with-Jacobian agree bit for bit too.
  const tc::PosedVerticesWithJacobian with_jacobian = tc::posed_vertices_with_jacobian(m, p);
  TC_CHECK(std::memcmp(with_jacobian.vertices.data(), direct.data(), sizeof(double) * direct.size()) == 0);
  const std::vector<std::int32_t> ids = {5, 9, 5};
  const tc::RowMatrixX3d rest_sub = tc::rest_shape(m, p, tc::VertexSelection::of(ids));
  for (std::size_t r = 0; r < ids.size(); ++r) TC_CHECK(rest_sub.row(r) == rest.row(ids[r]));
}

TC_TEST(identity_rest_rows_give_identical_vertices_and_jacobians) {
  const tc::LbsModel m = default_model();
  std::mt19937 rng(33);
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.7, rng);
  const std::vector<std::int32_t> ids = {7, 120, 3, 199};
  const tc::KinematicState state = tc::forward_kinematics(m, p, true);
  // Rows of the vertices asked for only; the others stay as they were (NaN here).
  std::vector<double> rest(3 * m.num_vertices(), std::nan(""));
  tc::identity_rest_into(m, p, tc::VertexSelection::of(ids), rest.data());
  TC_CHECK(std::isnan(rest[0]) && !std::isnan(rest[3 * 7]));
  const std::size_t n = ids.size();
  std::vector<double> direct(3 * n), cached(3 * n), jd(3 * n * m.num_params()), jc(jd.size());
  tc::skin_vertices_into(m, state, p, tc::VertexSelection::of(ids), direct.data());
  tc::skin_vertices_into(m, state, p, tc::VertexSelection::of(ids), cached.data(), 1, rest.data());
  TC_CHECK(std::memcmp(direct.data(), cached.data(), sizeof(double) * direct.size()) == 0);
  tc::skin_vertices_with_jacobian_into(m, state, p, tc::VertexSelection::of(ids), cached.data(), jc.data(), 1, {},
                                       rest.data());
  tc::skin_vertices_with_jacobian_into(m, state, p, tc::VertexSelection::of(ids), direct.data(), jd.data());
  TC_CHECK(std::memcmp(direct.data(), cached.data(), sizeof(double) * direct.size()) == 0);
  TC_CHECK(std::memcmp(jd.data(), jc.data(), sizeof(double) * jd.size()) == 0);
  // The rows are what is skinned: moved rows move the posed vertices.
  for (std::int32_t v : ids) rest[3 * v] += 0.01;
  tc::skin_vertices_into(m, state, p, tc::VertexSelection::of(ids), cached.data(), 1, rest.data());
  for (std::size_t i = 0; i < n; ++i) {
    double d2 = 0;
    for (int c = 0; c < 3; ++c) d2 += (cached[3 * i + c] - direct[3 * i + c]) * (cached[3 * i + c] - direct[3 * i + c]);
    TC_CHECK(d2 > 1e-6);  // a rigidly skinned 1 cm shift stays ~1 cm
  }
}

TC_TEST(jacobian_columns_fill_only_what_is_asked) {
  const tc::LbsModel m = default_model();  // K = 5 identity, E = 3 expression columns
  std::mt19937 rng(34);
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.7, rng);
  const std::vector<std::int32_t> ids = {11, 0, 150};
  const tc::KinematicState state = tc::forward_kinematics(m, p, true);
  const std::size_t rows = 3 * ids.size();
  const int np = m.num_params();
  std::vector<double> v(rows), full(rows * np), part(rows * np, 7.0);
  tc::skin_vertices_with_jacobian_into(m, state, p, tc::VertexSelection::of(ids), v.data(), full.data());
  tc::skin_vertices_with_jacobian_into(m, state, p, tc::VertexSelection::of(ids), v.data(), part.data(), 1,
                                       tc::JacobianColumns{4, false});  // 4: the 4-wide loop, then column 4 skipped
  const int id0 = m.identity_offset(), ex0 = m.expression_offset();
  for (std::size_t r = 0; r < rows; ++r) {
    for (int c = 0; c < np; ++c) {
      const bool skipped = (c >= id0 + 4 && c < ex0) || (c >= ex0 && c < ex0 + m.num_expressions());
      if (skipped) {
        TC_CHECK(part[r * np + c] == 7.0);  // untouched
      } else {
        TC_CHECK(part[r * np + c] == full[r * np + c]);
      }
    }
  }
}

TC_TEST(thread_counts_give_bit_identical_results) {
  tc_test::RandomModelSpec spec;
  spec.num_vertices = 1001;  // not divisible by the thread counts
  const tc::LbsModel m = tc_test::make_random_model(spec, 77);
  std::mt19937 rng(6);
  const tc::ModelParameters p = tc_test::random_parameters(m, 0.9, rng);
  const tc::RowMatrixX3d v1 = tc::posed_vertices(m, p, tc::VertexSelection::all(), 1);
  const tc::PosedVerticesWithJacobian j1 = tc::posed_vertices_with_jacobian(m, p, tc::VertexSelection::all(), 1);
  for (int threads : {2, 3, 8}) {
    const tc::RowMatrixX3d v = tc::posed_vertices(m, p, tc::VertexSelection::all(), threads);
    const tc::PosedVerticesWithJacobian j = tc::posed_vertices_with_jacobian(m, p, tc::VertexSelection::all(), threads);
    TC_CHECK(std::memcmp(v.data(), v1.data(), sizeof(double) * v.size()) == 0);
    TC_CHECK(std::memcmp(j.vertices.data(), j1.vertices.data(), sizeof(double) * v.size()) == 0);
    TC_CHECK(std::memcmp(j.jacobian.data(), j1.jacobian.data(), sizeof(double) * j.jacobian.size()) == 0);
  }
}

TC_TEST(bad_vertex_ids_are_refused) {
  const tc::LbsModel m = default_model();
  const tc::ModelParameters p = tc::ModelParameters::zeros(m);
  const std::vector<std::int32_t> too_big = {0, 200};
  const std::vector<std::int32_t> negative = {-1};
  TC_CHECK_THROWS(tc::posed_vertices(m, p, tc::VertexSelection::of(too_big)), std::invalid_argument,
                  "vertex_ids: id 200 at position 1");
  TC_CHECK_THROWS(tc::posed_vertices_with_jacobian(m, p, tc::VertexSelection::of(negative)),
                  std::invalid_argument, "vertex_ids: id -1");
}

TC_TEST(validate_names_the_bad_field) {
  const tc::LbsModel good = default_model();
  good.validate();
  {
    tc::LbsModel m = good;
    m.parents[3] = 5;
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "parents: parents[3] = 5");
  }
  {
    tc::LbsModel m = good;
    m.parents[0] = 0;
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "parents: ");
  }
  {
    tc::LbsModel m = good;
    m.skin_weights[0] += 1e-3;
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "skin_weights: weights of vertex 0 sum");
  }
  {
    tc::LbsModel m = good;
    m.skin_weights[0] += 1e-8;  // within tolerance
    m.validate();
  }
  {
    tc::LbsModel m = good;
    m.skin_joints[5] = 8;
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "skin_joints: entry 5 is joint 8");
  }
  {
    tc::LbsModel m = good;
    m.vertices(7, 1) = std::nan("");
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "vertices: contains a non-finite");
  }
  {
    tc::LbsModel m = good;
    m.identity_basis(4, 2) = INFINITY;
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "identity_basis: contains a non-finite");
  }
  {
    tc::LbsModel m = good;
    m.faces(2, 1) = 200;
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "faces: face 2 refers to vertex 200");
  }
  {
    tc::LbsModel m = good;
    m.identity_joint_basis.conservativeResize(Eigen::NoChange, 4);
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "identity_joint_basis: expected 5 components");
  }
  {
    tc::LbsModel m = good;
    m.expression_basis.conservativeResize(m.expression_basis.rows() - 3, Eigen::NoChange);
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "expression_basis: expected 600 rows");
  }
  {
    tc::LbsModel m = good;
    m.joints.conservativeResize(7, Eigen::NoChange);
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "joints: expected 8 rows");
  }
  {
    tc::LbsModel m = good;
    m.skin_indptr[1] = m.skin_indptr[2] + 1;
    TC_CHECK_THROWS(m.validate(), std::invalid_argument, "skin_indptr: decreases at vertex 1");
  }
}

}  // namespace
