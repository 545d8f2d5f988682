#include "tau/loop/controller.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"

namespace tau::loop {
namespace {

Vec3 to_vec(const std::array<double, 3>& a) noexcept { return Vec3(a[0], a[1], a[2]); }
std::array<double, 3> to_array(const Vec3& v) noexcept { return {v.x(), v.y(), v.z()}; }

bool limits_ok(const motion::PathLimits& l) noexcept {
  return std::isfinite(l.max_speed_m_s) && std::isfinite(l.max_accel_m_s2) &&
         l.max_speed_m_s > 0.0 && l.max_accel_m_s2 > 0.0 && l.max_jerk_m_s3 > 0.0;
}

}  // namespace

const char* to_string(Mode mode) noexcept {
  switch (mode) {
    case Mode::kDisabled: return "disabled";
    case Mode::kEnabling: return "enabling";
    case Mode::kHolding: return "holding";
    case Mode::kMoving: return "moving";
    case Mode::kStopping: return "stopping";
    case Mode::kFault: return "fault";
  }
  return "unknown";
}

void validate(const ControllerConfig& config) {
  if (!(config.period_s >= 0.00025 && config.period_s <= 0.02)) {
    throw std::invalid_argument("cycle period must be 0.25 ms .. 20 ms, not " +
                                std::to_string(config.period_s) + " s");
  }
  if (!limits_ok(config.default_limits) || !limits_ok(config.max_limits) ||
      config.default_limits.max_speed_m_s > config.max_limits.max_speed_m_s ||
      config.default_limits.max_accel_m_s2 > config.max_limits.max_accel_m_s2) {
    throw std::invalid_argument(
        "path limits must be positive and the defaults within the maxima");
  }
  if (!(config.enable_timeout_s > 0.0) || !(config.following_window_rad > 0.0) ||
      !(config.max_joint_speed_rad_s > 0.0) || config.feedback_loss_cycles < 1 ||
      config.snapshot_every < 1 || config.path_check_points < 2) {
    throw std::invalid_argument(
        "enable timeout, following window, joint speed, feedback-loss cycles, snapshot rate and "
        "path check points must all be positive");
  }
}

Controller::Controller(const kin::Geometry& geometry, const comp::Table* table,
                       const ControllerConfig& config)
    : geometry_(geometry), table_(table), config_(config) {
  validate(config);
  if (table != nullptr && table->geometry_hash() != kin::geometry_hash(geometry)) {
    throw std::invalid_argument(
        "the compensation table was built for another geometry: rebuild it with "
        "`tau-calib table` for this geometry");
  }
}

bool Controller::joints_for(const Vec3& tcp, Vec3& theta) const noexcept {
  if (table_ != nullptr) {
    return comp::compensated_ik(*table_, geometry_, tcp, theta) == comp::CompStatus::kOk;
  }
  const kin::IkResult ik = kin::nominal_ik(geometry_, tcp);
  if (ik.status != kin::Status::kOk) return false;
  theta = ik.theta_rad;
  return true;
}

Vec3 Controller::tcp_of(const Vec3& theta) const noexcept {
  if (table_ != nullptr) {
    const kin::FullFkResult fk = kin::full_fk(geometry_, theta);
    if (fk.status == kin::Status::kOk) return fk.tcp_m;
  } else {
    const kin::FkResult fk = kin::nominal_fk(geometry_, theta);
    if (fk.status == kin::Status::kOk) return fk.tcp_m;
  }
  return Vec3::Constant(std::nan(""));
}

void Controller::reply(std::uint64_t seq, bool accepted, const char* reason) noexcept {
  (void)replies_.try_push(Reply{seq, accepted, accepted ? "" : reason});  // a refusal is counted
}

void Controller::enter_fault(std::uint32_t code, const char* text) noexcept {
  if (mode_ == Mode::kFault) return;
  mode_ = Mode::kFault;
  fault_code_ = code;
  fault_text_ = text;
  fault_reset_pending_ = false;
  disable_after_stop_ = false;
}

void Controller::enter_holding(const Vec3& theta, const Vec3& tcp) noexcept {
  mode_ = Mode::kHolding;
  theta_cmd_ = theta;
  tcp_cmd_ = tcp;
  have_command_ = true;
}

const char* Controller::check_move(const Vec3& goal, const motion::PathLimits& limits) const noexcept {
  if (!goal.allFinite()) return "target is not a finite position";
  if (!limits_ok(limits)) return "speed and acceleration must be finite and positive";
  if (limits.max_speed_m_s > config_.max_limits.max_speed_m_s ||
      limits.max_accel_m_s2 > config_.max_limits.max_accel_m_s2) {
    return "speed or acceleration above the configured maximum";
  }
  if (!geometry_.workspace.contains(goal)) return "target outside the workspace";
  Vec3 theta;
  if (!joints_for(goal, theta)) return "target unreachable or outside the joint limits";
  const int n = config_.path_check_points;
  for (int i = 1; i < n; ++i) {
    const Vec3 p = tcp_cmd_ + (goal - tcp_cmd_) * (static_cast<double>(i) / n);
    if (!geometry_.workspace.contains(p)) return "straight path leaves the workspace";
    if (!joints_for(p, theta)) return "straight path leaves the reachable joint range";
  }
  return nullptr;
}

void Controller::handle(const Command& cmd, const DriveFeedback& fb) noexcept {
  (void)fb;
  last_seq_ = cmd.seq;
  const double t = move_time_s();
  switch (cmd.kind) {
    case CommandKind::kEnable:
      if (mode_ == Mode::kFault) return reply(cmd.seq, false, "fault latched: send FAULT_RESET first");
      if (mode_ == Mode::kDisabled) {
        mode_ = Mode::kEnabling;
        mode_since_ns_ = now_ns_;
      }
      return reply(cmd.seq, true, "");
    case CommandKind::kDisable:
      if (mode_ == Mode::kMoving || mode_ == Mode::kStopping) {
        move_.stop(t);
        mode_ = Mode::kStopping;
        disable_after_stop_ = true;
      } else if (mode_ == Mode::kHolding || mode_ == Mode::kEnabling) {
        mode_ = Mode::kDisabled;
      }
      return reply(cmd.seq, true, "");
    case CommandKind::kMoveTo: {
      switch (mode_) {
        case Mode::kDisabled:
        case Mode::kEnabling: return reply(cmd.seq, false, "robot is not enabled: send ENABLE and wait for holding");
        case Mode::kMoving:
        case Mode::kStopping: return reply(cmd.seq, false, "robot is moving: wait for holding or send STOP");
        case Mode::kFault: return reply(cmd.seq, false, "fault latched: send FAULT_RESET first");
        case Mode::kHolding: break;
      }
      motion::PathLimits limits{
          cmd.max_speed_m_s == 0.0 ? config_.default_limits.max_speed_m_s : cmd.max_speed_m_s,
          cmd.max_accel_m_s2 == 0.0 ? config_.default_limits.max_accel_m_s2 : cmd.max_accel_m_s2,
          config_.default_limits.max_jerk_m_s3};
      const Vec3 goal = to_vec(cmd.target_m);
      if (const char* why = check_move(goal, limits)) return reply(cmd.seq, false, why);
      if (move_.plan(tcp_cmd_, goal, limits) != motion::PlanStatus::kOk) {
        return reply(cmd.seq, false, "move could not be planned");
      }
      mode_ = Mode::kMoving;
      move_start_cycle_ = cycle_;
      return reply(cmd.seq, true, "");
    }
    case CommandKind::kStop:
      if (mode_ == Mode::kMoving) {
        move_.stop(t);
        mode_ = Mode::kStopping;
      }
      return reply(cmd.seq, true, "");
    case CommandKind::kFaultReset:
      if (mode_ == Mode::kFault) fault_reset_pending_ = true;
      return reply(cmd.seq, true, "");
  }
  reply(cmd.seq, false, "unknown command");
}

double Controller::move_time_s() const noexcept {
  // Path time advances one period per cycle, not with the wall clock: after an overrun the
  // path is late, never a jump of the setpoints.
  return static_cast<double>(cycle_ - move_start_cycle_) * config_.period_s;
}

void Controller::step(std::int64_t now_ns, DriveBus& bus) noexcept {
  now_ns_ = now_ns;
  ++cycle_;
  DriveFeedback fb{};
  bus.read_feedback(now_ns, fb);
  const Vec3 actual = to_vec(fb.theta_rad);
  const bool active = mode_ == Mode::kHolding || mode_ == Mode::kMoving || mode_ == Mode::kStopping;

  // Supervision first: a fault outranks any command of this cycle.
  invalid_feedback_cycles_ = fb.valid ? 0 : invalid_feedback_cycles_ + 1;
  if (fb.fault) {
    enter_fault(fb.fault_code != 0 ? fb.fault_code : kFaultDriveDisabled,
                fb.fault_text[0] != '\0' ? fb.fault_text : "drive fault");
  } else if ((active || mode_ == Mode::kEnabling) &&
             invalid_feedback_cycles_ >= config_.feedback_loss_cycles) {
    enter_fault(kFaultFeedbackLost, "drive feedback lost");
  } else if (active && fb.valid && !fb.enabled) {
    enter_fault(kFaultDriveDisabled, "a drive left Operation enabled");
  } else if (active && fb.valid &&
             (theta_cmd_ - actual).cwiseAbs().maxCoeff() > config_.following_window_rad) {
    enter_fault(kFaultFollowingError, "following error: actual joints too far from the setpoint");
  }

  Command cmd;
  while (commands_.try_pop(cmd)) handle(cmd, fb);

  request_ = DriveRequest{};
  switch (mode_) {
    case Mode::kDisabled:
      if (fb.valid) theta_cmd_ = actual;
      break;
    case Mode::kEnabling:
      request_.enable = true;
      if (fb.valid) theta_cmd_ = actual;  // seed: enabling never makes a jump
      if (fb.valid && fb.enabled) {
        const Vec3 tcp = tcp_of(actual);
        if (tcp.allFinite()) {
          enter_holding(actual, tcp);
        } else {
          enter_fault(kFaultIkFailed, "actual joints have no forward solution");
        }
      } else if (static_cast<double>(now_ns - mode_since_ns_) * 1e-9 > config_.enable_timeout_s) {
        enter_fault(kFaultEnableTimeout, "drives did not reach Operation enabled in time");
      }
      break;
    case Mode::kHolding:
      request_.enable = true;
      break;
    case Mode::kMoving:
    case Mode::kStopping: {
      request_.enable = true;
      const double t = move_time_s();
      const Vec3 tcp = move_.position(t);
      Vec3 theta;
      if (!joints_for(tcp, theta)) {
        enter_fault(kFaultIkFailed, "no joint solution on the path");
        break;
      }
      const double max_step = config_.max_joint_speed_rad_s * config_.period_s * 1.5;
      if ((theta - theta_cmd_).cwiseAbs().maxCoeff() > max_step) {
        enter_fault(kFaultJointStep, "joint setpoint step above the joint speed limit");
        break;
      }
      theta_cmd_ = theta;
      tcp_cmd_ = tcp;
      if (t >= move_.duration_s()) {
        enter_holding(theta_cmd_, tcp_cmd_);
        if (disable_after_stop_) {
          mode_ = Mode::kDisabled;
          disable_after_stop_ = false;
        }
      }
      break;
    }
    case Mode::kFault:
      break;
  }
  if (mode_ == Mode::kFault) {
    request_.enable = false;
    request_.quick_stop = !fb.fault;  // a drive in fault reacts by itself
    if (fb.valid) theta_cmd_ = actual;
    if (fault_reset_pending_) {
      request_.fault_reset = true;
      request_.quick_stop = false;
      if (!fb.fault) {
        mode_ = Mode::kDisabled;
        fault_code_ = 0;
        fault_text_ = "";
        fault_reset_pending_ = false;
      }
    }
  }
  request_.theta_rad = to_array(theta_cmd_);
  bus.write_request(now_ns, request_);

  if (cycle_ % static_cast<std::uint64_t>(config_.snapshot_every) == 0 || cycle_ == 1) {
    snapshot_.cycle = cycle_;
    snapshot_.stamp_ns = now_ns;
    snapshot_.mode = mode_;
    snapshot_.tcp_command_m = to_array(have_command_ ? tcp_cmd_ : tcp_of(theta_cmd_));
    snapshot_.tcp_actual_m = to_array(fb.valid ? tcp_of(actual) : Vec3::Constant(std::nan("")));
    snapshot_.joint_command_rad = to_array(theta_cmd_);
    snapshot_.joint_actual_rad = fb.theta_rad;
    snapshot_.statusword = fb.statusword;
    snapshot_.fault_code = fault_code_;
    snapshot_.fault_text = fault_text_;
    snapshot_.last_command_seq = last_seq_;
    snapshot_.replies_dropped = replies_.rejected();
    snapshots_.try_push(snapshot_);
  }
}

}  // namespace tau::loop
