#include "model/skinned_points.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <unordered_map>

namespace tc {

struct SkinnedPoints::MaskCache {
  std::mutex mutex;
  std::unordered_map<std::int32_t, ColumnMask> masks;  // node-based: pointers stay valid
};

std::shared_ptr<SkinnedPoints::MaskCache> SkinnedPoints::new_mask_cache() { return std::make_shared<MaskCache>(); }

void SkinnedPoints::evaluate_columns(const double* params, const std::vector<std::int32_t>& point_ids,
                                     const std::vector<int>& columns, double* positions, double* jacobian) const {
  if (jacobian == nullptr) {
    evaluate(params, point_ids, positions, nullptr);
    return;
  }
  // The whole Jacobian into per-thread scratch (a fresh half-megabyte buffer per call would be
  // mapped and page-faulted every time), then the asked-for columns, row by row.
  thread_local std::vector<double> full;
  const std::size_t p = static_cast<std::size_t>(num_params());
  const std::size_t rows = 3 * point_ids.size();
  full.resize(rows * p);
  evaluate(params, point_ids, positions, full.data());
  const std::size_t nc = columns.size();
  for (std::size_t r = 0; r < rows; ++r) {
    const double* src = full.data() + r * p;
    double* dst = jacobian + r * nc;
    for (std::size_t k = 0; k < nc; ++k) dst[k] = src[columns[k]];
  }
}

std::vector<const SkinnedPoints::ColumnMask*> SkinnedPoints::column_masks(const std::vector<std::int32_t>& point_ids) const {
  MaskCache uncached;  // a moved-from model has no cache: work it out without keeping it
  MaskCache& cache = mask_cache_ ? *mask_cache_ : uncached;
  std::lock_guard<std::mutex> lock(cache.mutex);
  std::vector<std::int32_t> missing;
  for (std::int32_t id : point_ids) {
    if (!cache.masks.count(id)) missing.push_back(id);
  }
  std::sort(missing.begin(), missing.end());
  missing.erase(std::unique(missing.begin(), missing.end()), missing.end());
  if (!missing.empty()) {
    const int p = num_params();
    const std::size_t words = (static_cast<std::size_t>(p) + 63) / 64;
    std::vector<int> all(p);
    for (int k = 0; k < p; ++k) all[k] = k;
    std::vector<ColumnMask> masks(missing.size(), ColumnMask(words, 0));
    std::vector<double> probe(p);
    std::vector<double> positions(3 * missing.size());
    std::vector<double> jacobian(3 * missing.size() * static_cast<std::size_t>(p));
    for (int trial = 0; trial < 2; ++trial) {
      // Generic values (no zero angles, no symmetric identity): an entry that is zero at both
      // probes is a structural zero of the model, not a coincidence.
      for (int k = 0; k < p; ++k) probe[k] = 0.3 * std::sin(1.7 * static_cast<double>(k) + 0.5 + 1.3 * trial);
      evaluate_columns(probe.data(), missing, all, positions.data(), jacobian.data());
      for (std::size_t i = 0; i < missing.size(); ++i) {
        for (std::size_t r = 3 * i; r < 3 * i + 3; ++r) {
          const double* row = jacobian.data() + r * static_cast<std::size_t>(p);
          for (int c = 0; c < p; ++c) {
            if (row[c] != 0.0) masks[i][static_cast<std::size_t>(c) / 64] |= std::uint64_t{1} << (c % 64);
          }
        }
      }
    }
    for (std::size_t i = 0; i < missing.size(); ++i) cache.masks.emplace(missing[i], std::move(masks[i]));
  }
  std::vector<const ColumnMask*> out;
  out.reserve(point_ids.size());
  for (std::int32_t id : point_ids) out.push_back(&cache.masks.at(id));
  return out;
}

}  // namespace tc
