#pragma once
// The checks a command passes before it moves the robot: pure functions of the configuration,
// the kinematics and the command. Each returns nullptr when the command is fine, or the static
// text of the reply that refuses it. Real-time: noexcept, no allocation.
#include "tau/loop/arm.hpp"
#include "tau/loop/config.hpp"
#include "tau/loop/messages.hpp"
#include "tau/loop/move_queue.hpp"

namespace tau::loop {

/// MOVE_TO / MOVE_JOINTS speed and acceleration (0 = the configured default) against the
/// configured minima and maxima; fills `move` (client, seq, goal, limits) when they pass.
[[nodiscard]] const char* check_limits(const ControllerConfig& config, const Command& cmd,
                                       Move& move) noexcept;
/// The move from `from` (TCP [m] or joints [rad], in the move's space): planned, not too long,
/// the goal and `path_check_points` samples of the straight path inside the workspace and
/// reachable (joint moves: on the solution branch the TCP moves use).
[[nodiscard]] const char* check_path(const ControllerConfig& config, const Arm& arm,
                                     const Move& move, const Vec3& from) noexcept;
/// JOG velocity and timeout against the configured jog maxima.
[[nodiscard]] const char* check_jog(const ControllerConfig& config, const Command& cmd) noexcept;
/// SET_OVERRIDE fraction: 0..1.
[[nodiscard]] const char* check_override(const Command& cmd) noexcept;
/// The drives' actual joints [rad] at ENABLE: within the joint limits and with their TCP in the
/// workspace, both widened by what the loop tolerates between command and actual
/// (following_window_rad; the TCP's margin that angle at the workspace's largest radius), so a
/// robot left anywhere a motion may end passes and a wrong [drives] zero_offset_counts does not.
[[nodiscard]] const char* check_actual_pose(const ControllerConfig& config, const Arm& arm,
                                            const Vec3& actual) noexcept;

}  // namespace tau::loop
