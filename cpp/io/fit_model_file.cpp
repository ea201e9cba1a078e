#include "io/fit_model_file.h"

#include <nlohmann/json.hpp>

#include "io/tcm_container.h"
#include "model/adam_model.h"
#include "model/frank_model.h"

namespace tc {

std::shared_ptr<const FitModel> load_fit_model(const std::string& path) {
  const ModelContainer container = read_model_container(path);
  const nlohmann::json manifest = nlohmann::json::parse(container.manifest_json);
  const std::string kind = manifest.value("kind", std::string());
  if (kind == "stitched") return std::make_shared<const FrankModel>(load_frank_model(path));
  if (kind == "learned") return std::make_shared<const AdamModel>(load_adam_model(path));
  throw_model_file_error(path, "kind", "is \"" + kind + "\": a fit needs the stitched model (frank.tcm) or the learned "
                                                           "one (adam.tcm), not a part model");
}

}  // namespace tc
