// Reader of learned (Adam) model files: a model file of one LBS model (io/model_file.h) plus the
// pose blocks' joint counts, the part of each vertex, the skin vertex count ("adam" in the
// manifest), and the fitter's tables (io/fit_tables_file.h). python/totalcapture/model/
// adam_model.py writes them.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "io/fit_tables_file.h"
#include "io/model_file.h"
#include "model/adam_model.h"

namespace tc {
namespace {

using Json = nlohmann::json;

const Json& key(const Json& object, const std::string& name, const std::string& where, const std::string& path) {
  if (!object.is_object() || !object.contains(name)) throw_model_file_error(path, where + name, "missing");
  return object.at(name);
}

/// The joint count of each of AdamModel::kPoseBlocks, as "adam/pose_blocks" lists them.
std::vector<int> pose_block_sizes(const Json& info, const std::string& path) {
  const Json& list = key(info, "pose_blocks", "adam/", path);
  constexpr int kNum = sizeof(AdamModel::kPoseBlocks) / sizeof(AdamModel::kPoseBlocks[0]);
  if (!list.is_array() || static_cast<int>(list.size()) != kNum) {
    throw_model_file_error(path, "adam/pose_blocks", "expected " + std::to_string(kNum) + " [name, joints] pairs");
  }
  std::vector<int> sizes;
  for (int b = 0; b < kNum; ++b) {
    const Json& item = list[b];
    if (!item.is_array() || item.size() != 2 || item[0] != AdamModel::kPoseBlocks[b] || !item[1].is_number_integer()) {
      throw_model_file_error(path, "adam/pose_blocks/" + std::to_string(b),
                             std::string("expected [\"") + AdamModel::kPoseBlocks[b] + "\", joints], got " + item.dump());
    }
    sizes.push_back(item[1].get<int>());
  }
  return sizes;
}

/// The manifest's parameter blocks (what Python and the run files read) must be the model's own.
void check_parameter_blocks(const Json& manifest, const AdamModel& adam, const std::string& path) {
  const Json& list = key(manifest, "parameter_blocks", "", path);
  bool same = list.is_array() && list.size() == adam.blocks().size();
  for (std::size_t b = 0; same && b < adam.blocks().size(); ++b) {
    const ParameterBlock& block = adam.blocks()[b];
    same = list[b].value("name", std::string()) == block.name && list[b].value("offset", -1) == block.offset &&
           list[b].value("size", -1) == block.size;
  }
  if (!same) throw_model_file_error(path, "parameter_blocks", "do not match the pose blocks and the LBS model's sizes");
}

AdamModel read_adam(const std::string& path) {
  const ModelContainer container = read_model_container(path);
  const Json manifest = Json::parse(container.manifest_json);
  if (key(manifest, "kind", "", path) != "learned") {
    throw_model_file_error(path, "kind", "expected \"learned\" (an Adam model file), got " + manifest["kind"].dump());
  }
  ModelFile core = model_file_from_container(container, path);
  AdamModel adam;
  adam.lbs = std::move(core.model);
  adam.joint_names = core.joint_names;
  adam.expression_names = core.expression_names;
  const Json& info = key(manifest, "adam", "", path);
  adam.pose_block_sizes = pose_block_sizes(info, path);
  adam.skin_vertices = key(info, "skin_vertices", "adam/", path).get<int>();
  adam.vertex_part = required_array(container, "vertex_part", ArrayDType::kInt32, adam.lbs.num_vertices(), path).i32;
  adam.keypoint_conventions = read_keypoint_conventions(manifest, container, path);
  try {
    adam.finalize();
  } catch (const std::invalid_argument& error) {
    throw ModelFileError(path + ": " + error.what());
  }
  check_parameter_blocks(manifest, adam, path);
  adam.limits = read_block_limits(adam.blocks(), container, path);
  return adam;
}

}  // namespace

AdamModel load_adam_model(const std::string& path) {
  try {
    return read_adam(path);
  } catch (const Json::exception& error) {  // a manifest field of the wrong type
    throw ModelFileError(path + ": manifest: " + error.what());
  }
}

}  // namespace tc
