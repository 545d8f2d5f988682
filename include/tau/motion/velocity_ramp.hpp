#pragma once
// TCP velocity control for jogging and for braking a streamed path: a velocity that follows a
// target velocity with a bounded rate of change, integrated to a position, one control cycle
// per step(). noexcept, no allocation, constant time.
//
// The limit is on the magnitude of the change (a vector rate limit): each step the velocity
// moves by at most max_accel·dt along the error (target − velocity), i.e. on a straight line
// toward the target in velocity space. No axis overshoots its target component, and the target
// is reached exactly (the last step is a partial one), not approached asymptotically: braking
// ends with a velocity of exactly zero.
//
// The position is the exact integral of that piecewise-linear velocity (within a full step the
// trapezoidal rule p += (v_old + v_new)·dt/2; in the step that reaches the target, the ramp up
// to the moment it is reached and the target after it). Braking on a line therefore ends
// exactly at stopping_point(), whatever the cycle times.
//
// Acceleration-limited only, no jerk limit: with a jerk limit the acceleration vector lags
// behind the error when the target turns, and the velocity overshoots the target (or needs a
// planner per change of target). A jerk-limited brake on a straight line is LinearMove::stop.
#include <Eigen/Core>

#include "tau/kin/types.hpp"

namespace tau::motion {

using kin::Vec3;

/// Limits of a VelocityRamp [m/s, m/s²]: finite and > 0.
struct VelocityLimits {
  double max_speed_m_s = 0.25;  ///< the target is scaled down to this speed
  double max_accel_m_s2 = 1.0;  ///< |Δv| ≤ max_accel·dt per step
};

class VelocityRamp {
 public:
  /// Sets the limits; false (unchanged) when one is not finite or ≤ 0. The target is clamped
  /// to a lowered speed limit at once; the velocity ramps down to it.
  bool set_limits(const VelocityLimits& limits) noexcept;
  [[nodiscard]] const VelocityLimits& limits() const noexcept { return limits_; }

  /// Sets position [m] and velocity [m/s] (e.g. those of a streamed path being braked); the
  /// target becomes zero. The velocity is taken as it is, even above max_speed (it then ramps
  /// down). False (unchanged) when a value is not finite.
  bool reset(const Vec3& position_m, const Vec3& velocity_m_s = Vec3::Zero()) noexcept;

  /// Target velocity [m/s], scaled down to max_speed along its direction. False (the target
  /// unchanged) when a component is not finite; the caller decides whether to stop().
  bool set_target(const Vec3& velocity_m_s) noexcept;
  /// Target zero: brake at max_accel.
  void stop() noexcept { target_ = Vec3::Zero(); }

  /// Advances one cycle of dt_s [s]: the velocity by at most max_accel·dt toward the target,
  /// the position by the integral of the velocity over the step. No effect unless dt_s is
  /// finite and > 0.
  void step(double dt_s) noexcept;

  [[nodiscard]] const Vec3& position() const noexcept { return p_; }
  [[nodiscard]] const Vec3& velocity() const noexcept { return v_; }
  [[nodiscard]] const Vec3& target() const noexcept { return target_; }
  /// True when the velocity is exactly zero (braking reaches it exactly).
  [[nodiscard]] bool at_rest() const noexcept { return v_.isZero(0.0); }
  /// Distance to rest when braking from now on at max_accel: |v|²/(2·max_accel) [m].
  [[nodiscard]] double stopping_distance() const noexcept;
  /// Where braking from now on at max_accel comes to rest [m]: p + v·|v|/(2·max_accel).
  [[nodiscard]] Vec3 stopping_point() const noexcept;

 private:
  VelocityLimits limits_{};
  Vec3 p_ = Vec3::Zero();
  Vec3 v_ = Vec3::Zero();
  Vec3 target_ = Vec3::Zero();
};

}  // namespace tau::motion
