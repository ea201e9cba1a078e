#include "solver/keypoint_groups.h"

#include <algorithm>
#include <cstdint>
#include <map>

#include "model/skinned_points.h"

namespace tc {
namespace {

/// The price of a block's own model evaluation, in multiply-adds of the normal equations.
constexpr double kGroupOverhead = 2e4;

/// The greedy grouping below of keypoints `used` (sorted keypoint indices) whose columns are
/// `bits` (one mask of `words` words each).
std::vector<std::vector<int>> merge_keypoint_groups(const std::vector<int>& used,
                                                    const std::vector<SkinnedPoints::ColumnMask>& keypoint_bits,
                                                    std::size_t words) {
  using Bits = SkinnedPoints::ColumnMask;
  struct Group {
    Bits bits;
    int columns = 0;
    int rows = 0;
    std::vector<int> keypoints;
  };
  auto price = [](int columns, int rows) { return 0.5 * rows * columns * columns + kGroupOverhead; };
  auto union_count = [words](const Bits& a, const Bits& b) {
    int n = 0;
    for (std::size_t w = 0; w < words; ++w) n += __builtin_popcountll(a[w] | b[w]);
    return n;
  };
  std::map<Bits, Group> same;
  for (std::size_t a = 0; a < used.size(); ++a) {
    const Bits& bits = keypoint_bits[a];
    Group& g = same[bits];
    g.bits = bits;
    g.rows += 3;
    g.keypoints.push_back(used[a]);
  }
  std::vector<Group> groups;
  for (auto& entry : same) groups.push_back(std::move(entry.second));
  for (Group& g : groups) g.columns = union_count(g.bits, g.bits);
  // Greedy: merge the pair that saves most until no merge saves anything. The gain of every pair
  // is kept and only the merged group's pairs are recomputed.
  const std::size_t g = groups.size();
  std::vector<char> alive(g, 1);
  std::vector<double> gain(g * g, 0.0);
  auto pair_gain = [&](std::size_t i, std::size_t j) {
    const double merged = price(union_count(groups[i].bits, groups[j].bits), groups[i].rows + groups[j].rows);
    return price(groups[i].columns, groups[i].rows) + price(groups[j].columns, groups[j].rows) - merged;
  };
  for (std::size_t i = 0; i < g; ++i) {
    for (std::size_t j = i + 1; j < g; ++j) gain[i * g + j] = pair_gain(i, j);
  }
  for (;;) {
    double best = 0.0;
    std::size_t bi = 0, bj = 0;
    for (std::size_t i = 0; i < g; ++i) {
      if (!alive[i]) continue;
      for (std::size_t j = i + 1; j < g; ++j) {
        if (alive[j] && gain[i * g + j] > best) {
          best = gain[i * g + j];
          bi = i;
          bj = j;
        }
      }
    }
    if (best <= 0.0) break;
    for (std::size_t w = 0; w < words; ++w) groups[bi].bits[w] |= groups[bj].bits[w];
    groups[bi].columns = union_count(groups[bi].bits, groups[bi].bits);
    groups[bi].rows += groups[bj].rows;
    groups[bi].keypoints.insert(groups[bi].keypoints.end(), groups[bj].keypoints.begin(), groups[bj].keypoints.end());
    alive[bj] = 0;
    for (std::size_t k = 0; k < g; ++k) {
      if (!alive[k] || k == bi) continue;
      gain[std::min(k, bi) * g + std::max(k, bi)] = pair_gain(std::min(k, bi), std::max(k, bi));
    }
  }
  std::vector<std::vector<int>> out;
  for (std::size_t i = 0; i < g; ++i) {
    if (!alive[i]) continue;
    std::sort(groups[i].keypoints.begin(), groups[i].keypoints.end());
    out.push_back(std::move(groups[i].keypoints));
  }
  std::sort(out.begin(), out.end());  // deterministic order
  return out;
}

}  // namespace

/// The groups depend only on which keypoints are present and the columns that move each, so a
/// sequence with the same keypoints present regroups from a cache keyed by those exactly.
std::vector<std::vector<int>> group_keypoints(const KeypointErrorFunction& cost) {
  using Bits = SkinnedPoints::ColumnMask;
  const std::vector<const Bits*> point_masks = cost.model().column_masks(cost.points());
  const std::vector<int>& used = cost.used_keypoints();
  const std::size_t words = (static_cast<std::size_t>(cost.model().num_params()) + 63) / 64;
  std::vector<Bits> keypoint_bits(used.size(), Bits(words, 0));
  std::vector<std::uint64_t> key;
  key.reserve(used.size() * (words + 1) + 1);
  key.push_back(words);
  for (std::size_t a = 0; a < used.size(); ++a) {
    for (int p : cost.local_points(static_cast<int>(a))) {
      for (std::size_t w = 0; w < words; ++w) keypoint_bits[a][w] |= (*point_masks[p])[w];
    }
    key.push_back(static_cast<std::uint64_t>(used[a]));
    key.insert(key.end(), keypoint_bits[a].begin(), keypoint_bits[a].end());
  }
  thread_local std::map<std::vector<std::uint64_t>, std::vector<std::vector<int>>> cache;
  const auto hit = cache.find(key);
  if (hit != cache.end()) return hit->second;
  std::vector<std::vector<int>> groups = merge_keypoint_groups(used, keypoint_bits, words);
  if (cache.size() >= 256) cache.clear();
  cache.emplace(std::move(key), groups);
  return groups;
}

}  // namespace tc
