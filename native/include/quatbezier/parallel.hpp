// A minimal fork-join over index ranges with std::thread. Exceptions thrown
// by a worker are caught and rethrown in the calling thread (an exception
// escaping a std::thread would terminate the process).
#pragma once

#include <cstddef>
#include <functional>

namespace quatbezier {

/// Threads used when the caller passes 0: QUATBEZIER_NUM_THREADS if it is set
/// to a positive integer, else the hardware concurrency (at least 1).
unsigned default_thread_count();

/// Calls fn(begin, end) over [0, n) split into contiguous chunks of at least
/// min_chunk items, on up to `threads` threads (0 = default_thread_count()).
/// The calling thread runs the first chunk itself.
void parallel_for(std::size_t n, std::size_t min_chunk, unsigned threads,
                  const std::function<void(std::size_t, std::size_t)>& fn);

}  // namespace quatbezier
