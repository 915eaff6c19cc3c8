#pragma once
// SIGINT/SIGTERM for commands that stop cleanly (bake, batch): the first signal sets
// stop_requested (the command finishes cleanly, removes its temporaries, then exits 128 + signal);
// the handler then gives the signal back its default action, so a second one stops at once.
#include <atomic>
#include <csignal>

namespace volskin::app {

inline std::atomic<bool> stop_requested{false};
inline volatile std::sig_atomic_t stop_signal = 0;
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" inline void on_stop_signal(int signal) {
  stop_signal = signal;
  stop_requested.store(true);
  std::signal(signal, SIG_DFL);
}

/// Installs the handlers while alive and restores the previous ones afterwards.
class StopSignals {
public:
  StopSignals() {
    previous_int_ = std::signal(SIGINT, on_stop_signal);
    previous_term_ = std::signal(SIGTERM, on_stop_signal);
  }
  ~StopSignals() {
    std::signal(SIGINT, previous_int_);
    std::signal(SIGTERM, previous_term_);
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

private:
  void (*previous_int_)(int) = SIG_DFL;
  void (*previous_term_)(int) = SIG_DFL;
};

} // namespace volskin::app
