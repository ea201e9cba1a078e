// Ranges of a model's named parameter blocks: what stages free and the rigid start rotates.
#pragma once

#include <string>
#include <utility>

#include "model/skinned_points.h"

namespace tc {

/// Components [begin, end) of the named block; end < 0 means the block's end.
struct BlockRange {
  std::string block;
  int begin = 0;
  int end = -1;
};

/// The named block of `model`; std::invalid_argument listing the model's blocks.
const ParameterBlock& find_block(const SkinnedPoints& model, const std::string& name);

/// Index of the named block in model.blocks().
int block_index(const SkinnedPoints& model, const std::string& name);

/// [begin, end) inside the block, checked (std::invalid_argument).
std::pair<int, int> resolve_range(const SkinnedPoints& model, const BlockRange& range);

}  // namespace tc
