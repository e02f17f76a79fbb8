// Execution helpers: the one place TBB appears. Fixed blocks make results independent of threads.
#pragma once
#include <algorithm>
#include <cstddef>
#include <vector>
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
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, n_blocks, 1),
      [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t b = r.begin(); b != r.end(); ++b)
          fn(BlockRange{b * grain, std::min(n, (b + 1) * grain)});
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
