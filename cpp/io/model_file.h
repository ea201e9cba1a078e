// Reader and writer of the `.tcm` model container (docs/DESIGN.md, "Model
// file"): a 24-byte header, a JSON manifest, then a blob of little-endian
// arrays, each described in the manifest and guarded by a CRC-32.
//
// Two layers: the container (any arrays, checked against the manifest) and
// the model (the arrays and keys an LbsModel needs, checked for shape and
// consistency). Every error is a ModelFileError "<file>: <field>: <what>".
#pragma once

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "model/lbs_model.h"

namespace tc {

class ModelFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The format version this reader implements: files with the same major and
/// a minor no newer than this are accepted.
constexpr int kModelFormatMajor = 1;
constexpr int kModelFormatMinor = 0;
constexpr char kModelFormatName[] = "totalcapture-model";

enum class ArrayDType { kFloat64, kInt32 };

/// "<f8" or "<i4".
const char* dtype_name(ArrayDType dtype);

/// One array of the blob, decoded. Exactly one of f64 / i32 holds the values
/// (row-major, prod(shape) entries), as dtype says.
struct StoredArray {
  ArrayDType dtype = ArrayDType::kFloat64;
  std::vector<std::int64_t> shape;
  std::vector<double> f64;
  std::vector<std::int32_t> i32;

  std::int64_t num_elements() const;
  static StoredArray float64(std::vector<std::int64_t> shape, std::vector<double> values);
  static StoredArray int32(std::vector<std::int64_t> shape, std::vector<std::int32_t> values);
};

/// A container read from disk: the raw manifest text (padding removed) and
/// the arrays in manifest order.
struct ModelContainer {
  std::string manifest_json;
  std::vector<std::pair<std::string, StoredArray>> arrays;

  /// nullptr when absent.
  const StoredArray* find(const std::string& name) const;
};

/// Reads and checks a container: header, exact file size, manifest JSON,
/// "format", "format_version" and every "arrays" entry (dtype, shape, offset,
/// nbytes, crc32). Throws ModelFileError.
ModelContainer read_model_container(const std::string& path);

/// Writes a container. `manifest_fields_json` is a JSON object holding every
/// manifest key but "arrays", which is generated from `arrays` (blob in the
/// given order, 8-byte aligned). Throws ModelFileError on I/O failure and
/// std::invalid_argument on a malformed manifest object or array.
void write_model_container(const std::string& path, const std::string& manifest_fields_json,
                           const std::vector<std::pair<std::string, StoredArray>>& arrays);

/// A model file, loaded and checked.
struct ModelFile {
  LbsModel model;
  std::string name;
  std::vector<std::string> joint_names;       // J names
  std::vector<std::string> expression_names;  // E names, or empty when absent
  /// The whole manifest text.
  std::string manifest_json;
  /// Manifest keys other than format, format_version, name, units,
  /// joint_names and arrays (e.g. "licence", "source", "metadata",
  /// "expression_names"), each mapped to its JSON text.
  std::map<std::string, std::string> extra_fields;
};

/// Checks the model keys and arrays of a container read from `path` (used
/// for messages) and builds the model. Throws ModelFileError.
ModelFile model_file_from_container(const ModelContainer& container, const std::string& path);

/// read_model_container + model_file_from_container.
ModelFile load_model_file(const std::string& path);

/// What a written model file says besides its arrays.
struct ModelFileInfo {
  std::string name;
  std::vector<std::string> joint_names;
  std::vector<std::string> expression_names;  // written when non-empty
  /// A JSON object whose keys are added to the manifest, overriding the
  /// generated ones (e.g. {"licence": "CC0-1.0", "source": {...}}).
  std::string extra_manifest_json = "{}";
};

/// Writes `model` (validated first) as a format 1.0 model file.
void save_model_file(const std::string& path, const LbsModel& model, const ModelFileInfo& info);

}  // namespace tc
