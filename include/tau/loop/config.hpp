#pragma once
// The loop's configuration ([motion], [loop] and [supervision] of the controller's TOML) and its
// checks. validate() throws; nothing here runs in the cycle.
#include "tau/loop/stops.hpp"
#include "tau/motion/linear_move.hpp"

namespace tau::loop {

struct ControllerConfig {
  double period_s = 0.001;                ///< cycle period [s] (250 Hz .. 1 kHz: 0.004 .. 0.001)
  /// Speed and acceleration when a MOVE_TO gives 0; its jerk is the limit of every move.
  motion::PathLimits default_limits{0.25, 1.0, 20.0};
  /// A MOVE_TO asking for more speed or acceleration is rejected (the jerk is not used).
  motion::PathLimits max_limits{1.0, 5.0};
  /// ... and so is one asking for less (a crawl that never ends is not a move).
  double min_speed_m_s = 0.001;
  double min_accel_m_s2 = 0.01;
  /// A move (TCP or joint) whose planned duration is longer is rejected [s].
  double max_move_duration_s = 120.0;
  /// Every stop (STOP, DISABLE, cancel, link loss, end of a jog or stream) decelerates with
  /// these, whatever the move asked for [m/s², m/s³].
  double stop_decel_m_s2 = 2.0;
  double stop_jerk_m_s3 = 40.0;
  /// Joint-space moves: defaults when MOVE_JOINTS gives 0, and the maxima [rad/s, rad/s²].
  double joint_speed_rad_s = 1.0;
  double joint_accel_rad_s2 = 4.0;
  double joint_max_accel_rad_s2 = 20.0;
  double max_joint_speed_rad_s = 4.0;     ///< a setpoint step faster than this → FAULT
  /// Jog: the largest TCP speed and acceleration, and the longest timeout a JOG may ask for.
  double jog_max_speed_m_s = 0.25;
  double jog_accel_m_s2 = 1.0;
  double jog_max_timeout_s = 1.0;
  /// Streaming: fixed delay between a point's arrival and its playback (a late point within it
  /// is still played), and the limits each streamed point is checked against.
  double stream_delay_s = 0.02;
  double stream_max_accel_m_s2 = 20.0;
  double stream_start_tolerance_m = 1e-4;   ///< the first point's distance from the TCP [m]
  /// The highest rate a cell streams at [points/s]: the ring is sized for it.
  double stream_max_rate_hz = 250.0;
  /// Points the stream's ring holds; 0 = stream_buffer_needed() (the delay's worth at the
  /// highest rate with kStreamBufferMargin). A value below that is refused.
  int stream_buffer_points = 0;
  /// When a cycle comes late, paths, jogs, stops and streams advance by the cycle's measured
  /// time, but at most by (1 + this) periods in one cycle: one missed cycle is made up, a
  /// longer stall delays the motion by the rest instead of jumping (README "Time base").
  double max_catch_up_periods = 1.0;
  double override_rate_per_s = 2.0;         ///< how fast the speed override changes [1/s]
  double fault_reset_timeout_s = 1.0;       ///< a FAULT_RESET that has not cleared by then fails
  double enable_timeout_s = 3.0;            ///< ENABLING → FAULT after this long
  double following_window_rad = 0.02;       ///< |command − actual| per joint → FAULT beyond this
  int feedback_loss_cycles = 5;             ///< consecutive cycles without valid feedback → FAULT
  int snapshot_every = 10;                  ///< push a snapshot every N cycles
  int path_check_points = 64;               ///< samples of a move's path checked for reachability
  /// Late cycles (more than 1.5 periods after the one before) among the last 64 that stop the
  /// robot with [stops] overrun_burst's category; 0 = not supervised.
  int overrun_burst = 32;
  StopCategories stops{};  ///< the category of each cause ([stops])
};

/// The stream ring's margin over the delay's worth of points at the highest rate: half as many
/// again, for a cell (or a guest) late by half the delay.
inline constexpr double kStreamBufferMargin = 1.5;
/// Points the stream ring needs: ceil(margin × delay × highest rate) + 2 (the pair around the
/// playback time).
[[nodiscard]] int stream_buffer_needed(const ControllerConfig& config) noexcept;
/// The ring's size in effect: stream_buffer_points, or stream_buffer_needed() when that is 0.
[[nodiscard]] int stream_buffer_points(const ControllerConfig& config) noexcept;

/// Throws std::invalid_argument naming what is out of range (the constructor calls it).
void validate(const ControllerConfig& config);

}  // namespace tau::loop
