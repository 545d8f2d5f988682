#include "tau/loop/velocity_follower.hpp"

namespace tau::loop {

void VelocityFollower::start_jog(const Vec3& tcp) noexcept {
  (void)ramp_.reset(tcp, Vec3::Zero());
  braking_ = false;
}

void VelocityFollower::jog(const Vec3& velocity, std::int64_t until_ns,
                           const motion::VelocityLimits& limits) noexcept {
  (void)ramp_.set_limits(limits);
  jog_velocity_ = velocity;
  until_ns_ = until_ns;
}

void VelocityFollower::brake(const Vec3& tcp, const Vec3& velocity, double max_speed_m_s,
                             double decel_m_s2) noexcept {
  (void)ramp_.reset(tcp, velocity.allFinite() ? velocity : Vec3::Zero());
  (void)ramp_.set_limits(
      motion::VelocityLimits{std::max(max_speed_m_s, velocity.norm()), decel_m_s2});
  (void)ramp_.set_target(Vec3::Zero());
  braking_ = true;
}

Vec3 VelocityFollower::step(double dt_s, std::int64_t now_ns, double override_factor,
                            const Arm& arm) noexcept {
  if (!braking_) {
    if (now_ns >= until_ns_) jog_velocity_ = Vec3::Zero();
    (void)ramp_.set_target(jog_velocity_ * override_factor);
    // Never jog past the workspace: brake when the stopping point would leave it.
    motion::VelocityRamp next = ramp_;
    next.step(dt_s);
    if (!arm.reachable(next.stopping_point())) {
      jog_velocity_ = Vec3::Zero();
      (void)ramp_.set_target(Vec3::Zero());
    }
  }
  ramp_.step(dt_s);
  return ramp_.position();
}

}  // namespace tau::loop
