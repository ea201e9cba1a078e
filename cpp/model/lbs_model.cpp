#include "model/lbs_model.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tc {
namespace {

constexpr double kWeightSumTolerance = 1e-6;

[[noreturn]] void fail(const char* field, const std::string& what) {
  throw std::invalid_argument(std::string(field) + ": " + what);
}

template <typename Derived>
void require_finite(const char* field, const Eigen::DenseBase<Derived>& values) {
  const auto* data = values.derived().data();
  const Eigen::Index n = values.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!std::isfinite(data[i])) {
      std::ostringstream msg;
      msg << "contains a non-finite value (" << data[i] << ") at flat index " << i;
      fail(field, msg.str());
    }
  }
}

void require_rows(const char* field, Eigen::Index actual, Eigen::Index expected,
                  const char* meaning) {
  if (actual != expected) {
    std::ostringstream msg;
    msg << "expected " << expected << " rows (" << meaning << "), got " << actual;
    fail(field, msg.str());
  }
}

void require_size(const char* field, Eigen::Index actual, Eigen::Index expected,
                  const char* meaning) {
  if (actual != expected) {
    std::ostringstream msg;
    msg << "expected " << expected << " values (" << meaning << "), got " << actual;
    fail(field, msg.str());
  }
}

}  // namespace

void LbsModel::validate() const {
  const Eigen::Index n = vertices.rows();
  const Eigen::Index j = parents.size();
  const Eigen::Index k = identity_basis.cols();

  if (n < 1) fail("vertices", "the model has no vertices");
  require_finite("vertices", vertices);

  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int v = faces(f, c);
      if (v < 0 || v >= n) {
        std::ostringstream msg;
        msg << "face " << f << " refers to vertex " << v << ", outside [0, " << n << ")";
        fail("faces", msg.str());
      }
    }
  }

  if (j < 1) fail("parents", "the model has no joints");
  if (parents[0] != -1) {
    fail("parents", "parents[0] must be -1 (the root), got " + std::to_string(parents[0]));
  }
  for (Eigen::Index i = 1; i < j; ++i) {
    if (parents[i] < 0 || parents[i] >= i) {
      std::ostringstream msg;
      msg << "parents[" << i << "] = " << parents[i] << " must be in [0, " << i
          << ") (joints sorted so that each parent comes first)";
      fail("parents", msg.str());
    }
  }

  require_rows("joints", joints.rows(), j, "one per joint, as parents");
  require_finite("joints", joints);

  require_size("skin_indptr", skin_indptr.size(), n + 1, "number of vertices + 1");
  if (skin_indptr[0] != 0) {
    fail("skin_indptr", "skin_indptr[0] must be 0, got " + std::to_string(skin_indptr[0]));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (skin_indptr[i + 1] < skin_indptr[i]) {
      std::ostringstream msg;
      msg << "decreases at vertex " << i << " (" << skin_indptr[i] << " then "
          << skin_indptr[i + 1] << ")";
      fail("skin_indptr", msg.str());
    }
  }
  const Eigen::Index nnz = skin_indptr[n];
  require_size("skin_joints", skin_joints.size(), nnz, "skin_indptr[-1]");
  require_size("skin_weights", skin_weights.size(), nnz, "skin_indptr[-1]");
  for (Eigen::Index e = 0; e < nnz; ++e) {
    if (skin_joints[e] < 0 || skin_joints[e] >= j) {
      std::ostringstream msg;
      msg << "entry " << e << " is joint " << skin_joints[e] << ", outside [0, " << j << ")";
      fail("skin_joints", msg.str());
    }
  }
  require_finite("skin_weights", skin_weights);
  for (Eigen::Index i = 0; i < n; ++i) {
    double sum = 0.0;
    for (int e = skin_indptr[i]; e < skin_indptr[i + 1]; ++e) sum += skin_weights[e];
    if (!(std::abs(sum - 1.0) <= kWeightSumTolerance)) {
      std::ostringstream msg;
      msg.precision(17);
      msg << "weights of vertex " << i << " sum to " << sum;
      msg.precision(3);
      msg << ", expected 1 within " << kWeightSumTolerance;
      fail("skin_weights", msg.str());
    }
  }

  require_rows("identity_basis", identity_basis.rows(), 3 * n, "3 per vertex");
  require_finite("identity_basis", identity_basis);
  require_rows("identity_joint_basis", identity_joint_basis.rows(), 3 * j, "3 per joint");
  if (identity_joint_basis.cols() != k) {
    std::ostringstream msg;
    msg << "expected " << k << " components (as identity_basis), got "
        << identity_joint_basis.cols();
    fail("identity_joint_basis", msg.str());
  }
  require_finite("identity_joint_basis", identity_joint_basis);
  require_rows("expression_basis", expression_basis.rows(), 3 * n, "3 per vertex");
  require_finite("expression_basis", expression_basis);
}

ModelParameters ModelParameters::zeros(const LbsModel& model) {
  ModelParameters p;
  p.pose = Eigen::VectorXd::Zero(3 * model.num_joints());
  p.identity = Eigen::VectorXd::Zero(model.num_identity());
  p.expression = Eigen::VectorXd::Zero(model.num_expressions());
  p.translation.setZero();
  return p;
}

ModelParameters ModelParameters::from_vector(const LbsModel& model,
                                             const Eigen::VectorXd& packed) {
  if (packed.size() != model.num_params()) {
    std::ostringstream msg;
    msg << "params: expected " << model.num_params() << " values, got " << packed.size();
    throw std::invalid_argument(msg.str());
  }
  ModelParameters p;
  p.pose = packed.segment(model.pose_offset(), 3 * model.num_joints());
  p.identity = packed.segment(model.identity_offset(), model.num_identity());
  p.expression = packed.segment(model.expression_offset(), model.num_expressions());
  p.translation = packed.segment<3>(model.translation_offset());
  return p;
}

Eigen::VectorXd ModelParameters::to_vector() const {
  Eigen::VectorXd packed(pose.size() + identity.size() + expression.size() + 3);
  packed << pose, identity, expression, translation;
  return packed;
}

void ModelParameters::validate(const LbsModel& model) const {
  require_size("pose", pose.size(), 3 * model.num_joints(), "3 per joint");
  require_size("identity", identity.size(), model.num_identity(), "identity components");
  require_size("expression", expression.size(), model.num_expressions(), "expression units");
  require_finite("pose", pose);
  require_finite("identity", identity);
  require_finite("expression", expression);
  require_finite("translation", translation);
}

}  // namespace tc
