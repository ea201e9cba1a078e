// The model layer of a `.tcm` file (docs/DESIGN.md, "Model file"): the manifest keys and arrays
// an LbsModel needs, checked for shape and consistency, read from and written to the container
// of tcm_container.h. Every error is a ModelFileError "<file>: <field>: <what>".
#pragma once

#include <map>
#include <string>
#include <vector>

#include "io/tcm_container.h"
#include "model/lbs_model.h"

namespace tc {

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
