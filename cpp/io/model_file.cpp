#include "io/model_file.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "io/crc32.h"

namespace tc {
namespace {

using Json = nlohmann::ordered_json;

constexpr char kMagic[8] = {'T', 'C', 'M', 'O', 'D', 'E', 'L', '\0'};
constexpr std::size_t kHeaderSize = 24;
constexpr std::size_t kAlignment = 8;

[[noreturn]] void fail(const std::string& path, const std::string& field, const std::string& what) {
  throw ModelFileError(path + ": " + field + ": " + what);
}

bool host_is_little_endian() {
  const std::uint16_t probe = 1;
  unsigned char first;
  std::memcpy(&first, &probe, 1);
  return first == 1;
}

std::uint64_t read_u64_le(const unsigned char* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

void append_u64_le(std::string* out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xFFu));
}

std::size_t itemsize(ArrayDType dtype) { return dtype == ArrayDType::kFloat64 ? 8 : 4; }

/// Copies n little-endian items of `size` bytes into `dst` (host order).
void copy_from_le(void* dst, const unsigned char* src, std::size_t n, std::size_t size) {
  if (n == 0) return;
  std::memcpy(dst, src, n * size);
  if (!host_is_little_endian()) {
    auto* bytes = static_cast<unsigned char*>(dst);
    for (std::size_t i = 0; i < n; ++i) std::reverse(bytes + i * size, bytes + (i + 1) * size);
  }
}

void append_le(std::string* out, const void* src, std::size_t n, std::size_t size) {
  if (n == 0) return;
  const std::size_t start = out->size();
  out->append(static_cast<const char*>(src), n * size);
  if (!host_is_little_endian()) {
    for (std::size_t i = 0; i < n; ++i) {
      std::reverse(out->begin() + static_cast<std::ptrdiff_t>(start + i * size),
                   out->begin() + static_cast<std::ptrdiff_t>(start + (i + 1) * size));
    }
  }
}

std::string shape_text(const std::vector<std::int64_t>& shape) {
  std::ostringstream s;
  s << "[";
  for (std::size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
  s << "]";
  return s.str();
}

std::string hex32(std::uint32_t v) {
  std::ostringstream s;
  s << "0x" << std::hex;
  s.width(8);
  s.fill('0');
  s << v;
  return s.str();
}

/// A non-negative JSON integer (not a float, not a bool).
bool as_unsigned(const Json& value, std::uint64_t* out) {
  if (value.is_number_unsigned()) {
    *out = value.get<std::uint64_t>();
    return true;
  }
  if (value.is_number_integer() && value.get<std::int64_t>() >= 0) {
    *out = static_cast<std::uint64_t>(value.get<std::int64_t>());
    return true;
  }
  return false;
}

std::vector<char> read_file_bytes(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) fail(path, "file", "is a directory, not a model file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "file", "cannot be opened for reading");
  try {
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) fail(path, "file", "read error");
    return bytes;
  } catch (const std::ios_base::failure& error) {
    fail(path, "file", std::string("read error: ") + error.what());
  }
}

void check_format(const Json& manifest, const std::string& path) {
  if (!manifest.contains("format")) fail(path, "format", "missing");
  const Json& format = manifest["format"];
  if (!format.is_string() || format.get<std::string>() != kModelFormatName) {
    fail(path, "format", std::string("expected \"") + kModelFormatName + "\", got " + format.dump());
  }
  if (!manifest.contains("format_version")) fail(path, "format_version", "missing");
  const Json& version = manifest["format_version"];
  std::uint64_t major = 0, minor = 0;
  if (!version.is_array() || version.size() != 2 || !as_unsigned(version[0], &major) ||
      !as_unsigned(version[1], &minor)) {
    fail(path, "format_version", "expected [major, minor] (two non-negative integers), got " +
                                     version.dump());
  }
  const std::string supported =
      " (this reader supports " + std::to_string(kModelFormatMajor) + "." +
      std::to_string(kModelFormatMinor) + ")";
  if (major != static_cast<std::uint64_t>(kModelFormatMajor)) {
    fail(path, "format_version", "major version " + std::to_string(major) + " is not supported" +
                                     supported);
  }
  if (minor > static_cast<std::uint64_t>(kModelFormatMinor)) {
    fail(path, "format_version", "version " + std::to_string(major) + "." +
                                     std::to_string(minor) + " is newer than this reader" +
                                     supported);
  }
}

StoredArray decode_array(const std::string& name, const Json& entry, const unsigned char* blob,
                         std::uint64_t blob_size, const std::string& path) {
  const std::string field = "arrays." + name;
  if (!entry.is_object()) fail(path, field, "expected an object, got " + entry.dump());
  for (const char* key : {"dtype", "shape", "offset", "nbytes", "crc32"}) {
    if (!entry.contains(key)) fail(path, field + "." + key, "missing");
  }
  StoredArray array;
  const Json& dtype = entry["dtype"];
  if (dtype == "<f8") {
    array.dtype = ArrayDType::kFloat64;
  } else if (dtype == "<i4") {
    array.dtype = ArrayDType::kInt32;
  } else {
    fail(path, field + ".dtype", "expected \"<f8\" or \"<i4\", got " + dtype.dump());
  }

  const Json& shape = entry["shape"];
  if (!shape.is_array()) fail(path, field + ".shape", "expected a list, got " + shape.dump());
  std::uint64_t count = 1;
  for (const Json& dim : shape) {
    std::uint64_t d = 0;
    if (!as_unsigned(dim, &d)) {
      fail(path, field + ".shape", "expected non-negative integers, got " + shape.dump());
    }
    // Any array larger than the blob is refused below; this only keeps the
    // product from overflowing.
    if (d != 0 && count > (std::numeric_limits<std::uint64_t>::max() / 16) / d) {
      fail(path, field + ".shape", "too large: " + shape.dump());
    }
    count *= d;
    array.shape.push_back(static_cast<std::int64_t>(d));
  }

  std::uint64_t offset = 0, nbytes = 0, crc = 0;
  if (!as_unsigned(entry["offset"], &offset)) {
    fail(path, field + ".offset", "expected a non-negative integer, got " + entry["offset"].dump());
  }
  if (!as_unsigned(entry["nbytes"], &nbytes)) {
    fail(path, field + ".nbytes", "expected a non-negative integer, got " + entry["nbytes"].dump());
  }
  if (!as_unsigned(entry["crc32"], &crc) || crc > 0xFFFFFFFFull) {
    fail(path, field + ".crc32", "expected an unsigned 32-bit integer, got " + entry["crc32"].dump());
  }
  const std::uint64_t expected_nbytes = count * itemsize(array.dtype);
  if (nbytes != expected_nbytes) {
    fail(path, field + ".nbytes",
         std::to_string(nbytes) + " does not match shape " + shape_text(array.shape) + " of " +
             dtype.get<std::string>() + " (" + std::to_string(expected_nbytes) + " bytes)");
  }
  if (offset % kAlignment != 0) {
    fail(path, field + ".offset", std::to_string(offset) + " is not a multiple of 8");
  }
  if (offset > blob_size || nbytes > blob_size - offset) {
    fail(path, field + ".offset",
         "bytes [" + std::to_string(offset) + ", " + std::to_string(offset + nbytes) +
             ") run past the end of the blob (" + std::to_string(blob_size) + " bytes)");
  }
  const unsigned char* bytes = blob + offset;
  const std::uint32_t actual_crc = crc32(bytes, static_cast<std::size_t>(nbytes));
  if (actual_crc != static_cast<std::uint32_t>(crc)) {
    fail(path, field + ".crc32",
         "checksum mismatch: manifest says " + hex32(static_cast<std::uint32_t>(crc)) +
             ", data has " + hex32(actual_crc) + " (corrupt file)");
  }
  const std::size_t n = static_cast<std::size_t>(count);
  if (array.dtype == ArrayDType::kFloat64) {
    array.f64.resize(n);
    copy_from_le(array.f64.data(), bytes, n, 8);
  } else {
    array.i32.resize(n);
    copy_from_le(array.i32.data(), bytes, n, 4);
  }
  return array;
}

// ---------------------------------------------------------------- model layer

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

const char* dtype_name(ArrayDType dtype) {
  return dtype == ArrayDType::kFloat64 ? "<f8" : "<i4";
}

std::int64_t StoredArray::num_elements() const {
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

StoredArray StoredArray::float64(std::vector<std::int64_t> shape, std::vector<double> values) {
  StoredArray a;
  a.dtype = ArrayDType::kFloat64;
  a.shape = std::move(shape);
  a.f64 = std::move(values);
  return a;
}

StoredArray StoredArray::int32(std::vector<std::int64_t> shape, std::vector<std::int32_t> values) {
  StoredArray a;
  a.dtype = ArrayDType::kInt32;
  a.shape = std::move(shape);
  a.i32 = std::move(values);
  return a;
}

const StoredArray* ModelContainer::find(const std::string& name) const {
  for (const auto& entry : arrays) {
    if (entry.first == name) return &entry.second;
  }
  return nullptr;
}

ModelContainer read_model_container(const std::string& path) {
  const std::vector<char> file = read_file_bytes(path);
  const auto* data = reinterpret_cast<const unsigned char*>(file.data());
  const std::uint64_t size = file.size();
  if (size < kHeaderSize) {
    fail(path, "header", "file is " + std::to_string(size) + " bytes, shorter than the " +
                             std::to_string(kHeaderSize) + "-byte header (truncated?)");
  }
  if (std::memcmp(data, kMagic, sizeof(kMagic)) != 0) {
    fail(path, "magic", "not a totalcapture model file (expected bytes \"TCMODEL\\0\")");
  }
  const std::uint64_t manifest_length = read_u64_le(data + 8);
  const std::uint64_t blob_length = read_u64_le(data + 16);
  if (manifest_length % kAlignment != 0) {
    fail(path, "manifest_length", std::to_string(manifest_length) + " is not a multiple of 8");
  }
  if (manifest_length > size || blob_length > size ||
      kHeaderSize + manifest_length + blob_length != size) {
    fail(path, "file_size",
         "header announces 24 + " + std::to_string(manifest_length) + " + " +
             std::to_string(blob_length) + " bytes, file has " + std::to_string(size) +
             " (truncated or trailing bytes)");
  }

  ModelContainer container;
  std::string manifest_text(file.data() + kHeaderSize, static_cast<std::size_t>(manifest_length));
  const std::size_t last = manifest_text.find_last_not_of(' ');
  manifest_text.erase(last == std::string::npos ? 0 : last + 1);
  Json manifest;
  try {
    manifest = Json::parse(manifest_text);
  } catch (const Json::exception& e) {
    fail(path, "manifest", std::string("invalid JSON: ") + e.what());
  }
  if (!manifest.is_object()) fail(path, "manifest", "expected a JSON object");
  check_format(manifest, path);

  if (!manifest.contains("arrays")) fail(path, "arrays", "missing");
  const Json& arrays = manifest["arrays"];
  if (!arrays.is_object()) fail(path, "arrays", "expected an object mapping names to arrays");
  const unsigned char* blob = data + kHeaderSize + manifest_length;
  for (const auto& item : arrays.items()) {
    container.arrays.emplace_back(item.key(),
                                  decode_array(item.key(), item.value(), blob, blob_length, path));
  }
  container.manifest_json = std::move(manifest_text);
  return container;
}

void write_model_container(const std::string& path, const std::string& manifest_fields_json,
                           const std::vector<std::pair<std::string, StoredArray>>& arrays) {
  Json manifest;
  try {
    manifest = Json::parse(manifest_fields_json);
  } catch (const Json::exception& e) {
    throw std::invalid_argument(std::string("manifest_fields_json: invalid JSON: ") + e.what());
  }
  if (!manifest.is_object()) {
    throw std::invalid_argument("manifest_fields_json: expected a JSON object");
  }

  std::string blob;
  Json entries = Json::object();
  for (const auto& [name, array] : arrays) {
    const std::size_t n = static_cast<std::size_t>(array.num_elements());
    const std::size_t stored = array.dtype == ArrayDType::kFloat64 ? array.f64.size() : array.i32.size();
    if (stored != n) {
      throw std::invalid_argument("arrays." + name + ": holds " + std::to_string(stored) +
                                  " values, shape " + shape_text(array.shape) + " needs " +
                                  std::to_string(n));
    }
    blob.resize((blob.size() + kAlignment - 1) / kAlignment * kAlignment, '\0');
    const std::size_t offset = blob.size();
    if (array.dtype == ArrayDType::kFloat64) {
      append_le(&blob, array.f64.data(), n, 8);
    } else {
      append_le(&blob, array.i32.data(), n, 4);
    }
    const std::size_t nbytes = blob.size() - offset;
    Json entry;
    entry["dtype"] = dtype_name(array.dtype);
    entry["shape"] = array.shape;
    entry["offset"] = offset;
    entry["nbytes"] = nbytes;
    entry["crc32"] = crc32(blob.data() + offset, nbytes);
    entries[name] = std::move(entry);
  }
  blob.resize((blob.size() + kAlignment - 1) / kAlignment * kAlignment, '\0');
  manifest["arrays"] = std::move(entries);

  std::string manifest_text = manifest.dump();
  manifest_text.resize((manifest_text.size() + kAlignment - 1) / kAlignment * kAlignment, ' ');

  std::string header(kMagic, sizeof(kMagic));
  append_u64_le(&header, manifest_text.size());
  append_u64_le(&header, blob.size());

  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) fail(path, "file", "cannot be opened for writing");
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  out.write(manifest_text.data(), static_cast<std::streamsize>(manifest_text.size()));
  out.write(blob.data(), static_cast<std::streamsize>(blob.size()));
  out.close();
  if (!out) fail(path, "file", "write error");
}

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
