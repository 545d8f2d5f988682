#include "tau/motion/linear_move.hpp"

#include <algorithm>
#include <cmath>

namespace tau::motion {

PlanStatus LinearMove::plan(const Vec3& start_m, const Vec3& goal_m,
                            const PathLimits& limits) noexcept {
  if (!start_m.allFinite() || !goal_m.allFinite()) return PlanStatus::kNonFinite;
  if (!std::isfinite(limits.max_speed_m_s) || !std::isfinite(limits.max_accel_m_s2) ||
      limits.max_speed_m_s <= 0.0 || limits.max_accel_m_s2 <= 0.0) {
    return PlanStatus::kInvalidLimits;
  }
  start_ = start_m;
  goal_ = goal_m;
  const Vec3 delta = goal_m - start_m;
  const double length = delta.norm();
  direction_ = length > 0.0 ? Vec3(delta / length) : Vec3::Zero();
  accel_ = limits.max_accel_m_s2;
  const double a = limits.max_accel_m_s2;
  // Peak speed: the limit, or less when the move is too short to reach it (triangle).
  const double v = std::min(limits.max_speed_m_s, std::sqrt(length * a));
  const double t_acc = v / a;
  const double s_acc = 0.5 * v * t_acc;
  const double s_cruise = std::max(0.0, length - 2.0 * s_acc);
  const double t_cruise = v > 0.0 ? s_cruise / v : 0.0;
  phases_[0] = Phase{0.0, 0.0, 0.0, a};
  phases_[1] = Phase{t_acc, s_acc, v, 0.0};
  phases_[2] = Phase{t_acc + t_cruise, s_acc + s_cruise, v, -a};
  num_phases_ = 3;
  t_end_ = 2.0 * t_acc + t_cruise;
  s_end_ = length;
  return PlanStatus::kOk;
}

const LinearMove::Phase& LinearMove::phase_at(double t) const noexcept {
  int i = num_phases_ - 1;
  while (i > 0 && t < phases_[i].t0) --i;
  return phases_[i];
}

double LinearMove::distance(double t_s) const noexcept {
  if (num_phases_ == 0) return 0.0;
  const double t = std::clamp(t_s, 0.0, t_end_);
  const Phase& p = phase_at(t);
  const double dt = t - p.t0;
  return std::clamp(p.s0 + p.v0 * dt + 0.5 * p.a * dt * dt, 0.0, s_end_);
}

double LinearMove::speed(double t_s) const noexcept {
  if (num_phases_ == 0 || t_s <= 0.0 || t_s >= t_end_) return 0.0;
  const Phase& p = phase_at(t_s);
  return std::max(0.0, p.v0 + p.a * (t_s - p.t0));
}

Vec3 LinearMove::position(double t_s) const noexcept {
  return start_ + direction_ * distance(t_s);
}

void LinearMove::stop(double t_s) noexcept {
  if (num_phases_ == 0 || t_s >= t_end_) return;
  const double t = std::max(0.0, t_s);
  const Phase& p = phase_at(t);
  if (p.a < 0.0) return;  // already decelerating at the planned rate
  const double v = speed(t);
  const double s = distance(t);
  // Keep the phases that started by t (accelerate, maybe cruise: one or two, since the
  // decelerating case returned above), then decelerate from (t, s, v) to rest.
  int kept = 0;
  while (kept < num_phases_ && phases_[kept].t0 <= t) ++kept;
  phases_[kept] = Phase{t, s, v, -accel_};
  num_phases_ = kept + 1;
  t_end_ = t + v / accel_;
  s_end_ = s + 0.5 * v * v / accel_;
}

}  // namespace tau::motion
