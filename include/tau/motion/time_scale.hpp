#pragma once
// Speed override: a factor k in [0, 1] by which path time advances against loop time, ramped
// toward its target at a bounded rate so that a change of the override never steps the path
// speed. Each cycle step(dt) returns the path-time increment dτ = (mean of k over the step)·dt,
// exact for the ramp (when the target is reached within the step, the ramp up to that moment
// and the target after it). Header-only: noexcept, no allocation, constant time.
//
// The rate bounds dk/dt, so the path acceleration added by an override change is k̇·v ≤
// max_rate·v: at v = 0.25 m/s and the default 2/s, 0.5 m/s². (A jump of dk/dt itself, at the
// start and end of a ramp, is a jump of that acceleration.)
#include <algorithm>
#include <cmath>

namespace tau::motion {

class TimeScale {
 public:
  static constexpr double kDefaultMaxRate = 2.0;  ///< [1/s]: 0 → 1 in 0.5 s

  /// Factor and target 1 (full speed), ramp rate max_rate_per_s [1/s] (the default when it is
  /// not > 0 or NaN; +infinity: the factor steps).
  explicit TimeScale(double max_rate_per_s = kDefaultMaxRate) noexcept {
    (void)set_max_rate(max_rate_per_s);
  }

  /// Ramp rate [1/s]: > 0, +infinity allowed (steps). False (unchanged) otherwise.
  bool set_max_rate(double max_rate_per_s) noexcept {
    if (std::isnan(max_rate_per_s) || !(max_rate_per_s > 0.0)) return false;
    max_rate_ = max_rate_per_s;
    return true;
  }

  /// Target factor, clamped to [0, 1] (±infinity to the ends). False (ignored) for NaN.
  bool set_target(double k) noexcept {
    if (std::isnan(k)) return false;
    target_ = std::clamp(k, 0.0, 1.0);
    return true;
  }

  /// Factor and target at once, no ramp (e.g. at the start of a move); clamped, NaN ignored.
  bool reset(double k) noexcept {
    if (!set_target(k)) return false;
    factor_ = target_;
    return true;
  }

  /// Advances one cycle of dt_s [s]: the factor by at most max_rate·dt toward the target.
  /// Returns dτ [s], the path time of the cycle; 0 unless dt_s is finite and > 0.
  double step(double dt_s) noexcept {
    if (!std::isfinite(dt_s) || !(dt_s > 0.0)) return 0.0;
    const double k0 = factor_;
    const double gap = target_ - k0;
    const double t_reach = std::abs(gap) / max_rate_;  // 0 with an unlimited rate
    if (t_reach >= dt_s) {
      factor_ = std::clamp(k0 + std::copysign(max_rate_ * dt_s, gap), 0.0, 1.0);
      return 0.5 * (k0 + factor_) * dt_s;
    }
    factor_ = target_;
    return 0.5 * (k0 + target_) * t_reach + target_ * (dt_s - t_reach);
  }

  [[nodiscard]] double factor() const noexcept { return factor_; }
  [[nodiscard]] double target() const noexcept { return target_; }
  [[nodiscard]] double max_rate() const noexcept { return max_rate_; }

 private:
  double factor_ = 1.0;
  double target_ = 1.0;
  double max_rate_ = kDefaultMaxRate;
};

}  // namespace tau::motion
