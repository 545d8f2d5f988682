#pragma once
// A running stream: each setpoint from the cell checked on arrival (finite, reachable, the first
// at the TCP, times increasing, within the speed and stream acceleration limits) and buffered in
// the stream interpolator, which plays them back a fixed delay later on the motion clock.
#include "tau/loop/arm.hpp"
#include "tau/loop/config.hpp"
#include "tau/loop/messages.hpp"
#include "tau/motion/stream_interpolator.hpp"

namespace tau::loop {

class StreamFollower {
 public:
  /// A ring of `capacity` points (allocated here, never in the cycle).
  explicit StreamFollower(int capacity) : points_buffer_(capacity) {}

  /// A new stream: nothing buffered, not ending.
  void begin() noexcept;
  /// STREAM_STOP: the stream ends at its last point.
  void request_end() noexcept { ending_ = true; }
  [[nodiscard]] bool ending() const noexcept { return ending_; }
  /// Points accepted since begin().
  [[nodiscard]] int points() const noexcept { return points_; }
  /// Checks `sp` and buffers it; the first point starts the playback at `clock_s` (the motion
  /// clock [s]). nullptr when accepted, else why the stream ends (static text).
  [[nodiscard]] const char* accept(const Setpoint& sp, const ControllerConfig& config,
                                   const Arm& arm, const Vec3& tcp_now, double clock_s) noexcept;
  /// The point to play at `clock_s`.
  motion::StreamInterpolator::SampleStatus sample(double clock_s, Vec3& p) noexcept {
    return points_buffer_.sample(clock_s, p);
  }

 private:
  [[nodiscard]] const char* check(const Setpoint& sp, const Vec3& p, const ControllerConfig& c,
                                  const Arm& arm, const Vec3& tcp_now) noexcept;

  motion::StreamInterpolator points_buffer_;
  Vec3 last_p_ = Vec3::Zero();  ///< the last accepted point and its velocity
  Vec3 last_v_ = Vec3::Zero();
  double last_t_ = 0.0;
  int points_ = 0;
  bool ending_ = false;
};

}  // namespace tau::loop
