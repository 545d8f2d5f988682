#pragma once
// The cell's speed override: the factor path time runs at, ramped at a bounded rate. A stop
// freezes the factor (its deceleration is planned for it) and releases it when it is done.
#include "tau/motion/time_scale.hpp"

namespace tau::loop {

class SpeedOverride {
 public:
  /// An override below this counts as paused.
  static constexpr double kPausedFactor = 1e-6;

  explicit SpeedOverride(double rate_per_s) noexcept : scale_(rate_per_s) {}

  /// The cell's override (0..1, checked by the caller); applied now unless `frozen`.
  void set(double fraction, bool frozen) noexcept {
    target_ = fraction;
    if (!frozen) (void)scale_.set_target(fraction);
  }
  /// Holds the factor where it is (a stop).
  void freeze() noexcept { (void)scale_.set_target(scale_.factor()); }
  /// Ramps back to the cell's override.
  void release() noexcept { (void)scale_.set_target(target_); }
  /// Advances by `dt_s` of real time; returns the path time that passed.
  double step(double dt_s) noexcept { return scale_.step(dt_s); }
  [[nodiscard]] double factor() const noexcept { return scale_.factor(); }
  [[nodiscard]] bool paused() const noexcept { return scale_.factor() < kPausedFactor; }
  /// The cell's override, as published.
  [[nodiscard]] double target() const noexcept { return target_; }

 private:
  motion::TimeScale scale_;
  double target_ = 1.0;
};

}  // namespace tau::loop
