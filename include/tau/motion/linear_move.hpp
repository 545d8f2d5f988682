#pragma once
// Straight-line TCP moves with a trapezoidal speed profile (triangular when short), sampled by
// the control loop each cycle, and a controlled stop on the path at any time. Planning and
// sampling are closed form: noexcept, no allocation, constant time.
#include <Eigen/Core>

namespace tau::motion {

using Vec3 = Eigen::Matrix<double, 3, 1>;

/// Path limits of a move [m/s, m/s^2]; both must be finite and > 0.
struct PathLimits {
  double max_speed_m_s = 0.25;
  double max_accel_m_s2 = 1.0;
};

enum class PlanStatus { kOk, kInvalidLimits, kNonFinite };

/// s(t) along the line from `start` to `goal`; at most three phases (accelerate, cruise,
/// decelerate), or after stop(): the profile up to the stop time, then a deceleration to rest.
class LinearMove {
 public:
  /// Plans a move at rest at both ends. A zero-length move is valid (duration 0).
  PlanStatus plan(const Vec3& start_m, const Vec3& goal_m, const PathLimits& limits) noexcept;

  /// TCP position at time t_s since the start of the move [m, world]; clamped to [0, duration].
  [[nodiscard]] Vec3 position(double t_s) const noexcept;
  /// Path speed at time t_s [m/s].
  [[nodiscard]] double speed(double t_s) const noexcept;
  /// Time at which the TCP comes to rest [s].
  [[nodiscard]] double duration_s() const noexcept { return t_end_; }
  /// Distance travelled along the line at time t_s [m].
  [[nodiscard]] double distance(double t_s) const noexcept;
  /// Where the move ends (the goal, or the stop point after stop()) [m, world].
  [[nodiscard]] Vec3 end_position() const noexcept { return position(t_end_); }
  [[nodiscard]] const Vec3& start() const noexcept { return start_; }
  [[nodiscard]] const Vec3& goal() const noexcept { return goal_; }

  /// Controlled stop: from time t_s on, decelerate at the planned acceleration until at rest.
  /// No effect once already decelerating harder or at rest.
  void stop(double t_s) noexcept;

 private:
  struct Phase {
    double t0 = 0.0;  // phase start [s]
    double s0 = 0.0;  // distance at t0 [m]
    double v0 = 0.0;  // speed at t0 [m/s]
    double a = 0.0;   // constant acceleration [m/s^2]
  };
  [[nodiscard]] const Phase& phase_at(double t) const noexcept;

  Vec3 start_ = Vec3::Zero();
  Vec3 goal_ = Vec3::Zero();
  Vec3 direction_ = Vec3::Zero();  // unit vector, zero for a zero-length move
  double accel_ = 0.0;
  Phase phases_[3]{};
  int num_phases_ = 0;
  double t_end_ = 0.0;
  double s_end_ = 0.0;
};

}  // namespace tau::motion
