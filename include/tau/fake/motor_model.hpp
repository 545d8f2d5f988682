#pragma once
// Axis model of the fake drive: a position loop with velocity feed-forward, velocity and
// acceleration limits, integrated in fixed sub-steps. Pure and deterministic (no clock reads).
#include <cstdint>

namespace tau::fake {

/// Parameters of the simulated axis. Positions in drive counts, time in seconds.
struct MotorParams {
  /// Proportional gain of the position loop [1/s]; the tracking lag of a ramp without
  /// feed-forward is v / gain (a 10 ms time constant at the default).
  double position_gain_per_s = 100.0;
  /// Fraction (0..1) of the demand velocity fed forward; below 1 a ramp lags by
  /// (1 - ff) * v / gain.
  double velocity_feedforward = 0.9;
  /// Velocity limit [counts/s]. Default: a 3000 rpm motor with a 2^20-count encoder behind a
  /// 64:1 gear (the project's 1.07e7 counts/rad scale), about 4.7 rad/s at the arm.
  double max_velocity_counts_per_s = 5.0e7;
  /// Acceleration limit [counts/s^2] (about 47 rad/s^2 at the arm); also the quick-stop and
  /// fault-reaction deceleration.
  double max_acceleration_counts_per_s2 = 5.0e8;
  /// Largest integration step [ns].
  std::int64_t max_step_ns = 250'000;
};

/// Throws std::invalid_argument naming the parameter when a value is out of range.
void validate(const MotorParams& params);

class MotorModel {
 public:
  explicit MotorModel(const MotorParams& params, double position_counts = 0.0) noexcept;

  /// Integrates `dt_ns` (split into steps of at most max_step_ns) towards `demand_counts`,
  /// moving at `demand_velocity_counts_per_s` (feed-forward). noexcept, allocation-free.
  void step(double demand_counts, double demand_velocity_counts_per_s, std::int64_t dt_ns) noexcept;
  /// Brakes to standstill at the acceleration limit (quick stop, fault reaction, disabled).
  void brake(std::int64_t dt_ns) noexcept;

  [[nodiscard]] double position_counts() const noexcept { return position_; }
  [[nodiscard]] double velocity_counts_per_s() const noexcept { return velocity_; }
  [[nodiscard]] bool at_rest() const noexcept { return velocity_ == 0.0; }
  [[nodiscard]] const MotorParams& params() const noexcept { return params_; }
  void set_position(double position_counts) noexcept {
    position_ = position_counts;
    velocity_ = 0.0;
  }

 private:
  void substep(double demand, double demand_velocity, double dt_s) noexcept;
  void brake_substep(double dt_s) noexcept;

  MotorParams params_;
  double position_;
  double velocity_ = 0.0;
};

}  // namespace tau::fake
