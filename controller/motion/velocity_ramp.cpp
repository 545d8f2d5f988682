#include "tau/motion/velocity_ramp.hpp"

#include <cmath>

namespace tau::motion {

namespace {

bool valid_limit(double x) noexcept {
  return std::isfinite(x) && x > 0.0;
}

// v scaled down to the speed limit along its direction (finite v).
Vec3 clamp_speed(const Vec3& v, double max_speed) noexcept {
  const double speed = v.stableNorm();
  return speed > max_speed ? Vec3(v * (max_speed / speed)) : v;
}

}  // namespace

bool VelocityRamp::set_limits(const VelocityLimits& limits) noexcept {
  if (!valid_limit(limits.max_speed_m_s) || !valid_limit(limits.max_accel_m_s2)) return false;
  limits_ = limits;
  target_ = clamp_speed(target_, limits_.max_speed_m_s);
  return true;
}

bool VelocityRamp::reset(const Vec3& position_m, const Vec3& velocity_m_s) noexcept {
  if (!position_m.allFinite() || !velocity_m_s.allFinite()) return false;
  p_ = position_m;
  v_ = velocity_m_s;
  target_ = Vec3::Zero();
  return true;
}

bool VelocityRamp::set_target(const Vec3& velocity_m_s) noexcept {
  if (!velocity_m_s.allFinite()) return false;
  target_ = clamp_speed(velocity_m_s, limits_.max_speed_m_s);
  return true;
}

void VelocityRamp::step(double dt_s) noexcept {
  if (!std::isfinite(dt_s) || !(dt_s > 0.0)) return;
  const double accel = limits_.max_accel_m_s2;
  const Vec3 v_old = v_;
  const Vec3 error = target_ - v_;
  const double distance = error.stableNorm();  // in velocity space [m/s]
  const double reach = accel * dt_s;
  if (distance <= reach) {
    // Reached within the step, after distance/accel: the ramp, then the target.
    const double t_reach = distance / accel;
    p_ += 0.5 * t_reach * (v_old + target_) + (dt_s - t_reach) * target_;
    v_ = target_;  // exactly
  } else {
    v_ += error * (reach / distance);
    p_ += 0.5 * dt_s * (v_old + v_);
  }
}

double VelocityRamp::stopping_distance() const noexcept {
  const double speed = v_.stableNorm();
  return speed * (speed / (2.0 * limits_.max_accel_m_s2));
}

Vec3 VelocityRamp::stopping_point() const noexcept {
  return p_ + v_ * (v_.stableNorm() / (2.0 * limits_.max_accel_m_s2));
}

}  // namespace tau::motion
