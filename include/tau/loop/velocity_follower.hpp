#pragma once
// Jog and brake: the TCP follows a velocity through a ramp with an acceleration limit. A jog
// aims at the commanded velocity (times the speed override) until its timeout and never past
// the workspace (it brakes when its stopping point would leave it); a brake aims at rest.
#include <cstdint>

#include "tau/loop/arm.hpp"
#include "tau/motion/velocity_ramp.hpp"

namespace tau::loop {

class VelocityFollower {
 public:
  /// A jog starts at rest at `tcp`.
  void start_jog(const Vec3& tcp) noexcept;
  /// A JOG command: `velocity` [m/s] until `until_ns`, with the jog's limits.
  void jog(const Vec3& velocity, std::int64_t until_ns,
           const motion::VelocityLimits& limits) noexcept;
  /// Brake from `tcp` moving at `velocity` to rest at `decel_m_s2`.
  void brake(const Vec3& tcp, const Vec3& velocity, double max_speed_m_s,
             double decel_m_s2) noexcept;
  /// One cycle of `dt_s` at `now_ns`; returns the TCP setpoint.
  [[nodiscard]] Vec3 step(double dt_s, std::int64_t now_ns, double override_factor,
                          const Arm& arm) noexcept;
  /// At rest with nothing more to do (a brake done, or a jog whose velocity ended).
  [[nodiscard]] bool done() const noexcept {
    return ramp_.at_rest() && (braking_ || jog_velocity_.isZero());
  }
  [[nodiscard]] bool braking() const noexcept { return braking_; }
  [[nodiscard]] const Vec3& velocity() const noexcept { return ramp_.velocity(); }

 private:
  motion::VelocityRamp ramp_;
  Vec3 jog_velocity_ = Vec3::Zero();  ///< what the last JOG asked for [m/s]
  std::int64_t until_ns_ = 0;
  bool braking_ = false;
};

}  // namespace tau::loop
