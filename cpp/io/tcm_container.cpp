#include "io/tcm_container.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "io/crc32.h"
#include "io/json_duplicates.h"

namespace tc {
namespace {

using Json = nlohmann::ordered_json;

constexpr char kMagic[8] = {'T', 'C', 'M', 'O', 'D', 'E', 'L', '\0'};
constexpr std::size_t kHeaderSize = 24;
constexpr std::size_t kAlignment = 8;

[[noreturn]] void fail(const std::string& path, const std::string& field, const std::string& what) {
  throw_model_file_error(path, field, what);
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

/// The offset of the first byte that does not belong to a well-formed UTF-8 sequence, or npos.
std::size_t first_invalid_utf8(const std::string& text) {
  std::size_t i = 0;
  const std::size_t n = text.size();
  while (i < n) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    int extra = c < 0x80 ? 0 : (c >> 5) == 0x6 ? 1 : (c >> 4) == 0xE ? 2 : (c >> 3) == 0x1E ? 3 : -1;
    if (extra < 0 || (extra == 1 && c < 0xC2) || i + extra >= n + (extra == 0 ? 1 : 0)) return i;
    for (int k = 1; k <= extra; ++k) {
      if (i + k >= n || (static_cast<unsigned char>(text[i + k]) >> 6) != 0x2) return i;
    }
    i += static_cast<std::size_t>(extra) + 1;
  }
  return std::string::npos;
}

}  // namespace

void throw_model_file_error(const std::string& path, const std::string& field, const std::string& what) {
  throw ModelFileError(path + ": " + field + ": " + what);
}

std::string shape_text(const std::vector<std::int64_t>& shape) {
  std::ostringstream s;
  s << "[";
  for (std::size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
  s << "]";
  return s.str();
}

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

std::vector<std::pair<std::string, StoredArray>> ModelContainer::arrays_under(const std::string& prefix) const {
  std::vector<std::pair<std::string, StoredArray>> out;
  for (const auto& item : arrays) {
    if (item.first.rfind(prefix, 0) == 0) out.emplace_back(item.first.substr(prefix.size()), item.second);
  }
  return out;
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
  const std::size_t bad = first_invalid_utf8(manifest_text);
  if (bad != std::string::npos) {
    char byte[8];
    std::snprintf(byte, sizeof(byte), "0x%02x", static_cast<unsigned char>(manifest_text[bad]));
    fail(path, "manifest", std::string("not UTF-8 text (byte ") + byte + " at " + std::to_string(bad) + ")");
  }
  Json manifest;
  std::string duplicate;
  try {
    manifest = parse_refusing_duplicates<Json>(manifest_text, &duplicate);
  } catch (const Json::exception& e) {
    fail(path, "manifest", std::string("invalid JSON: ") + e.what());
  }
  if (!duplicate.empty()) fail(path, "manifest", "key \"" + duplicate + "\" appears twice in one object");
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

}  // namespace tc
