// Reader and writer of the `.tcm` model container (docs/DESIGN.md, "Model file"): a 24-byte
// header, a JSON manifest, then a blob of little-endian arrays, each described in the manifest
// ("arrays": dtype, shape, offset, nbytes) and guarded by a CRC-32. Any arrays, checked against
// the manifest; what a model makes of them is model_file.h's (and frank_file.cpp's). Every error
// is a ModelFileError "<file>: <field>: <what>".
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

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
  /// The arrays named "<prefix><name>", as <name>, in order (a stitched file's parts).
  std::vector<std::pair<std::string, StoredArray>> arrays_under(const std::string& prefix) const;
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

/// Throws ModelFileError("<path>: <field>: <what>").
[[noreturn]] void throw_model_file_error(const std::string& path, const std::string& field, const std::string& what);

/// A shape as text: "[2, 3]".
std::string shape_text(const std::vector<std::int64_t>& shape);

}  // namespace tc
