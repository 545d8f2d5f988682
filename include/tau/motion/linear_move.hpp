#pragma once
// Straight-line TCP moves with a jerk-limited ("S-curve") speed profile, sampled by the control
// loop each cycle, and a controlled, jerk-limited stop on the path at any time. Planning and
// sampling are closed form: noexcept, no allocation, constant time.
//
// The profile has up to seven phases of constant jerk: +j, 0, −j (accelerate to the peak
// speed), 0 (cruise), −j, 0, +j (decelerate to rest). Short moves lower the peak speed, and
// very short ones also the peak acceleration. With an infinite jerk limit the profile is the
// classic trapezoid (acceleration steps).
//
// A stop uses either the planned limits or given ones (the controller's stop limits): a move
// planned with absurdly low limits must still stop promptly.
#include <Eigen/Core>

#include <limits>

#include "tau/kin/types.hpp"

namespace tau::motion {

using kin::Vec3;

/// Path limits of a move [m/s, m/s², m/s³]: finite and > 0, except the jerk, which may be
/// +infinity (no jerk limit: a trapezoidal profile).
struct PathLimits {
  double max_speed_m_s = 0.25;
  double max_accel_m_s2 = 1.0;
  double max_jerk_m_s3 = std::numeric_limits<double>::infinity();
};

enum class PlanStatus { kOk, kInvalidLimits, kNonFinite };

/// s(t) along the line from `start` to `goal`, at rest at both ends; after stop(): the profile
/// up to the stop time, then a jerk-limited deceleration to rest.
class LinearMove {
 public:
  /// Plans a move at rest at both ends. A zero-length move is valid (duration 0).
  PlanStatus plan(const Vec3& start_m, const Vec3& goal_m, const PathLimits& limits) noexcept;

  /// TCP position at time t_s since the start of the move [m, world]; clamped to [0, duration].
  [[nodiscard]] Vec3 position(double t_s) const noexcept;
  /// Path speed at time t_s [m/s].
  [[nodiscard]] double speed(double t_s) const noexcept;
  /// Path acceleration at time t_s [m/s²] (0 before the start and after the end).
  [[nodiscard]] double acceleration(double t_s) const noexcept;
  /// Time at which the TCP comes to rest [s].
  [[nodiscard]] double duration_s() const noexcept { return t_end_; }
  /// Distance travelled along the line at time t_s [m].
  [[nodiscard]] double distance(double t_s) const noexcept;
  /// Where the move ends (the goal, or the stop point after stop()) [m, world].
  [[nodiscard]] Vec3 end_position() const noexcept { return position(t_end_); }
  [[nodiscard]] const Vec3& start() const noexcept { return start_; }
  [[nodiscard]] const Vec3& goal() const noexcept { return goal_; }

  /// Controlled stop within the planned limits: stop(t_s, planned acceleration, planned jerk).
  /// No effect during the planned deceleration to rest, after an earlier stop made with the
  /// planned limits, or at rest.
  void stop(double t_s) noexcept;

  /// Controlled stop within the given limits [s, m/s², m/s³] (the controller's stop limits,
  /// not the move's: a move planned with an acceleration of 1e-300 still stops within about
  /// v/max_decel + max_decel/max_jerk seconds). From t_s on: a positive acceleration is brought
  /// to zero at −max_jerk (the speed still rises meanwhile by a²/(2·max_jerk)), then the speed
  /// falls to rest with a deceleration of at most max_decel, changed at most at max_jerk
  /// (with max_jerk = +infinity the deceleration steps to max_decel at once).
  ///
  /// An invalid limit (max_decel not finite or ≤ 0; max_jerk NaN or ≤ 0) is replaced by the
  /// planned one, each on its own. Before t_s the profile is unchanged; at t_s position, speed
  /// and acceleration are continuous. The rest of the profile is replaced by the stop unless:
  ///  - the stop would come to rest beyond where the profile now ends (the goal, by more than
  ///    1e-12 m): a stop with a lower deceleration than planned, late in the move. The move
  ///    then goes on to its goal, which is nearer, with its planned deceleration;
  ///  - the profile is already decelerating to rest (the planned end or an earlier stop) and the
  ///    stop would not come to rest earlier (by more than 1e-9 of the remaining time): the
  ///    usual case, e.g. repeated stops with the same limits. A planned deceleration slower
  ///    than the given limits allow is replaced: from the current deceleration a, the stop
  ///    raises it to max_decel at max_jerk (or, when a is already above max_decel — planned
  ///    with a higher acceleration — lowers it to max_decel at max_jerk), holds it, and brings
  ///    it to zero at max_jerk as the speed reaches zero. When max_jerk cannot bring a to zero
  ///    before the speed reaches zero (v < a²/(2·max_jerk)), the profile is kept;
  ///  - the profile would need more than kMaxPhases phases: only after at least two
  ///    replacements of a deceleration by faster ones (stops with ever higher limits); the
  ///    deceleration under way is kept.
  /// No effect at rest or once t_s ≥ duration_s().
  void stop(double t_s, double max_decel_m_s2, double max_jerk_m_s3) noexcept;

  /// Phases of constant jerk a profile can hold: 7 planned; a stop before the deceleration
  /// keeps at most 4 and adds at most 4; each replacement of a deceleration keeps the phases up
  /// to t and adds at most 4.
  static constexpr int kMaxPhases = 16;

 private:
  struct Phase {
    double t0 = 0.0;  // phase start [s]
    double s0 = 0.0;  // distance at t0 [m]
    double v0 = 0.0;  // speed at t0 [m/s]
    double a0 = 0.0;  // acceleration at t0 [m/s²]
    double j = 0.0;   // constant jerk [m/s³]
  };
  struct State {
    double t = 0.0;
    double s = 0.0;
    double v = 0.0;
    double a = 0.0;
  };
  // A piece of a deceleration to rest: the acceleration is set to a0 (exact, or a step when
  // the jerk is unlimited), then the jerk j acts for the duration.
  struct Segment {
    double a0 = 0.0;
    double duration = 0.0;
    double j = 0.0;
  };
  // A deceleration to rest from a given speed and acceleration, at most 4 segments.
  struct Brake {
    Segment segments[4]{};
    int count = 0;  // segments of positive duration
    bool feasible = true;
  };
  [[nodiscard]] static State advance(const State& s, double duration, double jerk) noexcept;
  [[nodiscard]] static Brake brake_from(const State& s, double decel, double jerk) noexcept;
  [[nodiscard]] int phase_index(double t) const noexcept;
  [[nodiscard]] State state_at(double t) const noexcept;
  // Appends a phase of constant jerk from the cursor and advances the cursor.
  void push(double duration, double jerk) noexcept;
  // Appends a change of speed by sign·dv that starts and ends at zero acceleration.
  void ramp(double dv, double sign) noexcept;

  Vec3 start_ = Vec3::Zero();
  Vec3 goal_ = Vec3::Zero();
  Vec3 direction_ = Vec3::Zero();  // unit vector, zero for a zero-length move
  double accel_ = 0.0;
  double jerk_ = 0.0;
  Phase phases_[kMaxPhases]{};
  int num_phases_ = 0;
  int decel_from_ = 0;  // phases from this index on bring the TCP to rest
  State cursor_{};      // end of the last phase while building
  double t_end_ = 0.0;
  double s_end_ = 0.0;
};

}  // namespace tau::motion
