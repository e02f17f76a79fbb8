// Execution helpers: the one place TBB appears. Fixed blocks make results independent of threads.
#pragma once
#include <algorithm>
#include <cstddef>
#include <vector>
#if defined(DEM_EXEC_STD_THREADS)
#include <atomic>
#include <cstdlib>
#include <thread>
#endif
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

namespace dem::kernels {

/// Half-open index range [begin, end) handed to kernels.
struct BlockRange {
  std::size_t begin = 0;
  std::size_t end = 0;
};

/// Calls fn(BlockRange) for consecutive blocks of `grain` indices covering [0, n). The block
/// boundaries depend only on n and grain (simple_partitioner), never on the thread count.
/// fn must write only to data owned by its block. Thread-safe if fn is.
template <class Fn> void for_each_block(std::size_t n, std::size_t grain, Fn&& fn) {
  if (n == 0) return;
  grain = std::max<std::size_t>(grain, 1);
  const std::size_t n_blocks = (n + grain - 1) / grain;
  if (n_blocks == 1) {
    fn(BlockRange{0, n});
    return;
  }
#if defined(DEM_EXEC_STD_THREADS)
  // ThreadSanitizer build: Debian's libtbb is not instrumented, so TSan cannot see the
  // happens-before edges of TBB's scheduler and reports false races. Here the same fixed blocks
  // run on plain std::threads (joins are visible to TSan), 2 or DEM_THREADS of them. Threads are
  // created per call, so the tsan test preset skips the two long membrane runs (the membrane code
  // itself is covered by test_membrane_geometry and the thread-invariance tests).
  std::size_t n_threads = 2;
  if (const char* t = std::getenv("DEM_THREADS")) n_threads = std::max<std::size_t>(1, std::strtoul(t, nullptr, 10));
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t b = next++; b < n_blocks; b = next++) fn(BlockRange{b * grain, std::min(n, (b + 1) * grain)});
  };
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < n_threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  return;
#endif
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, n_blocks, 1),
      [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t b = r.begin(); b != r.end(); ++b) fn(BlockRange{b * grain, std::min(n, (b + 1) * grain)});
      },
      tbb::simple_partitioner{});
}

/// Deterministic reduction: each fixed block of `grain` produces a partial via block_fn(BlockRange),
/// partials are combined serially in block order with combine(acc, partial).
template <class T, class BlockFn, class Combine>
T reduce_blocks(std::size_t n, std::size_t grain, T init, BlockFn&& block_fn, Combine&& combine) {
  if (n == 0) return init;
  grain = std::max<std::size_t>(grain, 1);
  const std::size_t n_blocks = (n + grain - 1) / grain;
  std::vector<T> partial(n_blocks, init);
  for_each_block(n_blocks, 1, [&](BlockRange r) {
    for (std::size_t b = r.begin; b < r.end; ++b)
      partial[b] = block_fn(BlockRange{b * grain, std::min(n, (b + 1) * grain)});
  });
  T acc = init;
  for (const T& p : partial) acc = combine(acc, p);
  return acc;
}

}  // namespace dem::kernels
