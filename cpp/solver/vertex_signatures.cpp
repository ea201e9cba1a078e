#include "solver/vertex_signatures.h"

#include <map>

namespace tc {
namespace {

/// The part bits (1 << part) a unified vertex blends.
int blended_parts(const FrankModel& m, int vertex) {
  int parts = 0;
  for (int k = m.blend_indptr[vertex]; k < m.blend_indptr[vertex + 1]; ++k) {
    int p = 0;
    while (p + 1 < FrankModel::kNumParts && m.blend_sources[k] >= m.source_offset(p + 1)) ++p;
    parts |= 1 << p;
  }
  return parts;
}

/// The body joint that skins a unified vertex's main body source most (-1: none).
int strongest_body_joint(const FrankModel& m, int vertex) {
  int body_vertex = -1;
  double best = 0.0;
  for (int k = m.blend_indptr[vertex]; k < m.blend_indptr[vertex + 1]; ++k) {
    const int src = m.blend_sources[k];
    if (src < m.source_offset(1) && m.blend_weights[k] > best) {
      best = m.blend_weights[k];
      body_vertex = src - m.source_offset(FrankModel::kBody);
    }
  }
  if (body_vertex < 0) return -1;
  const LbsModel& body = m.parts[FrankModel::kBody];
  int joint = -1;
  double w = 0.0;
  for (int e = body.skin_indptr[body_vertex]; e < body.skin_indptr[body_vertex + 1]; ++e) {
    if (body.skin_weights[e] > w) {
      w = body.skin_weights[e];
      joint = body.skin_joints[e];
    }
  }
  return joint;
}

}  // namespace

std::vector<std::uint64_t> vertex_signatures(const FrankModel& model, int count) {
  std::vector<std::uint64_t> signature(count, 0);
  std::map<int, std::uint32_t> of_parts;
  for (int i = 0; i < count; ++i) {
    const int parts = blended_parts(model, i);
    auto it = of_parts.find(parts);
    if (it == of_parts.end()) {
      std::uint32_t bits = 0;
      for (int b : model.blocks_moving({i})) bits |= 1u << b;
      it = of_parts.emplace(parts, bits).first;
    }
    signature[i] = static_cast<std::uint64_t>(it->second) | (static_cast<std::uint64_t>(strongest_body_joint(model, i) + 1) << 32);
  }
  return signature;
}

}  // namespace tc
