#include "io/model_file.h"

#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>

namespace tc {
namespace {

using Json = nlohmann::ordered_json;

[[noreturn]] void fail(const std::string& path, const std::string& field, const std::string& what) {
  throw_model_file_error(path, field, what);
}

const StoredArray& require_array(const ModelContainer& container, const std::string& name,
                                 ArrayDType dtype, std::size_t ndim, const std::string& path) {
  const StoredArray* array = container.find(name);
  if (array == nullptr) fail(path, "arrays." + name, "missing (required by the model)");
  if (array->dtype != dtype) {
    fail(path, "arrays." + name + ".dtype",
         std::string("expected \"") + dtype_name(dtype) + "\", got \"" + dtype_name(array->dtype) +
             "\"");
  }
  if (array->shape.size() != ndim) {
    fail(path, "arrays." + name + ".shape",
         "expected " + std::to_string(ndim) + " dimensions, got " + shape_text(array->shape));
  }
  return *array;
}

void require_shape(const StoredArray& array, const std::string& name,
                   const std::vector<std::int64_t>& expected, const std::string& meaning,
                   const std::string& path) {
  if (array.shape != expected) {
    fail(path, "arrays." + name + ".shape",
         "expected " + shape_text(expected) + " (" + meaning + "), got " + shape_text(array.shape));
  }
}

std::vector<std::string> string_list(const Json& manifest, const std::string& key,
                                     std::int64_t expected_size, const std::string& meaning,
                                     const std::string& path) {
  const Json& value = manifest[key];
  if (!value.is_array()) fail(path, key, "expected a list of strings, got " + value.dump());
  std::vector<std::string> out;
  for (const Json& item : value) {
    if (!item.is_string()) fail(path, key, "expected strings, got " + item.dump());
    out.push_back(item.get<std::string>());
  }
  if (static_cast<std::int64_t>(out.size()) != expected_size) {
    fail(path, key,
         "expected " + std::to_string(expected_size) + " names (" + meaning + "), got " +
             std::to_string(out.size()));
  }
  return out;
}

StoredArray array_from_rows(const double* data, std::vector<std::int64_t> shape) {
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  return StoredArray::float64(std::move(shape), std::vector<double>(data, data + n));
}

StoredArray array_from_rows(const int* data, std::vector<std::int64_t> shape) {
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  return StoredArray::int32(std::move(shape), std::vector<std::int32_t>(data, data + n));
}

}  // namespace

ModelFile model_file_from_container(const ModelContainer& container, const std::string& path) {
  const Json manifest = Json::parse(container.manifest_json);  // already checked by the reader

  ModelFile result;
  if (!manifest.contains("name")) fail(path, "name", "missing");
  if (!manifest["name"].is_string()) fail(path, "name", "expected a string, got " + manifest["name"].dump());
  result.name = manifest["name"].get<std::string>();
  if (!manifest.contains("units")) fail(path, "units", "missing");
  if (manifest["units"] != "metre") {
    fail(path, "units", "expected \"metre\", got " + manifest["units"].dump());
  }
  if (!manifest.contains("joint_names")) fail(path, "joint_names", "missing");

  using D = ArrayDType;
  const StoredArray& vertices = require_array(container, "vertices", D::kFloat64, 2, path);
  const StoredArray& faces = require_array(container, "faces", D::kInt32, 2, path);
  const StoredArray& parents = require_array(container, "parents", D::kInt32, 1, path);
  const StoredArray& joints = require_array(container, "joints", D::kFloat64, 2, path);
  const StoredArray& indptr = require_array(container, "skin_indptr", D::kInt32, 1, path);
  const StoredArray& skin_joints = require_array(container, "skin_joints", D::kInt32, 1, path);
  const StoredArray& skin_weights = require_array(container, "skin_weights", D::kFloat64, 1, path);
  const StoredArray& identity = require_array(container, "identity_basis", D::kFloat64, 3, path);
  const StoredArray& identity_joint =
      require_array(container, "identity_joint_basis", D::kFloat64, 3, path);
  const StoredArray& expression = require_array(container, "expression_basis", D::kFloat64, 3, path);

  const std::int64_t n = vertices.shape[0];
  const std::int64_t f = faces.shape[0];
  const std::int64_t j = parents.shape[0];
  const std::int64_t nnz = skin_joints.shape[0];
  const std::int64_t k = identity.shape[2];
  const std::int64_t e = expression.shape[2];
  const std::int64_t int_max = std::numeric_limits<int>::max();
  if (3 * n > int_max || 3 * j > int_max || nnz > int_max || f > int_max) {
    fail(path, "arrays", "model too large for 32-bit indices");
  }
  require_shape(vertices, "vertices", {n, 3}, "N x 3", path);
  require_shape(faces, "faces", {f, 3}, "F x 3", path);
  require_shape(joints, "joints", {j, 3}, "J x 3, J from parents", path);
  require_shape(indptr, "skin_indptr", {n + 1}, "N + 1, N from vertices", path);
  require_shape(skin_weights, "skin_weights", {nnz}, "as skin_joints", path);
  require_shape(identity, "identity_basis", {n, 3, k}, "N x 3 x K", path);
  require_shape(identity_joint, "identity_joint_basis", {j, 3, k}, "J x 3 x K, K from identity_basis", path);
  require_shape(expression, "expression_basis", {n, 3, e}, "N x 3 x E", path);

  result.joint_names = string_list(manifest, "joint_names", j, "one per joint", path);
  if (manifest.contains("expression_names")) {
    result.expression_names =
        string_list(manifest, "expression_names", e, "one per expression unit", path);
  }

  LbsModel& model = result.model;
  model.vertices = Eigen::Map<const RowMatrixX3d>(vertices.f64.data(), n, 3);
  model.faces = Eigen::Map<const RowMatrixX3i>(faces.i32.data(), f, 3);
  model.parents = Eigen::Map<const Eigen::VectorXi>(parents.i32.data(), j);
  model.joints = Eigen::Map<const RowMatrixX3d>(joints.f64.data(), j, 3);
  model.skin_indptr = Eigen::Map<const Eigen::VectorXi>(indptr.i32.data(), n + 1);
  model.skin_joints = Eigen::Map<const Eigen::VectorXi>(skin_joints.i32.data(), nnz);
  model.skin_weights = Eigen::Map<const Eigen::VectorXd>(skin_weights.f64.data(), nnz);
  model.identity_basis = Eigen::Map<const RowMatrixXd>(identity.f64.data(), 3 * n, k);
  model.identity_joint_basis = Eigen::Map<const RowMatrixXd>(identity_joint.f64.data(), 3 * j, k);
  model.expression_basis = Eigen::Map<const RowMatrixXd>(expression.f64.data(), 3 * n, e);
  try {
    model.validate();
  } catch (const std::invalid_argument& error) {
    throw ModelFileError(path + ": arrays." + error.what());
  }

  static const std::set<std::string> kCoreKeys = {"format", "format_version", "name",
                                                  "units", "joint_names", "arrays"};
  for (const auto& item : manifest.items()) {
    if (kCoreKeys.count(item.key()) == 0) result.extra_fields[item.key()] = item.value().dump();
  }
  result.manifest_json = container.manifest_json;
  return result;
}

ModelFile load_model_file(const std::string& path) {
  return model_file_from_container(read_model_container(path), path);
}

void save_model_file(const std::string& path, const LbsModel& model, const ModelFileInfo& info) {
  model.validate();
  const std::int64_t n = model.num_vertices();
  const std::int64_t j = model.num_joints();
  const std::int64_t k = model.num_identity();
  const std::int64_t e = model.num_expressions();
  if (static_cast<std::int64_t>(info.joint_names.size()) != j) {
    throw std::invalid_argument("joint_names: expected " + std::to_string(j) + " names, got " +
                                std::to_string(info.joint_names.size()));
  }
  if (!info.expression_names.empty() && static_cast<std::int64_t>(info.expression_names.size()) != e) {
    throw std::invalid_argument("expression_names: expected " + std::to_string(e) +
                                " names, got " + std::to_string(info.expression_names.size()));
  }

  Json manifest;
  manifest["format"] = kModelFormatName;
  manifest["format_version"] = {kModelFormatMajor, kModelFormatMinor};
  manifest["name"] = info.name;
  manifest["units"] = "metre";
  manifest["joint_names"] = info.joint_names;
  if (!info.expression_names.empty()) manifest["expression_names"] = info.expression_names;
  Json extra;
  try {
    extra = Json::parse(info.extra_manifest_json);
  } catch (const Json::exception& error) {
    throw std::invalid_argument(std::string("extra_manifest_json: invalid JSON: ") + error.what());
  }
  if (!extra.is_object()) throw std::invalid_argument("extra_manifest_json: expected a JSON object");
  for (const auto& item : extra.items()) manifest[item.key()] = item.value();
  manifest.erase("arrays");

  const std::int64_t nnz = model.skin_joints.size();
  std::vector<std::pair<std::string, StoredArray>> arrays;
  arrays.emplace_back("vertices", array_from_rows(model.vertices.data(), {n, 3}));
  arrays.emplace_back("faces", array_from_rows(model.faces.data(), {model.faces.rows(), 3}));
  arrays.emplace_back("parents", array_from_rows(model.parents.data(), {j}));
  arrays.emplace_back("joints", array_from_rows(model.joints.data(), {j, 3}));
  arrays.emplace_back("skin_indptr", array_from_rows(model.skin_indptr.data(), {n + 1}));
  arrays.emplace_back("skin_joints", array_from_rows(model.skin_joints.data(), {nnz}));
  arrays.emplace_back("skin_weights", array_from_rows(model.skin_weights.data(), {nnz}));
  arrays.emplace_back("identity_basis", array_from_rows(model.identity_basis.data(), {n, 3, k}));
  arrays.emplace_back("identity_joint_basis",
                      array_from_rows(model.identity_joint_basis.data(), {j, 3, k}));
  arrays.emplace_back("expression_basis", array_from_rows(model.expression_basis.data(), {n, 3, e}));
  write_model_container(path, manifest.dump(), arrays);
}

}  // namespace tc
