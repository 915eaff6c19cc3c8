#pragma once
// The one parallel helper of volskin. Results never depend on the thread count: callers write
// to disjoint slots and reduce in index order afterwards.
#include <cstddef>
#include <memory>

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

namespace volskin {

/// Calls body(i) for i in [0, n), in parallel, one index per task (coarse work: frames, files).
template <class Body>
void parallel_for_each(std::size_t n, Body&& body) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) body(i);
  });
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
