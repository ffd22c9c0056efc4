#include "quatbezier/parallel.hpp"

#include <algorithm>
#include <cstdlib>
#include <exception>
#include <thread>
#include <vector>

namespace quatbezier {

unsigned default_thread_count() {
    if (const char* env = std::getenv("QUATBEZIER_NUM_THREADS")) {
        char* end = nullptr;
        const long v = std::strtol(env, &end, 10);
        if (end != env && *end == '\0' && v > 0) return static_cast<unsigned>(std::min(v, 256L));
    }
    return std::max(1u, std::thread::hardware_concurrency());
}

void parallel_for(std::size_t n, std::size_t min_chunk, unsigned threads,
                  const std::function<void(std::size_t, std::size_t)>& fn) {
    if (n == 0) return;
    if (threads == 0) threads = default_thread_count();
    min_chunk = std::max<std::size_t>(min_chunk, 1);
    const std::size_t chunks =
        std::max<std::size_t>(1, std::min<std::size_t>(threads, n / min_chunk));
    if (chunks == 1) {
        fn(0, n);
        return;
    }
    std::vector<std::exception_ptr> errors(chunks);
    std::vector<std::thread> workers;
    workers.reserve(chunks - 1);
    auto bounds = [&](std::size_t c) { return n * c / chunks; };
    auto guarded = [&](std::size_t c) {
        try {
            fn(bounds(c), bounds(c + 1));
        } catch (...) {
            errors[c] = std::current_exception();
        }
    };
    for (std::size_t c = 1; c < chunks; ++c) {
        try {
            workers.emplace_back(guarded, c);
        } catch (...) {
            guarded(c);  // no thread available: do the chunk here
        }
    }
    guarded(0);
    for (auto& w : workers) w.join();
    for (auto& e : errors) {
        if (e) std::rethrow_exception(e);
    }
}

}  // namespace quatbezier
