#include "io/fit_tables_file.h"

namespace tc {

const StoredArray& required_array(const ModelContainer& c, const std::string& name, ArrayDType dtype,
                                  std::int64_t size, const std::string& path) {
  const StoredArray* a = c.find(name);
  if (a == nullptr) throw_model_file_error(path, "arrays/" + name, "missing");
  if (a->dtype != dtype) throw_model_file_error(path, "arrays/" + name, std::string("expected dtype ") + dtype_name(dtype));
  if (size >= 0 && a->num_elements() != size) {
    throw_model_file_error(path, "arrays/" + name,
                           "expected " + std::to_string(size) + " values, got " + std::to_string(a->num_elements()));
  }
  return *a;
}

std::vector<FitModel::KeypointConvention> read_keypoint_conventions(const nlohmann::json& manifest,
                                                                   const ModelContainer& container,
                                                                   const std::string& path) {
  std::vector<FitModel::KeypointConvention> out;
  if (!manifest.contains("keypoints")) return out;
  for (const auto& item : manifest["keypoints"].items()) {
    FitModel::KeypointConvention c;
    c.name = item.key();
    const std::string pre = "keypoints." + c.name + ".";
    c.group = item.value().value("group", std::string("body"));
    if (item.value().contains("torso")) c.torso = item.value()["torso"].get<std::vector<int>>();
    if (item.value().contains("joints")) c.joints = item.value()["joints"].get<std::vector<std::string>>();
    if (item.value().contains("extent_m")) {
      c.extent_lo = item.value()["extent_m"][0].get<double>();
      c.extent_hi = item.value()["extent_m"][1].get<double>();
    }
    c.indptr = required_array(container, pre + "indptr", ArrayDType::kInt32, -1, path).i32;
    c.ids = required_array(container, pre + "ids", ArrayDType::kInt32, -1, path).i32;
    c.weights = required_array(container, pre + "weights", ArrayDType::kFloat64,
                               static_cast<std::int64_t>(c.ids.size()), path).f64;
    out.push_back(std::move(c));
  }
  return out;
}

std::vector<FitModel::BlockLimits> read_block_limits(const std::vector<ParameterBlock>& blocks,
                                                     const ModelContainer& container, const std::string& path) {
  std::vector<FitModel::BlockLimits> out;
  for (const ParameterBlock& b : blocks) {
    const std::string pre = "limits." + b.name + ".";
    if (container.find(pre + "frames") == nullptr) continue;
    const std::int64_t n = b.size / 3;
    FitModel::BlockLimits l;
    l.block = b.name;
    l.frames = required_array(container, pre + "frames", ArrayDType::kFloat64, 9 * n, path).f64;
    l.lower = required_array(container, pre + "lower", ArrayDType::kFloat64, 3 * n, path).f64;
    l.upper = required_array(container, pre + "upper", ArrayDType::kFloat64, 3 * n, path).f64;
    out.push_back(std::move(l));
  }
  return out;
}

}  // namespace tc
