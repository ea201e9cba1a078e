// The .tcm container: CRC-32, round trip, and refusal of damaged files with
// an error naming the file and the field.
#include <cstdio>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/crc32.h"
#include "io/model_file.h"
#include "random_model.h"
#include "test_harness.h"

namespace {

using Json = nlohmann::ordered_json;

std::vector<std::string> joint_names(int n) {
  std::vector<std::string> names;
  for (int j = 0; j < n; ++j) names.push_back("joint_" + std::to_string(j));
  return names;
}

tc::LbsModel small_model() { return tc_test::make_random_model({}, 31); }

tc::ModelFileInfo small_info() {
  tc::ModelFileInfo info;
  info.name = "random-test-body";
  info.joint_names = joint_names(8);
  info.expression_names = {"smile", "blink", "jaw_open"};
  info.extra_manifest_json = R"({"licence": "CC0-1.0", "source": {"generator": "test_model_file"}})";
  return info;
}

/// A fresh path in the test's working directory.
std::string temp_path(const std::string& stem) { return "test_model_file_" + stem + ".tcm"; }

std::string write_good_file(const std::string& stem) {
  const std::string path = temp_path(stem);
  tc::save_model_file(path, small_model(), small_info());
  return path;
}

std::vector<char> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<char>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void write_bytes(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::uint64_t u64_at(const std::vector<char>& bytes, std::size_t offset) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(bytes[offset + i]);
  return v;
}

Json manifest_of(const std::vector<char>& bytes) {
  return Json::parse(std::string(bytes.data() + 24, u64_at(bytes, 8)));
}

/// Rewrites the manifest of a file (keeping its blob), re-padding it.
void rewrite_manifest(const std::string& path, const std::function<void(Json&)>& edit) {
  const std::vector<char> bytes = read_bytes(path);
  const std::uint64_t l = u64_at(bytes, 8);
  const std::uint64_t b = u64_at(bytes, 16);
  Json manifest = manifest_of(bytes);
  edit(manifest);
  std::string text = manifest.dump();
  text.resize((text.size() + 7) / 8 * 8, ' ');
  std::vector<char> out(bytes.begin(), bytes.begin() + 8);
  for (std::uint64_t v : {static_cast<std::uint64_t>(text.size()), b}) {
    for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  }
  out.insert(out.end(), text.begin(), text.end());
  out.insert(out.end(), bytes.begin() + 24 + static_cast<std::ptrdiff_t>(l), bytes.end());
  write_bytes(path, out);
}

/// Loading `path` fails with "<path>: <field>: ..." where the message also
/// contains `detail`.
void expect_load_error(const std::string& path, const std::string& field, const std::string& detail,
                       int line) {
  try {
    tc::load_model_file(path);
    tc_test::record_failure(__FILE__, line, path + " loaded, expected an error on " + field);
  } catch (const tc::ModelFileError& error) {
    const std::string what = error.what();
    const std::string prefix = path + ": " + field + ":";
    if (what.rfind(prefix, 0) != 0 || what.find(detail) == std::string::npos) {
      tc_test::record_failure(__FILE__, line,
                              "message \"" + what + "\" does not start with \"" + prefix +
                                  "\" and contain \"" + detail + "\"");
    }
  }
  std::remove(path.c_str());
}

#define EXPECT_LOAD_ERROR(path, field, detail) expect_load_error(path, field, detail, __LINE__)

TC_TEST(crc32_matches_zlib) {
  const std::string check = "123456789";
  TC_CHECK(tc::crc32(check.data(), check.size()) == 0xCBF43926u);
  TC_CHECK(tc::crc32(nullptr, 0) == 0u);
  const std::string fox = "The quick brown fox jumps over the lazy dog";
  TC_CHECK(tc::crc32(fox.data(), fox.size()) == 0x414FA339u);
  // Running checksum over two pieces.
  TC_CHECK(tc::crc32(fox.data() + 10, fox.size() - 10, tc::crc32(fox.data(), 10)) == 0x414FA339u);
}

TC_TEST(round_trip_preserves_everything) {
  const tc::LbsModel model = small_model();
  const std::string path = write_good_file("round_trip");
  const tc::ModelFile file = tc::load_model_file(path);
  TC_CHECK(file.name == "random-test-body");
  TC_CHECK(file.joint_names == joint_names(8));
  TC_CHECK((file.expression_names == std::vector<std::string>{"smile", "blink", "jaw_open"}));
  TC_CHECK(file.model.vertices == model.vertices);
  TC_CHECK(file.model.faces == model.faces);
  TC_CHECK(file.model.parents == model.parents);
  TC_CHECK(file.model.joints == model.joints);
  TC_CHECK(file.model.skin_indptr == model.skin_indptr);
  TC_CHECK(file.model.skin_joints == model.skin_joints);
  TC_CHECK(file.model.skin_weights == model.skin_weights);
  TC_CHECK(file.model.identity_basis == model.identity_basis);
  TC_CHECK(file.model.identity_joint_basis == model.identity_joint_basis);
  TC_CHECK(file.model.expression_basis == model.expression_basis);
  TC_REQUIRE(file.extra_fields.count("licence") == 1);
  TC_CHECK(file.extra_fields.at("licence") == "\"CC0-1.0\"");
  TC_CHECK(file.extra_fields.at("source") == R"({"generator":"test_model_file"})");
  TC_CHECK(file.extra_fields.count("expression_names") == 1);
  TC_CHECK(file.extra_fields.count("arrays") == 0);

  // Layout: header lengths add up, manifest padded with spaces, arrays aligned.
  const std::vector<char> bytes = read_bytes(path);
  TC_CHECK(std::string(bytes.data(), 8) == std::string("TCMODEL\0", 8));
  TC_CHECK(u64_at(bytes, 8) % 8 == 0);
  TC_CHECK(24 + u64_at(bytes, 8) + u64_at(bytes, 16) == bytes.size());
  const Json manifest = manifest_of(bytes);
  TC_CHECK(manifest["format"] == "totalcapture-model");
  TC_CHECK(manifest["format_version"] == Json::array({1, 0}));
  TC_CHECK(manifest["units"] == "metre");
  for (const auto& entry : manifest["arrays"].items()) {
    TC_CHECK(entry.value()["offset"].get<std::uint64_t>() % 8 == 0);
  }
  TC_CHECK(manifest["arrays"]["identity_basis"]["shape"] == Json::array({200, 3, 5}));
  TC_CHECK(file.manifest_json == manifest.dump());
  std::remove(path.c_str());
}

TC_TEST(container_keeps_unknown_arrays_and_keys) {
  const std::string path = write_good_file("unknown");
  rewrite_manifest(path, [](Json& m) { m["metadata"] = {{"height_m", 1.7}}; });
  const tc::ModelContainer container = tc::read_model_container(path);
  TC_CHECK(container.find("vertices") != nullptr);
  TC_CHECK(container.find("nope") == nullptr);
  TC_CHECK(container.arrays.size() == 10);
  const tc::ModelFile file = tc::load_model_file(path);
  TC_CHECK(file.extra_fields.at("metadata") == R"({"height_m":1.7})");
  std::remove(path.c_str());
}

TC_TEST(truncated_or_padded_files_are_refused) {
  std::string path = write_good_file("truncated");
  std::vector<char> bytes = read_bytes(path);
  bytes.pop_back();
  write_bytes(path, bytes);
  EXPECT_LOAD_ERROR(path, "file_size", "truncated or trailing bytes");

  path = write_good_file("trailing");
  bytes = read_bytes(path);
  bytes.push_back('\0');
  write_bytes(path, bytes);
  EXPECT_LOAD_ERROR(path, "file_size", "truncated or trailing bytes");

  path = write_good_file("tiny");
  bytes = read_bytes(path);
  bytes.resize(10);
  write_bytes(path, bytes);
  EXPECT_LOAD_ERROR(path, "header", "shorter than the 24-byte header");

  path = temp_path("missing");
  EXPECT_LOAD_ERROR(path, "file", "cannot be opened");
}

TC_TEST(bad_magic_is_refused) {
  const std::string path = write_good_file("magic");
  std::vector<char> bytes = read_bytes(path);
  bytes[1] = 'X';
  write_bytes(path, bytes);
  EXPECT_LOAD_ERROR(path, "magic", "not a totalcapture model file");
}

TC_TEST(crc_mismatch_is_refused) {
  const std::string path = write_good_file("crc");
  std::vector<char> bytes = read_bytes(path);
  const Json manifest = manifest_of(bytes);
  const std::size_t blob = 24 + u64_at(bytes, 8);
  const std::size_t offset = manifest["arrays"]["skin_weights"]["offset"].get<std::size_t>();
  bytes[blob + offset + 13] ^= 0x01;
  write_bytes(path, bytes);
  EXPECT_LOAD_ERROR(path, "arrays.skin_weights.crc32", "checksum mismatch");
}

TC_TEST(manifest_inconsistencies_are_refused) {
  std::string path = write_good_file("nbytes");
  rewrite_manifest(path, [](Json& m) { m["arrays"]["faces"]["nbytes"] = 16; });
  EXPECT_LOAD_ERROR(path, "arrays.faces.nbytes", "does not match shape [300, 3]");

  path = write_good_file("shape_nbytes");
  rewrite_manifest(path, [](Json& m) { m["arrays"]["vertices"]["shape"] = {201, 3}; });
  EXPECT_LOAD_ERROR(path, "arrays.vertices.nbytes", "does not match shape [201, 3]");

  path = write_good_file("offset_align");
  rewrite_manifest(path, [](Json& m) { m["arrays"]["joints"]["offset"] = 4; });
  EXPECT_LOAD_ERROR(path, "arrays.joints.offset", "not a multiple of 8");

  path = write_good_file("offset_end");
  rewrite_manifest(path, [](Json& m) { m["arrays"]["joints"]["offset"] = 1u << 30; });
  EXPECT_LOAD_ERROR(path, "arrays.joints.offset", "past the end of the blob");

  path = write_good_file("dtype");
  rewrite_manifest(path, [](Json& m) { m["arrays"]["joints"]["dtype"] = "<f4"; });
  EXPECT_LOAD_ERROR(path, "arrays.joints.dtype", "expected \"<f8\" or \"<i4\"");

  path = write_good_file("crc_key");
  rewrite_manifest(path, [](Json& m) { m["arrays"]["parents"].erase("crc32"); });
  EXPECT_LOAD_ERROR(path, "arrays.parents.crc32", "missing");

  path = write_good_file("json");
  std::vector<char> bytes = read_bytes(path);
  bytes[24] = '[';
  write_bytes(path, bytes);
  EXPECT_LOAD_ERROR(path, "manifest", "invalid JSON");
}

TC_TEST(versions_and_required_keys_are_checked) {
  std::string path = write_good_file("major");
  rewrite_manifest(path, [](Json& m) { m["format_version"] = {2, 0}; });
  EXPECT_LOAD_ERROR(path, "format_version", "major version 2 is not supported");

  path = write_good_file("minor");
  rewrite_manifest(path, [](Json& m) { m["format_version"] = {1, 1}; });
  EXPECT_LOAD_ERROR(path, "format_version", "newer than this reader");

  path = write_good_file("version_type");
  rewrite_manifest(path, [](Json& m) { m["format_version"] = "1.0"; });
  EXPECT_LOAD_ERROR(path, "format_version", "expected [major, minor]");

  path = write_good_file("format");
  rewrite_manifest(path, [](Json& m) { m["format"] = "something-else"; });
  EXPECT_LOAD_ERROR(path, "format", "expected \"totalcapture-model\"");

  path = write_good_file("units");
  rewrite_manifest(path, [](Json& m) { m["units"] = "decimetre"; });
  EXPECT_LOAD_ERROR(path, "units", "expected \"metre\"");

  path = write_good_file("name");
  rewrite_manifest(path, [](Json& m) { m.erase("name"); });
  EXPECT_LOAD_ERROR(path, "name", "missing");

  path = write_good_file("joint_names");
  rewrite_manifest(path, [](Json& m) { m["joint_names"].erase(m["joint_names"].size() - 1); });
  EXPECT_LOAD_ERROR(path, "joint_names", "expected 8 names");

  path = write_good_file("expression_names");
  rewrite_manifest(path, [](Json& m) { m["expression_names"] = {"a", 3, "c"}; });
  EXPECT_LOAD_ERROR(path, "expression_names", "expected strings");

  path = write_good_file("required_array");
  rewrite_manifest(path, [](Json& m) { m["arrays"].erase("identity_joint_basis"); });
  EXPECT_LOAD_ERROR(path, "arrays.identity_joint_basis", "missing");
}

TC_TEST(wrong_array_shapes_and_contents_are_refused) {
  // Written through the container writer so the manifest stays self-consistent.
  const tc::LbsModel model = small_model();
  auto base_arrays = [&]() {
    const int n = model.num_vertices(), j = model.num_joints();
    const std::int64_t nnz = model.skin_joints.size();
    std::vector<std::pair<std::string, tc::StoredArray>> a;
    auto f64 = [](const double* d, std::vector<std::int64_t> shape) {
      std::int64_t c = 1;
      for (auto s : shape) c *= s;
      return tc::StoredArray::float64(shape, std::vector<double>(d, d + c));
    };
    auto i32 = [](const int* d, std::vector<std::int64_t> shape) {
      std::int64_t c = 1;
      for (auto s : shape) c *= s;
      return tc::StoredArray::int32(shape, std::vector<std::int32_t>(d, d + c));
    };
    a.emplace_back("vertices", f64(model.vertices.data(), {n, 3}));
    a.emplace_back("faces", i32(model.faces.data(), {model.faces.rows(), 3}));
    a.emplace_back("parents", i32(model.parents.data(), {j}));
    a.emplace_back("joints", f64(model.joints.data(), {j, 3}));
    a.emplace_back("skin_indptr", i32(model.skin_indptr.data(), {n + 1}));
    a.emplace_back("skin_joints", i32(model.skin_joints.data(), {nnz}));
    a.emplace_back("skin_weights", f64(model.skin_weights.data(), {nnz}));
    a.emplace_back("identity_basis", f64(model.identity_basis.data(), {n, 3, 5}));
    a.emplace_back("identity_joint_basis", f64(model.identity_joint_basis.data(), {j, 3, 5}));
    a.emplace_back("expression_basis", f64(model.expression_basis.data(), {n, 3, 3}));
    return a;
  };
  Json fields;
  fields["format"] = "totalcapture-model";
  fields["format_version"] = {1, 0};
  fields["name"] = "shapes";
  fields["units"] = "metre";
  fields["joint_names"] = joint_names(8);
  const std::string manifest = fields.dump();

  // Sanity: the unmodified arrays load.
  std::string path = temp_path("shapes_ok");
  tc::write_model_container(path, manifest, base_arrays());
  TC_CHECK(tc::load_model_file(path).model.num_vertices() == 200);
  std::remove(path.c_str());

  auto with_change = [&](const std::string& stem, const std::function<void(std::vector<std::pair<std::string, tc::StoredArray>>&)>& edit) {
    auto arrays = base_arrays();
    edit(arrays);
    const std::string p = temp_path(stem);
    tc::write_model_container(p, manifest, arrays);
    return p;
  };
  auto find = [](std::vector<std::pair<std::string, tc::StoredArray>>& a, const std::string& name) -> tc::StoredArray& {
    for (auto& e : a) {
      if (e.first == name) return e.second;
    }
    throw std::runtime_error("no array " + name);
  };

  path = with_change("vertices_shape", [&](auto& a) { find(a, "vertices").shape = {300, 2}; });
  EXPECT_LOAD_ERROR(path, "arrays.vertices.shape", "expected [300, 3]");

  path = with_change("ijb_shape", [&](auto& a) { find(a, "identity_joint_basis").shape = {8, 5, 3}; });
  EXPECT_LOAD_ERROR(path, "arrays.identity_joint_basis.shape", "expected [8, 3, 5]");

  path = with_change("ndim", [&](auto& a) { find(a, "parents").shape = {2, 4}; });
  EXPECT_LOAD_ERROR(path, "arrays.parents.shape", "expected 1 dimensions");

  path = with_change("faces_dtype", [&](auto& a) {
    auto& faces = find(a, "faces");
    faces = tc::StoredArray::float64(faces.shape, std::vector<double>(faces.i32.begin(), faces.i32.end()));
  });
  EXPECT_LOAD_ERROR(path, "arrays.faces.dtype", "expected \"<i4\", got \"<f8\"");

  path = with_change("weights_sum", [&](auto& a) { find(a, "skin_weights").f64[0] += 0.1; });
  EXPECT_LOAD_ERROR(path, "arrays.skin_weights", "weights of vertex 0 sum to");

  path = with_change("parents_order", [&](auto& a) { find(a, "parents").i32[2] = 6; });
  EXPECT_LOAD_ERROR(path, "arrays.parents", "parents[2] = 6");

  path = with_change("nan", [&](auto& a) { find(a, "joints").f64[4] = std::nan(""); });
  EXPECT_LOAD_ERROR(path, "arrays.joints", "non-finite");
}

TC_TEST(random_corruption_is_refused_or_harmless) {
  // Every single-byte change is either caught (ModelFileError) or lands
  // where it changes nothing that is read (e.g. manifest padding).
  const std::string path = write_good_file("fuzz_source");
  const std::vector<char> good = read_bytes(path);
  std::remove(path.c_str());
  std::mt19937 rng(123);
  const std::string damaged = temp_path("fuzz");
  int refused = 0;
  for (int trial = 0; trial < 400; ++trial) {
    std::vector<char> bytes = good;
    // Half the trials hit the header and manifest, half anywhere.
    const std::size_t limit = trial % 2 == 0 ? 24 + u64_at(good, 8) : good.size();
    const std::size_t at = rng() % limit;
    bytes[at] = static_cast<char>(bytes[at] ^ (1 + rng() % 255));
    write_bytes(damaged, bytes);
    try {
      const tc::ModelFile file = tc::load_model_file(damaged);
      file.model.validate();
    } catch (const tc::ModelFileError& error) {
      ++refused;
      TC_CHECK(std::string(error.what()).rfind(damaged + ": ", 0) == 0);
    }
  }
  std::remove(damaged.c_str());
  TC_CHECK(refused > 300);
}

}  // namespace
