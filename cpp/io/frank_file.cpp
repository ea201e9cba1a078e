// Reader of stitched (Frank) model files: a .tcm container (tcm_container.h) whose parts are
// stored as "<part>.<array>" next to the blending matrix, the attachments and the parameter
// layout (python/totalcapture/model/frank_model.py writes them).
#include <algorithm>
#include <string>

#include <nlohmann/json.hpp>

#include "io/fit_tables_file.h"
#include "io/model_file.h"
#include "io/tcm_container.h"
#include "model/frank_model.h"

namespace tc {
namespace {

using Json = nlohmann::json;

[[noreturn]] void fail(const std::string& path, const std::string& field, const std::string& what) {
  throw_model_file_error(path, field, what);
}

const Json& key(const Json& object, const std::string& name, const std::string& where,
                const std::string& path) {
  if (!object.is_object() || !object.contains(name)) fail(path, where + name, "missing");
  return object.at(name);
}

PartTarget target_of(const std::string& text, const std::string& field, const std::string& path) {
  if (text == "pose") return PartTarget::kPose;
  if (text == "identity") return PartTarget::kIdentity;
  if (text == "expression") return PartTarget::kExpression;
  if (text == "translation") return PartTarget::kTranslation;
  fail(path, field, "unknown target \"" + text + "\"");
}

FrankModel read_frank(const std::string& path);

}  // namespace

FrankModel load_frank_model(const std::string& path) {
  try {
    return read_frank(path);
  } catch (const Json::exception& error) {  // a manifest field of the wrong type or missing
    throw ModelFileError(path + ": manifest: " + error.what());
  }
}

namespace {

FrankModel read_frank(const std::string& path) {
  const ModelContainer container = read_model_container(path);
  const Json manifest = Json::parse(container.manifest_json);
  if (key(manifest, "kind", "", path) != "stitched") {
    fail(path, "kind", "expected \"stitched\", got " + manifest["kind"].dump());
  }
  FrankModel frank;
  const Json& parts = key(manifest, "parts", "", path);
  std::vector<std::string> body_joints;
  for (int p = 0; p < FrankModel::kNumParts; ++p) {
    const std::string& name = frank.part_names[p];
    const Json& info = key(parts, name, "parts/", path);
    // Re-use the part reader (and all its checks) on this part's arrays.
    ModelContainer sub;
    Json sub_manifest = {{"name", name}, {"units", "metre"},
                         {"joint_names", key(info, "joint_names", "parts/" + name + "/", path)},
                         {"expression_names", key(info, "expression_names", "parts/" + name + "/", path)}};
    sub.manifest_json = sub_manifest.dump();
    sub.arrays = container.arrays_under(name + ".");
    ModelFile part = model_file_from_container(sub, path + " (part " + name + ")");
    frank.parts[p] = std::move(part.model);
    frank.joint_names[p] = part.joint_names;
    if (p == FrankModel::kBody) body_joints = part.joint_names;
  }
  for (const Json& att : key(manifest, "attachments", "", path)) {
    const std::string part = key(att, "part", "attachments/", path).get<std::string>();
    const auto it = std::find(frank.part_names.begin(), frank.part_names.end(), part);
    if (it == frank.part_names.end() || it == frank.part_names.begin()) {
      fail(path, "attachments/part", "unknown part \"" + part + "\"");
    }
    const int p = static_cast<int>(it - frank.part_names.begin());
    const std::string joint = key(att, "body_joint", "attachments/", path).get<std::string>();
    const auto jt = std::find(body_joints.begin(), body_joints.end(), joint);
    if (jt == body_joints.end()) fail(path, "attachments/body_joint", "no body joint \"" + joint + "\"");
    PartAttachment& a = frank.attachments[p];
    a.body_joint = static_cast<int>(jt - body_joints.begin());
    const StoredArray& g = required_array(container, "attach." + part + ".gamma", ArrayDType::kFloat64, 16, path);
    const StoredArray& d = required_array(container, "attach." + part + ".offset", ArrayDType::kFloat64, 3, path);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) a.gamma_rotation(r, c) = g.f64[4 * r + c];
      a.offset[r] = d.f64[r];
    }
    // Files stitched before the attachment skin ride rigidly (empty arrays).
    if (container.find("attach." + part + ".skin_indptr") != nullptr) {
      a.skin_indptr = required_array(container, "attach." + part + ".skin_indptr", ArrayDType::kInt32, -1, path).i32;
      a.skin_joints = required_array(container, "attach." + part + ".skin_joints", ArrayDType::kInt32, -1, path).i32;
      a.skin_weights = required_array(container, "attach." + part + ".skin_weights", ArrayDType::kFloat64,
                            static_cast<std::int64_t>(a.skin_joints.size()), path).f64;
    }
    const StoredArray& sb = required_array(container, "seam." + part + ".body", ArrayDType::kInt32, -1, path);
    const StoredArray& sp = required_array(container, "seam." + part + ".part", ArrayDType::kInt32,
                                 sb.num_elements(), path);
    for (std::size_t i = 0; i < sb.i32.size(); ++i) frank.seams.push_back({p, sb.i32[i], sp.i32[i]});
  }
  {
    // Unified triangles: the ICP needs posed vertex normals.
    const StoredArray& f = required_array(container, "faces", ArrayDType::kInt32, -1, path);
    if (f.num_elements() % 3 != 0) fail(path, "faces", "expected (F, 3) triangles");
    frank.faces.resize(f.num_elements() / 3, 3);
    for (std::int64_t i = 0; i < f.num_elements(); ++i) frank.faces.data()[i] = f.i32[i];
  }
  frank.blend_indptr = required_array(container, "blend_indptr", ArrayDType::kInt32, -1, path).i32;
  frank.blend_sources = required_array(container, "blend_sources", ArrayDType::kInt32, -1, path).i32;
  frank.blend_weights = required_array(container, "blend_weights", ArrayDType::kFloat64,
                             static_cast<std::int64_t>(frank.blend_sources.size()), path).f64;
  for (const Json& b : key(manifest, "parameter_blocks", "", path)) {
    ParameterBlock block{b.at("name").get<std::string>(), b.at("offset").get<int>(), b.at("size").get<int>()};
    for (const Json& m : b.at("maps")) {
      const std::string part = m.at("part").get<std::string>();
      const auto it = std::find(frank.part_names.begin(), frank.part_names.end(), part);
      if (it == frank.part_names.end()) fail(path, "parameter_blocks/" + block.name, "unknown part \"" + part + "\"");
      ParameterMap map;
      map.block_offset = block.offset + m.at("block_offset").get<int>();
      map.part = static_cast<int>(it - frank.part_names.begin());
      map.target = target_of(m.at("target").get<std::string>(), "parameter_blocks/" + block.name, path);
      map.part_offset = m.at("part_offset").get<int>();
      map.count = m.at("count").get<int>();
      frank.maps.push_back(map);
    }
    frank.parameter_blocks.push_back(block);
  }
  frank.keypoint_conventions = read_keypoint_conventions(manifest, container, path);
  frank.limits = read_block_limits(frank.parameter_blocks, container, path);
  try {
    frank.finalize();
  } catch (const std::invalid_argument& error) {
    throw ModelFileError(path + ": " + error.what());
  }
  return frank;
}

}  // namespace
}  // namespace tc
