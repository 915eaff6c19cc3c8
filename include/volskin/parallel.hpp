#pragma once
// The one parallel helper of volskin. Results never depend on the thread count: callers write
// to disjoint slots and reduce in index order afterwards.
#include <cstddef>
#include <memory>

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

namespace volskin {

/// Calls body(i) for i in [0, n), in parallel, one index per task (coarse work: frames, files).
template <class Body>
void parallel_for_each(std::size_t n, Body&& body) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) body(i);
  });
}

/// Calls work(i) for i in [0, n) in parallel and then emit(i) serially in index order, with at most
/// `window` indices between the first not yet emitted and the last started: index i may use slot
/// i % window of a caller's buffers from work(i) until its emit(i) returns (streaming output in
/// order with memory for `window` items, whatever the thread count).
template <class Work, class Emit>
void parallel_ordered(std::size_t n, std::size_t window, Work&& work, Emit&& emit) {
  std::size_t next = 0;
  tbb::parallel_pipeline(
      window < 1 ? 1 : window,
      tbb::make_filter<void, std::size_t>(tbb::filter_mode::serial_in_order,
                                          [&](tbb::flow_control& control) -> std::size_t {
                                            if (next == n) control.stop();
                                            return next == n ? 0 : next++;
                                          }) &
          tbb::make_filter<std::size_t, std::size_t>(tbb::filter_mode::parallel, [&](std::size_t i) {
            work(i);
            return i;
          }) &
          tbb::make_filter<std::size_t, void>(tbb::filter_mode::serial_in_order, [&](std::size_t i) { emit(i); }));
}

/// The threads parallel work may use now (the cores, or fewer under a ThreadLimit).
inline std::size_t parallel_threads() {
  const auto arena = static_cast<std::size_t>(tbb::this_task_arena::max_concurrency());
  const std::size_t limit = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
  const std::size_t threads = arena < limit ? arena : limit;
  return threads > 0 ? threads : 1;
}

/// Limits the whole process to `threads` worker threads while alive (0: all cores).
class ThreadLimit {
public:
  explicit ThreadLimit(int threads) {
    if (threads > 0)
      control_ = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                       static_cast<std::size_t>(threads));
  }
private:
  std::unique_ptr<tbb::global_control> control_;
};

} // namespace volskin
