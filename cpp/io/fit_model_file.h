// A model file that can be fitted, whichever its kind: "stitched" (Frank) or "learned" (Adam).
#pragma once

#include <memory>
#include <string>

#include "model/fit_model.h"

namespace tc {

/// Reads Frank or Adam by the file's "kind"; any other kind is refused with a ModelFileError naming
/// the file ("<file>: kind: ...").
std::shared_ptr<const FitModel> load_fit_model(const std::string& path);

}  // namespace tc
