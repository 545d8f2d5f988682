#pragma once
// The loop's time: the cycle count, the cycle's time, and the motion's time base. The motion
// advances by the cycle's measured time, at least one period (the first cycle, a clock that
// stood still) and at most 1 + max_catch_up_periods periods (README "Time base").
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace tau::loop {

class CycleClock {
 public:
  CycleClock(double period_s, double max_catch_up_periods) noexcept
      : period_s_(period_s), most_s_(period_s * (1.0 + max_catch_up_periods)) {}

  /// A new cycle at `now_ns` (CLOCK_MONOTONIC [ns]).
  void tick(std::int64_t now_ns) noexcept {
    const std::int64_t previous = cycle_ == 0 ? now_ns : now_ns_;
    if (cycle_ == 0) motion_ns_ = now_ns;
    now_ns_ = now_ns;
    ++cycle_;
    const double measured = static_cast<double>(now_ns_ - previous) * 1e-9;
    late_ = measured > 1.5 * period_s_;
    motion_dt_s_ = std::clamp(measured, period_s_, most_s_);
    motion_ns_ += static_cast<std::int64_t>(std::llround(motion_dt_s_ * 1e9));
  }
  [[nodiscard]] std::uint64_t cycle() const noexcept { return cycle_; }
  [[nodiscard]] std::int64_t now_ns() const noexcept { return now_ns_; }
  /// This cycle came more than 1.5 periods after the one before (an overrun).
  [[nodiscard]] bool late() const noexcept { return late_; }
  /// This cycle's advance of the motion [s].
  [[nodiscard]] double motion_dt_s() const noexcept { return motion_dt_s_; }
  /// The motion's clock [s] (streams play in it).
  [[nodiscard]] double motion_s() const noexcept { return static_cast<double>(motion_ns_) * 1e-9; }

 private:
  double period_s_;
  double most_s_;
  std::uint64_t cycle_ = 0;
  std::int64_t now_ns_ = 0;
  std::int64_t motion_ns_ = 0;
  double motion_dt_s_ = 0.0;
  bool late_ = false;
};

}  // namespace tau::loop
