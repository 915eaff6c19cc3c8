// run_within_budget: the admission batch uses to run files in parallel only as far as their memory
// estimates fit the budget together.
#define BOOST_TEST_MODULE parallel
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <numeric>
#include <random>
#include <thread>
#include <vector>

#include "volskin/core/parallel.hpp"

using namespace volskin;

namespace {

/// What a run saw: how often each item ran, the memory each was given, the largest sum of the
/// memory of items running at once, and the most items running at once.
struct Observed {
  std::vector<int> runs;
  std::vector<double> given;
  double peak_used = 0;
  std::size_t peak_running = 0;
  bool alone_when_over = true;  ///< every item needing more than the budget ran with no other
};

/// Runs the items; each body waits up to `hold` for a second item to be running (so that items that
/// may overlap do), then returns.
Observed run(const std::vector<double>& need, double budget, std::chrono::milliseconds hold) {
  std::vector<std::size_t> order(need.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  Observed seen;
  seen.runs.assign(need.size(), 0);
  seen.given.assign(need.size(), -1);
  std::mutex mutex;
  std::condition_variable changed;
  double used = 0;
  std::size_t running = 0;
  bool over_running = false;
  run_within_budget(order, need, budget, [&](std::size_t i, double memory) {
    std::unique_lock lock(mutex);
    ++seen.runs[i];
    seen.given[i] = memory;
    used += memory;
    ++running;
    const bool over = need[i] > budget;
    if (over_running || (over && running > 1)) seen.alone_when_over = false;
    over_running = over_running || over;
    seen.peak_used = std::max(seen.peak_used, used);
    seen.peak_running = std::max(seen.peak_running, running);
    changed.notify_all();
    changed.wait_for(lock, hold, [&] { return running > 1; });
    used -= memory;
    --running;
    if (over) over_running = false;
    changed.notify_all();
  });
  return seen;
}

} // namespace

BOOST_AUTO_TEST_CASE(items_run_once_and_together_only_as_far_as_the_budget_allows) {
  const ThreadLimit threads(4);
  std::mt19937 random(7);
  std::uniform_real_distribution<double> size(0.05, 1.5);
  for (int repeat = 0; repeat < 20; ++repeat) {
    std::vector<double> need(12);
    for (auto& n : need) n = size(random);
    const double budget = 1.0;
    const Observed seen = run(need, budget, std::chrono::milliseconds(20));
    for (std::size_t i = 0; i < need.size(); ++i) {
      BOOST_TEST(seen.runs[i] == 1);
      BOOST_TEST(seen.given[i] == std::min(need[i], budget));
    }
    BOOST_TEST(seen.peak_used <= budget);
    BOOST_TEST(seen.alone_when_over);
  }
}

BOOST_AUTO_TEST_CASE(items_that_fit_run_in_parallel) {
  const ThreadLimit threads(2);
  if (parallel_threads() < 2) return;  // one core: nothing can overlap (CI has two)
  const Observed seen = run({0.2, 0.2, 0.2, 0.2}, 1.0, std::chrono::milliseconds(2000));
  BOOST_TEST(seen.peak_running == 2u);
  BOOST_TEST(seen.peak_used == 0.4);
}

BOOST_AUTO_TEST_CASE(items_that_do_not_fit_together_run_one_after_another) {
  const ThreadLimit threads(2);
  const Observed seen = run({0.6, 0.6, 0.6}, 1.0, std::chrono::milliseconds(50));
  BOOST_TEST(seen.peak_running == 1u);
  BOOST_TEST(seen.peak_used == 0.6);
  BOOST_TEST((seen.runs == std::vector<int>{1, 1, 1}));
}
