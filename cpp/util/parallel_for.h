// Static partition of an index range over a fixed number of std::threads.
// Range r of T gets [r * n / T, (r + 1) * n / T), so which thread handles
// which index depends only on n and T: results are reproducible.
#pragma once

#include <cstddef>
#include <exception>
#include <thread>
#include <vector>

namespace tc {

/// Calls body(begin, end) on `threads` contiguous sub-ranges of [0, n), the
/// first on the calling thread. Blocks until all are done; rethrows the first
/// exception raised by any range.
template <typename Body>
void parallel_for(std::size_t n, int threads, const Body& body) {
  std::size_t parts = threads < 1 ? 1 : static_cast<std::size_t>(threads);
  if (parts > n) parts = n;
  if (parts <= 1) {
    if (n > 0) body(std::size_t{0}, n);
    return;
  }
  std::vector<std::exception_ptr> errors(parts);
  auto run = [&](std::size_t part) {
    const std::size_t begin = part * n / parts;
    const std::size_t end = (part + 1) * n / parts;
    try {
      body(begin, end);
    } catch (...) {
      errors[part] = std::current_exception();
    }
  };
  std::vector<std::thread> workers;
  workers.reserve(parts - 1);
  for (std::size_t part = 1; part < parts; ++part) workers.emplace_back(run, part);
  run(0);
  for (auto& worker : workers) worker.join();
  for (auto& error : errors) {
    if (error) std::rethrow_exception(error);
  }
}

}  // namespace tc
