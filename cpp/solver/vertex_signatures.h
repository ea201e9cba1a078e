// Which parameters move each vertex of Frank, as a key to group a residual's pairs by: terms
// whose vertices share a key span one limb's chain of joints, not the whole body, and the
// problem stays block sparse. Used by ICP's point-to-plane pairs and tracking's flow pairs.
#pragma once

#include <cstdint>
#include <vector>

#include "model/frank_model.h"

namespace tc {

/// Per unified vertex [0, count): the model blocks that move it (a bit set; it follows from the
/// parts the vertex blends) and, above bit 32, the body joint that moves it most.
std::vector<std::uint64_t> vertex_signatures(const FrankModel& model, int count);

}  // namespace tc
