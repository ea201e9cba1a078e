// The fitter's tables in a model file, shared by the stitched (Frank) and learned (Adam) readers:
// keypoint conventions ("keypoints" in the manifest, arrays keypoints.<name>.{indptr,ids,weights})
// and joint limits per pose block (arrays limits.<block>.{frames,lower,upper}). Errors are
// ModelFileError "<file>: <field>: <what>".
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "io/tcm_container.h"
#include "model/fit_model.h"

namespace tc {

std::vector<FitModel::KeypointConvention> read_keypoint_conventions(const nlohmann::json& manifest,
                                                                   const ModelContainer& container,
                                                                   const std::string& path);

/// The limits of every pose block in `blocks` that has them.
std::vector<FitModel::BlockLimits> read_block_limits(const std::vector<ParameterBlock>& blocks,
                                                     const ModelContainer& container, const std::string& path);

/// An array that must be there with this dtype and, when size >= 0, this many values.
const StoredArray& required_array(const ModelContainer& container, const std::string& name, ArrayDType dtype,
                                  std::int64_t size, const std::string& path);

}  // namespace tc
