#include "solver/block_range.h"

#include <sstream>
#include <stdexcept>

namespace tc {

const ParameterBlock& find_block(const SkinnedPoints& model, const std::string& name) {
  for (const ParameterBlock& b : model.blocks()) {
    if (b.name == name) return b;
  }
  std::ostringstream msg;
  msg << "unknown parameter block '" << name << "' (model blocks:";
  for (const ParameterBlock& b : model.blocks()) msg << " " << b.name;
  msg << ")";
  throw std::invalid_argument(msg.str());
}

int block_index(const SkinnedPoints& model, const std::string& name) {
  return static_cast<int>(&find_block(model, name) - model.blocks().data());
}

std::pair<int, int> resolve_range(const SkinnedPoints& model, const BlockRange& r) {
  const ParameterBlock& b = find_block(model, r.block);
  const int end = r.end < 0 ? b.size : r.end;
  if (r.begin < 0 || r.begin >= end || end > b.size) {
    throw std::invalid_argument("range of block '" + r.block + "': [" + std::to_string(r.begin) + ", " +
                                std::to_string(end) + ") is not inside [0, " + std::to_string(b.size) + ")");
  }
  return {r.begin, end};
}

}  // namespace tc
