#pragma once
// Straight-line TCP moves with a jerk-limited ("S-curve") speed profile, sampled by the control
// loop each cycle, and a controlled, jerk-limited stop on the path at any time. Planning and
// sampling are closed form: noexcept, no allocation, constant time.
//
// The profile has up to seven phases of constant jerk: +j, 0, −j (accelerate to the peak
// speed), 0 (cruise), −j, 0, +j (decelerate to rest). Short moves lower the peak speed, and
// very short ones also the peak acceleration. With an infinite jerk limit the profile is the
// classic trapezoid (acceleration steps).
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

  /// Controlled stop: from time t_s on, bring the acceleration down and decelerate to rest
  /// within the planned acceleration and jerk limits. No effect once decelerating to rest
  /// (the planned end, or an earlier stop) or at rest.
  void stop(double t_s) noexcept;

 private:
  static constexpr int kMaxPhases = 8;  // 4 kept (accelerate, cruise) + 4 of a stop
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
