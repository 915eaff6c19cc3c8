#pragma once
// The one parallel helper of volskin. Results never depend on the thread count: callers write
// to disjoint slots and reduce in index order afterwards.
#include <algorithm>
#include <cstddef>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_group.h>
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

/// Calls body(i, memory) for the items in `order`, in parallel on up to parallel_threads() items,
/// but only as far as their needs fit `budget` together (in order: an item waits for the ones
/// before it to finish; one that needs more than the budget runs alone). `memory` is what the
/// item may use: its need, at most the budget. A thread with nothing that fits returns to the pool
/// (it helps the running items' frames); it is started again when an item finishes.
template <class Body>
void run_within_budget(const std::vector<std::size_t>& order, const std::vector<double>& need, double budget,
                       Body&& body) {
  const std::size_t threads = parallel_threads();
  std::mutex mutex;
  std::size_t next = 0, running = 0, slots = 0;
  double used = 0;
  tbb::task_group group;
  std::function<void()> slot = [&] {
    for (;;) {
      std::size_t i = 0;
      double reserved = 0;
      {
        std::lock_guard lock(mutex);
        if (next < order.size()) reserved = std::min(need[order[next]], budget);
        if (next == order.size() || (running > 0 && used + reserved > budget)) {
          --slots;
          return;
        }
        i = order[next++];
        used += reserved;
        ++running;
      }
      body(i, reserved);
      std::size_t spawn = 0;
      {
        std::lock_guard lock(mutex);
        used -= reserved;
        --running;
        if (next < order.size()) spawn = threads - slots, slots = threads;
      }
      for (std::size_t s = 0; s < spawn; ++s) group.run(slot);
    }
  };
  slots = threads;
  for (std::size_t s = 0; s < threads; ++s) group.run(slot);
  group.wait();
}

/// One T per worker thread, made by make() on the thread's first local(): the frame pipelines and
/// scratch buffers of a parallel loop (parallel_for_each, parallel_ordered). Results must not depend on
/// which thread's value an index gets.
template <class T>
class PerThread {
public:
  /// make() returns a T (by value); it is called once on each thread that asks for its value.
  template <class Make>
  explicit PerThread(Make make) : values_(std::move(make)) {}
  /// The calling thread's value (made now if it has none yet).
  T& local() { return values_.local(); }
  /// Destroys every thread's value.
  void clear() { values_.clear(); }
  /// The values made so far, in no particular order (for reductions whose result does not depend on it).
  auto begin() { return values_.begin(); }
  /// The end of begin()'s range.
  auto end() { return values_.end(); }
private:
  tbb::enumerable_thread_specific<T> values_;
};

/// Limits the whole process to `threads` worker threads while alive (0: all cores).
class ThreadLimit {
public:
  /// At most `threads` worker threads from now until destruction; 0 or less: no limit.
  explicit ThreadLimit(int threads) {
    if (threads > 0)
      control_ = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                       static_cast<std::size_t>(threads));
  }
private:
  std::unique_ptr<tbb::global_control> control_;
};

} // namespace volskin
