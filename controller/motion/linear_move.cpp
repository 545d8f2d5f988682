#include "tau/motion/linear_move.hpp"

#include <algorithm>
#include <cmath>

namespace tau::motion {

namespace {

// A change of speed by dv (> 0) from and to zero acceleration within accel a and jerk j:
// jerk phases of tj, a hold of ta at the peak acceleration.
struct RampTimes {
  double tj = 0.0;
  double ta = 0.0;
  double a_peak = 0.0;
  [[nodiscard]] double duration() const noexcept { return 2.0 * tj + ta; }
};

RampTimes ramp_times(double dv, double a, double j) noexcept {
  RampTimes r;
  if (!(dv > 0.0)) return r;
  if (std::isinf(j)) {
    r.a_peak = a;
    r.ta = dv / a;
  } else if (dv >= (a / j) * a) {  // reaches the acceleration limit (a·a/j: no underflow of a²)
    r.a_peak = a;
    r.tj = a / j;
    r.ta = dv / a - r.tj;
  } else {  // the jerk phases alone make dv (square roots apart: dv·j may underflow)
    r.a_peak = std::sqrt(dv) * std::sqrt(j);
    r.tj = std::sqrt(dv / j);
  }
  return r;
}

// The peak speed for which accelerating from rest and decelerating to rest cover `length`
// (each ramp covers v·T(v)/2, so the pair covers v·T(v)). The jerk-only solution is tried
// first: it is the answer when it stays below the acceleration limit (v < a²/j); otherwise
// the root of v² + (a²/j)·v − a·length = 0, written without cancellation and with hypot so
// that extreme limits (a/j of 1e300) neither overflow nor lose the branch.
double peak_speed_for(double length, double a, double j) noexcept {
  if (std::isinf(j)) return std::sqrt(length * a);
  const double aj = a / j;
  const double v_jerk = std::cbrt(0.25 * length * length * j);  // 2·v·sqrt(v/j) = length
  if (v_jerk < aj * a) return v_jerk;
  return 2.0 * length / (aj + std::hypot(aj, 2.0 * std::sqrt(length / a)));
}

}  // namespace

PlanStatus LinearMove::plan(const Vec3& start_m, const Vec3& goal_m,
                            const PathLimits& limits) noexcept {
  if (!start_m.allFinite() || !goal_m.allFinite()) return PlanStatus::kNonFinite;
  if (!std::isfinite(limits.max_speed_m_s) || !std::isfinite(limits.max_accel_m_s2) ||
      limits.max_speed_m_s <= 0.0 || limits.max_accel_m_s2 <= 0.0 ||
      std::isnan(limits.max_jerk_m_s3) || limits.max_jerk_m_s3 <= 0.0) {
    return PlanStatus::kInvalidLimits;
  }
  start_ = start_m;
  goal_ = goal_m;
  const Vec3 delta = goal_m - start_m;
  const double length = delta.norm();
  direction_ = length > 0.0 ? Vec3(delta / length) : Vec3::Zero();
  accel_ = limits.max_accel_m_s2;
  jerk_ = limits.max_jerk_m_s3;
  num_phases_ = 0;
  cursor_ = State{};
  // Peak speed: the limit, or less when the move is too short to reach it.
  double v = limits.max_speed_m_s;
  if (v * ramp_times(v, accel_, jerk_).duration() > length) {
    v = std::min(v, peak_speed_for(length, accel_, jerk_));
  }
  const double s_ramp = 0.5 * v * ramp_times(v, accel_, jerk_).duration();
  ramp(v, 1.0);
  if (v > 0.0) push(std::max(0.0, length - 2.0 * s_ramp) / v, 0.0);
  decel_from_ = num_phases_;
  ramp(v, -1.0);
  t_end_ = cursor_.t;
  s_end_ = length;
  return PlanStatus::kOk;
}

void LinearMove::push(double duration, double jerk) noexcept {
  if (!(duration > 0.0) || num_phases_ >= kMaxPhases) return;
  phases_[num_phases_++] = Phase{cursor_.t, cursor_.s, cursor_.v, cursor_.a, jerk};
  const double d = duration;
  cursor_.s += cursor_.v * d + 0.5 * cursor_.a * d * d + jerk * d * d * d / 6.0;
  cursor_.v += cursor_.a * d + 0.5 * jerk * d * d;
  cursor_.a += jerk * d;
  cursor_.t += d;
}

void LinearMove::ramp(double dv, double sign) noexcept {
  const RampTimes r = ramp_times(dv, accel_, jerk_);
  if (r.duration() <= 0.0) return;
  if (r.tj > 0.0) {
    push(r.tj, sign * jerk_);
    cursor_.a = sign * r.a_peak;  // exact, not the rounded integral
  } else {
    cursor_.a = sign * r.a_peak;  // no jerk limit: the acceleration steps
  }
  push(r.ta, 0.0);
  if (r.tj > 0.0) push(r.tj, -sign * jerk_);
  cursor_.a = 0.0;
}

int LinearMove::phase_index(double t) const noexcept {
  int i = num_phases_ - 1;
  while (i > 0 && t < phases_[i].t0) --i;
  return i;
}

LinearMove::State LinearMove::state_at(double t_s) const noexcept {
  if (num_phases_ == 0 || t_s <= 0.0) return State{std::max(0.0, t_s), 0.0, 0.0, 0.0};
  if (t_s >= t_end_) return State{t_s, s_end_, 0.0, 0.0};
  const Phase& p = phases_[phase_index(t_s)];
  const double d = t_s - p.t0;
  State st;
  st.t = t_s;
  st.s = std::clamp(p.s0 + p.v0 * d + 0.5 * p.a0 * d * d + p.j * d * d * d / 6.0, 0.0, s_end_);
  st.v = std::max(0.0, p.v0 + p.a0 * d + 0.5 * p.j * d * d);
  st.a = p.a0 + p.j * d;
  return st;
}

double LinearMove::distance(double t_s) const noexcept { return state_at(t_s).s; }

double LinearMove::speed(double t_s) const noexcept { return state_at(t_s).v; }

double LinearMove::acceleration(double t_s) const noexcept { return state_at(t_s).a; }

Vec3 LinearMove::position(double t_s) const noexcept {
  return start_ + direction_ * distance(t_s);
}

void LinearMove::stop(double t_s) noexcept {
  if (num_phases_ == 0 || t_s >= t_end_) return;
  const double t = std::max(0.0, t_s);
  const int k = phase_index(t);
  if (k >= decel_from_) return;  // already on the way to rest
  cursor_ = state_at(t);
  // Keep the phases up to the current one (it is overridden from t on), then: bring a
  // positive acceleration down to zero at the jerk limit (the speed still rises meanwhile),
  // then decelerate from that speed to rest.
  num_phases_ = cursor_.t > 0.0 ? k + 1 : 0;
  decel_from_ = num_phases_;
  if (cursor_.a > 0.0) {
    if (std::isinf(jerk_)) {
      cursor_.a = 0.0;
    } else {
      push(cursor_.a / jerk_, -jerk_);
      cursor_.a = 0.0;
    }
  }
  ramp(cursor_.v, -1.0);
  t_end_ = cursor_.t;
  s_end_ = cursor_.s;
  if (num_phases_ == 0) {  // stopped at rest at the start
    t_end_ = 0.0;
    s_end_ = 0.0;
  }
}

}  // namespace tau::motion
