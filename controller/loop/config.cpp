#include "tau/loop/config.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "tau/motion/stream_interpolator.hpp"

namespace tau::loop {
namespace {

bool limits_ok(const motion::PathLimits& l) noexcept {
  return std::isfinite(l.max_speed_m_s) && std::isfinite(l.max_accel_m_s2) &&
         l.max_speed_m_s > 0.0 && l.max_accel_m_s2 > 0.0 && l.max_jerk_m_s3 > 0.0;
}

}  // namespace

int stream_buffer_needed(const ControllerConfig& c) noexcept {
  const double points = std::ceil(kStreamBufferMargin * c.stream_delay_s * c.stream_max_rate_hz);
  if (!(points >= 0.0)) return 2;
  return points > motion::StreamInterpolator::kMaxCapacity
             ? motion::StreamInterpolator::kMaxCapacity + 1
             : static_cast<int>(points) + 2;
}

int stream_buffer_points(const ControllerConfig& c) noexcept {
  return c.stream_buffer_points != 0 ? c.stream_buffer_points : stream_buffer_needed(c);
}

void validate(const ControllerConfig& c) {
  if (!(c.period_s >= 0.00025 && c.period_s <= 0.02)) {
    throw std::invalid_argument("cycle period must be 0.25 ms .. 20 ms, not " +
                                std::to_string(c.period_s) + " s");
  }
  if (!limits_ok(c.default_limits) || !limits_ok(c.max_limits) ||
      c.default_limits.max_speed_m_s > c.max_limits.max_speed_m_s ||
      c.default_limits.max_accel_m_s2 > c.max_limits.max_accel_m_s2) {
    throw std::invalid_argument(
        "path limits must be positive and the defaults within the maxima");
  }
  if (!(c.min_speed_m_s > 0.0) || !(c.min_accel_m_s2 > 0.0) ||
      c.min_speed_m_s > c.default_limits.max_speed_m_s ||
      c.min_accel_m_s2 > c.default_limits.max_accel_m_s2 || !(c.max_move_duration_s > 0.0)) {
    throw std::invalid_argument(
        "minimum speed and acceleration must be positive and at most the defaults, and the "
        "longest move duration positive");
  }
  if (!(c.stop_decel_m_s2 > 0.0) || !std::isfinite(c.stop_decel_m_s2) || !(c.stop_jerk_m_s3 > 0.0)) {
    throw std::invalid_argument("stop deceleration and jerk must be positive");
  }
  if (!(c.joint_speed_rad_s > 0.0) || !(c.joint_accel_rad_s2 > 0.0) ||
      c.joint_speed_rad_s > c.max_joint_speed_rad_s ||
      c.joint_accel_rad_s2 > c.joint_max_accel_rad_s2 || !std::isfinite(c.joint_max_accel_rad_s2)) {
    throw std::invalid_argument(
        "joint speed and acceleration must be positive and within the joint maxima");
  }
  if (!(c.jog_max_speed_m_s > 0.0) || !(c.jog_accel_m_s2 > 0.0) || !(c.jog_max_timeout_s > 0.0) ||
      !std::isfinite(c.jog_accel_m_s2) || c.jog_max_speed_m_s > c.max_limits.max_speed_m_s) {
    throw std::invalid_argument(
        "jog speed (at most the path maximum), acceleration and timeout must be positive");
  }
  if (!(c.stream_delay_s >= c.period_s) || !(c.stream_delay_s <= 1.0) ||
      !(c.stream_max_accel_m_s2 > 0.0) || !(c.stream_start_tolerance_m >= 0.0)) {
    throw std::invalid_argument(
        "stream delay must be one cycle .. 1 s, its acceleration limit positive, its start "
        "tolerance not negative");
  }
  if (!(c.stream_max_rate_hz >= 1.0 && c.stream_max_rate_hz <= 1000.0)) {
    throw std::invalid_argument("[motion] stream_max_rate_hz must be 1 .. 1000 points a second");
  }
  const int needed = stream_buffer_needed(c);
  if (c.stream_buffer_points < 0 || c.stream_buffer_points > motion::StreamInterpolator::kMaxCapacity ||
      (c.stream_buffer_points != 0 && c.stream_buffer_points < needed) ||
      needed > motion::StreamInterpolator::kMaxCapacity) {
    char b[400];
    std::snprintf(b, sizeof b,
                  "[motion] stream_buffer_points %d cannot hold [motion] stream_delay_s %g s at "
                  "[motion] stream_max_rate_hz %g: it needs %d (%.1f x delay x rate + 2), at most "
                  "%d; 0 sizes it so",
                  c.stream_buffer_points, c.stream_delay_s, c.stream_max_rate_hz, needed,
                  kStreamBufferMargin, motion::StreamInterpolator::kMaxCapacity);
    throw std::invalid_argument(b);
  }
  if (!(c.max_catch_up_periods >= 0.0 && c.max_catch_up_periods <= 100.0)) {
    throw std::invalid_argument("[loop] max_catch_up_periods must be 0 .. 100");
  }
  if (!(c.override_rate_per_s > 0.0) || !(c.fault_reset_timeout_s > 0.0) ||
      !(c.enable_timeout_s > 0.0) || !(c.following_window_rad > 0.0) ||
      !(c.max_joint_speed_rad_s > 0.0) || c.feedback_loss_cycles < 1 || c.snapshot_every < 1 ||
      c.path_check_points < 2) {
    throw std::invalid_argument(
        "override rate, fault reset timeout, enable timeout, following window, joint speed, "
        "feedback-loss cycles, snapshot rate and path check points must all be positive");
  }
  if (c.overrun_burst < 0 || c.overrun_burst > 64) {
    throw std::invalid_argument(
        "[loop] overrun_burst must be 0 .. 64 (late cycles among the last "
        "64; 0 = not supervised)");
  }
  validate(c.stops);
}

}  // namespace tau::loop
