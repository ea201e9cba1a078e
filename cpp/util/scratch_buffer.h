// Scratch buffers reused across calls on one thread: grown when too small, never shrunk and
// never cleared, for buffers the caller overwrites entirely. std::vector::resize zero-fills
// every element past the old size, so costs of alternating sizes sharing one buffer would pay
// a fill of the larger size on every call (15 % of an ICP fit's instructions, docs/speed.md).
#pragma once

#include <cstddef>
#include <vector>

namespace tc {

/// At least n elements of `buffer` (contents unspecified: the caller writes all it reads).
template <class T>
T* scratch_data(std::vector<T>& buffer, std::size_t n) {
  if (buffer.size() < n) buffer.resize(n);
  return buffer.data();
}

}  // namespace tc
