#pragma once
// Fixed-rate cycle timing for the real-time loop: sleep to absolute CLOCK_MONOTONIC deadlines,
// measure wake-up latency and compute time, and on an overrun count it and re-phase instead of
// bursting through the missed cycles.
#include <time.h>

#include <cstdint>

namespace tau::loop {

/// The system clock the loop runs on: CLOCK_MONOTONIC, absolute-deadline sleep.
struct MonotonicClock {
  /// Current time [ns] on CLOCK_MONOTONIC.
  static std::int64_t now_ns() noexcept {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
  }
  /// Sleeps until the absolute time `deadline_ns`; retries on EINTR.
  static void sleep_until_ns(std::int64_t deadline_ns) noexcept {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(deadline_ns / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(deadline_ns % 1'000'000'000);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
    }
  }
};

/// Counters of a running cycle, all updated by the real-time thread only.
struct CycleStats {
  std::uint64_t cycles = 0;              ///< cycles started
  std::uint64_t overruns = 0;            ///< cycles whose deadline had passed when waited for
  std::uint64_t missed_periods = 0;      ///< whole periods skipped by re-phasing
  std::int64_t last_latency_ns = 0;      ///< wake-up latency of the last cycle [ns]
  std::int64_t max_latency_ns = 0;       ///< largest wake-up latency seen [ns]
  std::int64_t last_compute_ns = 0;      ///< time from wake-up to the next wait [ns]
  std::int64_t max_compute_ns = 0;       ///< largest compute time seen [ns]
  std::int64_t sum_latency_ns = 0;       ///< for the mean [ns]
};

/// Drives one fixed-rate cycle on `Clock` (MonotonicClock in production, a fake in tests).
/// Usage: `start()` once, then in the loop `wait_next()`, do the cycle's work, repeat.
/// All members are real-time safe: no allocation, no locks, no exceptions.
template <class Clock = MonotonicClock>
class CyclicTimer {
 public:
  /// `period_ns` > 0 is a precondition (validated by the caller's configuration).
  explicit CyclicTimer(std::int64_t period_ns, Clock clock = Clock{}) noexcept
      : period_ns_(period_ns), clock_(clock) {}

  /// Sets the first deadline one period from now.
  void start() noexcept {
    const std::int64_t now = clock_.now_ns();
    next_ns_ = now + period_ns_;
    woke_ns_ = now;
    started_ = true;
  }

  /// Sleeps until the next deadline and returns the deadline of this cycle [ns]. If the
  /// deadline has already passed (overrun), counts it and re-phases: the cycle starts now and
  /// the following deadline is one period later, so no burst of catch-up cycles follows.
  std::int64_t wait_next() noexcept {
    if (!started_) start();
    const std::int64_t before = clock_.now_ns();
    stats_.last_compute_ns = before - woke_ns_;
    if (stats_.last_compute_ns > stats_.max_compute_ns) stats_.max_compute_ns = stats_.last_compute_ns;
    std::int64_t deadline = next_ns_;
    if (before > deadline) {
      ++stats_.overruns;
      const std::int64_t late = before - deadline;
      stats_.missed_periods += static_cast<std::uint64_t>(late / period_ns_);
      deadline = before;  // re-phase
    } else {
      clock_.sleep_until_ns(deadline);
    }
    woke_ns_ = clock_.now_ns();
    const std::int64_t latency = woke_ns_ - deadline;
    stats_.last_latency_ns = latency;
    stats_.sum_latency_ns += latency;
    if (latency > stats_.max_latency_ns) stats_.max_latency_ns = latency;
    ++stats_.cycles;
    next_ns_ = deadline + period_ns_;
    return deadline;
  }

  [[nodiscard]] std::int64_t period_ns() const noexcept { return period_ns_; }
  [[nodiscard]] const CycleStats& stats() const noexcept { return stats_; }
  [[nodiscard]] Clock& clock() noexcept { return clock_; }

 private:
  std::int64_t period_ns_;
  Clock clock_;
  std::int64_t next_ns_ = 0;
  std::int64_t woke_ns_ = 0;
  bool started_ = false;
  CycleStats stats_{};
};

}  // namespace tau::loop
