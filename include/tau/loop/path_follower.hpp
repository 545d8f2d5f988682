#pragma once
// The running move: its planned straight line (TCP or joint space) and the path time reached.
#include "tau/loop/move_queue.hpp"
#include "tau/motion/linear_move.hpp"

namespace tau::loop {

class PathFollower {
 public:
  /// Plans `move` from `from` (its space); the move was checked (check_path) before.
  void start(const kin::Vec3& from, const Move& move) noexcept {
    (void)path_.plan(from, move.goal, move.limits);
    time_s_ = 0.0;
  }
  /// Advances by `path_dt_s` of path time; returns the setpoint.
  [[nodiscard]] kin::Vec3 advance(double path_dt_s) noexcept {
    time_s_ += path_dt_s;
    return path_.position(time_s_);
  }
  [[nodiscard]] bool finished() const noexcept { return time_s_ >= path_.duration_s(); }
  /// A controlled stop on the path from where it is, with these limits (in path time).
  void stop(double decel, double jerk) noexcept { path_.stop(time_s_, decel, jerk); }

 private:
  motion::LinearMove path_;
  double time_s_ = 0.0;
};

}  // namespace tau::loop
