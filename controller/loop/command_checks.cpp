#include "tau/loop/command_checks.hpp"

#include <cmath>

#include "tau/kin/nominal.hpp"

namespace tau::loop {
namespace {

Vec3 to_vec(const std::array<double, 3>& a) noexcept {
  return Vec3(a[0], a[1], a[2]);
}

const char* check_tcp_path(const ControllerConfig& config, const Arm& arm, const Move& move,
                           const Vec3& from) noexcept {
  const kin::Geometry& g = arm.geometry();
  const int n = config.path_check_points;
  Vec3 theta;
  if (!g.workspace.contains(move.goal)) return "target outside the workspace";
  if (!arm.joints_for(move.goal, theta)) return "target unreachable or outside the joint limits";
  for (int i = 1; i < n; ++i) {
    const Vec3 p = from + (move.goal - from) * (static_cast<double>(i) / n);
    if (!g.workspace.contains(p)) return "straight path leaves the workspace";
    if (!arm.joints_for(p, theta)) return "straight path leaves the reachable joint range";
  }
  return nullptr;
}

// Every sample's TCP inside the workspace, and on the solution branch the TCP moves use (so a
// MOVE_TO after it starts where this one ended).
const char* check_joint_path(const ControllerConfig& config, const Arm& arm, const Move& move,
                             const Vec3& from) noexcept {
  const kin::Geometry& g = arm.geometry();
  const int n = config.path_check_points;
  if (!g.within_limits(move.goal)) return "joint target outside the joint limits";
  Vec3 theta;
  for (int i = 1; i <= n; ++i) {
    const Vec3 q = from + (move.goal - from) * (static_cast<double>(i) / n);
    const Vec3 tcp = arm.tcp_of(q);
    if (!tcp.allFinite() || !g.workspace.contains(tcp)) {
      return "joint path takes the TCP outside the workspace";
    }
    if (!arm.joints_for(tcp, theta) || (theta - q).cwiseAbs().maxCoeff() > 1e-6) {
      return "joint path leaves the solution branch of the TCP moves";
    }
  }
  return nullptr;
}

}  // namespace

const char* check_limits(const ControllerConfig& c, const Command& cmd, Move& move) noexcept {
  const bool joint = cmd.kind == CommandKind::kMoveJoints;
  const double speed = cmd.max_speed == 0.0
                           ? (joint ? c.joint_speed_rad_s : c.default_limits.max_speed_m_s)
                           : cmd.max_speed;
  const double accel = cmd.max_accel == 0.0
                           ? (joint ? c.joint_accel_rad_s2 : c.default_limits.max_accel_m_s2)
                           : cmd.max_accel;
  if (!std::isfinite(speed) || !std::isfinite(accel) || speed <= 0.0 || accel <= 0.0) {
    return "speed and acceleration must be finite and positive (0 = default)";
  }
  if (speed < c.min_speed_m_s || accel < c.min_accel_m_s2) {
    return "speed or acceleration below the configured minimum";
  }
  const double max_speed = joint ? c.max_joint_speed_rad_s : c.max_limits.max_speed_m_s;
  const double max_accel = joint ? c.joint_max_accel_rad_s2 : c.max_limits.max_accel_m_s2;
  if (speed > max_speed || accel > max_accel) {
    return "speed or acceleration above the configured maximum";
  }
  move.client_id = cmd.client_id;
  move.seq = cmd.seq;
  move.joint_space = joint;
  move.goal = to_vec(cmd.target);
  // Joint moves: the jerk scales with the acceleration as the TCP's does.
  move.limits =
      motion::PathLimits{speed, accel,
                         joint ? c.default_limits.max_jerk_m_s3 *
                                     (c.joint_accel_rad_s2 / c.default_limits.max_accel_m_s2)
                               : c.default_limits.max_jerk_m_s3};
  return nullptr;
}

const char* check_path(const ControllerConfig& config, const Arm& arm, const Move& move,
                       const Vec3& from) noexcept {
  if (!move.goal.allFinite()) return "target is not a finite position";
  motion::LinearMove probe;
  if (probe.plan(from, move.goal, move.limits) != motion::PlanStatus::kOk) {
    return "move could not be planned";
  }
  if (probe.duration_s() > config.max_move_duration_s) {
    return "move would take longer than the configured maximum duration";
  }
  return move.joint_space ? check_joint_path(config, arm, move, from)
                          : check_tcp_path(config, arm, move, from);
}

const char* check_jog(const ControllerConfig& c, const Command& cmd) noexcept {
  const Vec3 v = to_vec(cmd.target);
  if (!v.allFinite() || !std::isfinite(cmd.timeout_s)) {
    return "jog velocity and timeout must be finite";
  }
  if (v.norm() > c.jog_max_speed_m_s) return "jog speed above the configured maximum";
  if (!(cmd.timeout_s > 0.0) || cmd.timeout_s > c.jog_max_timeout_s) {
    return "jog timeout must be positive and at most the configured maximum";
  }
  return nullptr;
}

const char* check_override(const Command& cmd) noexcept {
  if (!std::isfinite(cmd.fraction) || cmd.fraction < 0.0 || cmd.fraction > 1.0) {
    return "speed override must be 0..1";
  }
  return nullptr;
}

const char* check_actual_pose(const ControllerConfig& config, const Arm& arm,
                              const Vec3& actual) noexcept {
  const kin::JointLimits& lim = arm.geometry().limits;
  const double tol = config.following_window_rad;
  for (int i = 0; i < 3; ++i) {
    if (!(actual[i] >= lim.theta_min_rad - tol && actual[i] <= lim.theta_max_rad + tol)) {
      return "actual joints outside the joint limits: check [drives] zero_offset_counts";
    }
  }
  for (int i = 1; i < 3; ++i) {
    const double rel = kin::wrap_angle(actual[i] - actual[0]);
    if (!(rel >= lim.relative_min_rad - 2 * tol && rel <= lim.relative_max_rad + 2 * tol)) {
      return "actual joints outside the joint limits: check [drives] zero_offset_counts";
    }
  }
  const Vec3 tcp = arm.tcp_of(actual);
  if (!tcp.allFinite()) return "actual joints have no forward solution";
  kin::Workspace ws = arm.geometry().workspace;
  const double margin_m = tol * ws.radius_max_m;
  ws.radius_min_m -= margin_m;
  ws.radius_max_m += margin_m;
  ws.z_min_m -= margin_m;
  ws.z_max_m += margin_m;
  ws.azimuth_min_rad -= margin_m / ws.radius_min_m;
  ws.azimuth_max_rad += margin_m / ws.radius_min_m;
  if (!ws.contains(tcp)) {
    return "actual TCP outside the workspace: check [drives] zero_offset_counts";
  }
  return nullptr;
}

}  // namespace tau::loop
