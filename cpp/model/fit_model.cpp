#include "model/fit_model.h"

#include <stdexcept>

namespace tc {

const FitModel::KeypointConvention* FitModel::convention(const std::string& name) const {
  for (const KeypointConvention& c : keypoint_conventions) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

const FitModel::BlockLimits* FitModel::limits_of(const std::string& block) const {
  for (const BlockLimits& bl : limits) {
    if (bl.block == block) return &bl;
  }
  return nullptr;
}

const ParameterBlock& FitModel::block(const std::string& name) const {
  for (const ParameterBlock& b : blocks()) {
    if (b.name == name) return b;
  }
  throw std::invalid_argument("no parameter block \"" + name + "\"");
}

bool FitModel::has_block(const std::string& name) const {
  for (const ParameterBlock& b : blocks()) {
    if (b.name == name) return true;
  }
  return false;
}

}  // namespace tc
