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

LinearMove::State LinearMove::advance(const State& s, double duration, double jerk) noexcept {
  const double d = duration;
  State out;
  out.t = s.t + d;
  out.s = s.s + s.v * d + 0.5 * s.a * d * d + jerk * d * d * d / 6.0;
  out.v = s.v + s.a * d + 0.5 * jerk * d * d;
  out.a = s.a + jerk * d;
  return out;
}

void LinearMove::push(double duration, double jerk) noexcept {
  if (!(duration > 0.0) || num_phases_ >= kMaxPhases) return;
  phases_[num_phases_++] = Phase{cursor_.t, cursor_.s, cursor_.v, cursor_.a, jerk};
  cursor_ = advance(cursor_, duration, jerk);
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

LinearMove::Brake LinearMove::brake_from(const State& st, double decel, double jerk) noexcept {
  Brake b;
  int n = 0;
  const auto add = [&b, &n](double a0, double duration, double j) noexcept {
    if (duration > 0.0) b.segments[n++] = Segment{a0, duration, j};
  };
  const bool unlimited_jerk = std::isinf(jerk);
  State from = st;
  // A positive acceleration first goes to zero (the speed still rises meanwhile).
  if (from.a > 0.0) {
    if (!unlimited_jerk) {
      add(from.a, from.a / jerk, -jerk);
      from = advance(from, from.a / jerk, -jerk);
    }
    from.a = 0.0;
  }
  const double v = std::max(0.0, from.v);
  const double a_mag = -from.a;  // current deceleration, ≥ 0
  if (unlimited_jerk) {
    add(-decel, v / decel, 0.0);  // the deceleration steps to the limit
  } else if (std::sqrt(2.0 * jerk) * std::sqrt(v) < a_mag) {
    b.feasible = false;  // v < a²/(2j): the jerk cannot release a before the speed is zero
  } else if (a_mag >= decel) {
    // Lower the deceleration to the limit, hold it, release it: the speed lost in the two
    // jerk phases is (a² − d²)/(2j) + d²/(2j) = a²/(2j).
    add(from.a, (a_mag - decel) / jerk, jerk);
    add(-decel, std::max(0.0, v / decel - a_mag * a_mag / (2.0 * jerk * decel)), 0.0);
    add(-decel, decel / jerk, jerk);
  } else {
    // Raise the deceleration to the peak A, hold, release: (A² − a²)/(2j) + A²/(2j) = v gives
    // A = sqrt(j·v + a²/2) when that is below the limit (no hold), else A = d.
    const double peak = std::hypot(std::sqrt(jerk) * std::sqrt(v), a_mag * std::sqrt(0.5));
    if (peak >= decel) {
      add(from.a, (decel - a_mag) / jerk, -jerk);
      const double lost = (2.0 * decel * decel - a_mag * a_mag) / (2.0 * jerk);
      add(-decel, std::max(0.0, (v - lost) / decel), 0.0);
      add(-decel, decel / jerk, jerk);
    } else {
      add(from.a, (peak - a_mag) / jerk, -jerk);
      add(-peak, peak / jerk, jerk);
    }
  }
  b.count = n;
  return b;
}

void LinearMove::stop(double t_s) noexcept { stop(t_s, accel_, jerk_); }

void LinearMove::stop(double t_s, double max_decel_m_s2, double max_jerk_m_s3) noexcept {
  if (num_phases_ == 0 || !(t_s < t_end_)) return;
  const double decel =
      std::isfinite(max_decel_m_s2) && max_decel_m_s2 > 0.0 ? max_decel_m_s2 : accel_;
  const double jerk =
      !std::isnan(max_jerk_m_s3) && max_jerk_m_s3 > 0.0 ? max_jerk_m_s3 : jerk_;
  const double t = std::max(0.0, t_s);
  const int k = phase_index(t);
  const bool decelerating = k >= decel_from_;
  const State now = state_at(t);
  const Brake brake = brake_from(now, decel, jerk);
  if (!brake.feasible) return;
  // Keep the phases up to the current one (it is overridden from t on).
  const int kept = now.t > 0.0 ? k + 1 : 0;
  if (kept + brake.count > kMaxPhases) return;
  State end = now;
  for (int i = 0; i < brake.count; ++i) {
    end.a = brake.segments[i].a0;
    end = advance(end, brake.segments[i].duration, brake.segments[i].j);
  }
  // Never beyond the current end (the goal); a deceleration already under way is replaced
  // only by one that ends earlier (the margin keeps equal stops from swapping on rounding).
  constexpr double kDistanceTol = 1e-12;  // [m]
  if (end.s > s_end_ + kDistanceTol) return;
  if (decelerating && !(end.t < t_end_ - 1e-9 * (t_end_ - t))) return;
  num_phases_ = kept;
  decel_from_ = kept;
  cursor_ = now;
  for (int i = 0; i < brake.count; ++i) {
    cursor_.a = brake.segments[i].a0;  // exact, not the rounded integral
    push(brake.segments[i].duration, brake.segments[i].j);
  }
  cursor_.a = 0.0;
  t_end_ = cursor_.t;
  s_end_ = std::max(0.0, cursor_.s);
  if (num_phases_ == 0) {  // stopped at rest at the start
    t_end_ = 0.0;
    s_end_ = 0.0;
  }
}

}  // namespace tau::motion
