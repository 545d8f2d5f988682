#include "tau/loop/controller.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"

namespace tau::loop {
namespace {

Vec3 to_vec(const std::array<double, 3>& a) noexcept { return Vec3(a[0], a[1], a[2]); }
std::array<double, 3> to_array(const Vec3& v) noexcept { return {v.x(), v.y(), v.z()}; }

constexpr double kPausedFactor = 1e-6;  // an override below this counts as paused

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
    case Mode::kJogging: return "jogging";
    case Mode::kStreaming: return "streaming";
  }
  return "unknown";
}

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
}

Controller::Controller(const kin::Geometry& geometry, const comp::Table* table,
                       const ControllerConfig& config)
    : geometry_(geometry),
      table_(table),
      config_((validate(config), config)),
      stream_(stream_buffer_points(config)) {
  if (table != nullptr && table->geometry_hash() != kin::geometry_hash(geometry)) {
    throw std::invalid_argument(
        "the compensation table was built for another geometry: rebuild it with "
        "`tau-calib table` for this geometry");
  }
  override_ = motion::TimeScale(config.override_rate_per_s);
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

// ---- replies, events, modes -------------------------------------------------------------------

void Controller::reply(const Command& cmd, bool accepted, const char* reason,
                       std::uint32_t fault_code, const char* fault_text) noexcept {
  if (cmd.kind == CommandKind::kLinkLost || cmd.client_id == 0) return;  // our own
  // Room was checked before the command was taken; a refusal is still counted.
  (void)replies_.try_push(
      Reply{cmd.client_id, cmd.seq, accepted, accepted ? "" : reason, fault_code, fault_text});
  if (!accepted) event(EventKind::kRejected, cmd.client_id, cmd.seq, 0, reason);
}

void Controller::event(EventKind kind, std::uint32_t client, std::uint64_t seq, std::uint32_t code,
                       const char* text) noexcept {
  (void)events_.try_push(Event{kind, mode_, now_ns_, client, seq, code, text});  // counted if full
}

void Controller::set_mode(Mode mode) noexcept {
  if (mode == mode_) return;
  mode_ = mode;
  mode_since_ns_ = now_ns_;
  event(EventKind::kMode, owner_, active_.seq, 0, to_string(mode));
}

void Controller::enter_fault(std::uint32_t code, const char* text) noexcept {
  if (mode_ == Mode::kFault) return;
  fault_code_ = code;
  fault_text_ = text;
  if (motion_ != Motion::kNone && active_.seq != 0) {
    event(EventKind::kMoveCancelled, active_.client_id, active_.seq, code, text);
  }
  drop_queue(code, text);
  motion_ = Motion::kNone;
  active_ = Move{};
  owner_ = 0;
  disable_after_stop_ = false;
  set_mode(Mode::kFault);
  event(EventKind::kFault, 0, 0, code, text);
}

void Controller::enter_holding() noexcept {
  motion_ = Motion::kNone;
  active_ = Move{};
  owner_ = 0;
  have_command_ = true;
  if (disable_after_stop_) {
    disable_after_stop_ = false;
    set_mode(Mode::kDisabled);
  } else {
    set_mode(Mode::kHolding);
  }
}

// ---- checks -----------------------------------------------------------------------------------

Vec3 Controller::goal_tcp_of(const Move& move) const noexcept {
  return move.joint_space ? tcp_of(move.goal) : move.goal;
}

const char* Controller::check_limits(const Command& cmd, Move& move) const noexcept {
  const bool joint = cmd.kind == CommandKind::kMoveJoints;
  const double speed = cmd.max_speed == 0.0
                           ? (joint ? config_.joint_speed_rad_s : config_.default_limits.max_speed_m_s)
                           : cmd.max_speed;
  const double accel = cmd.max_accel == 0.0
                           ? (joint ? config_.joint_accel_rad_s2 : config_.default_limits.max_accel_m_s2)
                           : cmd.max_accel;
  if (!std::isfinite(speed) || !std::isfinite(accel) || speed <= 0.0 || accel <= 0.0) {
    return "speed and acceleration must be finite and positive (0 = default)";
  }
  if (speed < config_.min_speed_m_s || accel < config_.min_accel_m_s2) {
    return "speed or acceleration below the configured minimum";
  }
  const double max_speed = joint ? config_.max_joint_speed_rad_s : config_.max_limits.max_speed_m_s;
  const double max_accel = joint ? config_.joint_max_accel_rad_s2 : config_.max_limits.max_accel_m_s2;
  if (speed > max_speed || accel > max_accel) {
    return "speed or acceleration above the configured maximum";
  }
  move.client_id = cmd.client_id;
  move.seq = cmd.seq;
  move.joint_space = joint;
  move.goal = to_vec(cmd.target);
  // Joint moves: the jerk scales with the acceleration as the TCP's does.
  move.limits = motion::PathLimits{
      speed, accel,
      joint ? config_.default_limits.max_jerk_m_s3 * (config_.joint_accel_rad_s2 /
                                                      config_.default_limits.max_accel_m_s2)
            : config_.default_limits.max_jerk_m_s3};
  return nullptr;
}

const char* Controller::check_path(const Move& move, const Vec3& from) const noexcept {
  if (!move.goal.allFinite()) return "target is not a finite position";
  motion::LinearMove probe;
  if (probe.plan(from, move.goal, move.limits) != motion::PlanStatus::kOk) {
    return "move could not be planned";
  }
  if (probe.duration_s() > config_.max_move_duration_s) {
    return "move would take longer than the configured maximum duration";
  }
  const int n = config_.path_check_points;
  Vec3 theta;
  if (!move.joint_space) {
    if (!geometry_.workspace.contains(move.goal)) return "target outside the workspace";
    if (!joints_for(move.goal, theta)) return "target unreachable or outside the joint limits";
    for (int i = 1; i < n; ++i) {
      const Vec3 p = from + (move.goal - from) * (static_cast<double>(i) / n);
      if (!geometry_.workspace.contains(p)) return "straight path leaves the workspace";
      if (!joints_for(p, theta)) return "straight path leaves the reachable joint range";
    }
    return nullptr;
  }
  if (!geometry_.within_limits(move.goal)) return "joint target outside the joint limits";
  // Every sample's TCP inside the workspace, and on the solution branch the TCP moves use (so a
  // MOVE_TO after it starts where this one ended).
  for (int i = 1; i <= n; ++i) {
    const Vec3 q = from + (move.goal - from) * (static_cast<double>(i) / n);
    const Vec3 tcp = tcp_of(q);
    if (!tcp.allFinite() || !geometry_.workspace.contains(tcp)) {
      return "joint path takes the TCP outside the workspace";
    }
    if (!joints_for(tcp, theta) || (theta - q).cwiseAbs().maxCoeff() > 1e-6) {
      return "joint path leaves the solution branch of the TCP moves";
    }
  }
  return nullptr;
}

// ---- commands ---------------------------------------------------------------------------------

void Controller::handle(const Command& cmd) noexcept {
  if (cmd.client_id != 0 && cmd.kind != CommandKind::kLinkLost) last_seq_ = cmd.seq;
  const bool moving = mode_ == Mode::kMoving || mode_ == Mode::kJogging ||
                      mode_ == Mode::kStreaming || mode_ == Mode::kStopping;
  switch (cmd.kind) {
    case CommandKind::kEnable:
      if (mode_ == Mode::kFault) return reply(cmd, false, "fault latched: send FAULT_RESET first");
      if (mode_ == Mode::kDisabled) set_mode(Mode::kEnabling);
      return reply(cmd, true, "");
    case CommandKind::kDisable:
      if (moving) {
        disable_after_stop_ = true;
        stop_motion();
      } else if (mode_ == Mode::kHolding || mode_ == Mode::kEnabling) {
        set_mode(Mode::kDisabled);
      }
      return reply(cmd, true, "");
    case CommandKind::kMoveTo:
    case CommandKind::kMoveJoints: return handle_move(cmd);
    case CommandKind::kStop:
      if (moving) stop_motion();
      return reply(cmd, true, "");
    case CommandKind::kFaultReset:
      if (mode_ != Mode::kFault) return reply(cmd, true, "");  // nothing latched
      if (reset_pending_) return reply(cmd, false, "a fault reset is already running");
      reset_pending_ = true;
      reset_edge_ = true;
      reset_until_ns_ = now_ns_ + static_cast<std::int64_t>(config_.fault_reset_timeout_s * 1e9);
      reset_client_ = cmd.client_id;
      reset_seq_ = cmd.seq;
      return;  // answered with the outcome (step_fault_reset)
    case CommandKind::kJog: return handle_jog(cmd);
    case CommandKind::kStreamStart: return handle_stream_start(cmd);
    case CommandKind::kStreamStop:
      if (mode_ != Mode::kStreaming || owner_ != cmd.client_id) {
        return reply(cmd, false, "no stream of this client is running");
      }
      stream_ending_ = true;
      return reply(cmd, true, "");
    case CommandKind::kSetOverride:
      if (!std::isfinite(cmd.fraction) || cmd.fraction < 0.0 || cmd.fraction > 1.0) {
        return reply(cmd, false, "speed override must be 0..1");
      }
      override_target_ = cmd.fraction;
      if (mode_ != Mode::kStopping) (void)override_.set_target(cmd.fraction);
      return reply(cmd, true, "");
    case CommandKind::kCancel: return handle_cancel(cmd);
    case CommandKind::kLinkLost:
      if (moving && mode_ != Mode::kStopping && owner_ == cmd.client_id) {
        event(EventKind::kLinkLost, cmd.client_id, active_.seq, 0,
              "cell link lost: no command, setpoint or heartbeat within the link timeout");
        stop_motion();
      }
      return;
  }
  reply(cmd, false, "unknown command kind");
}

void Controller::handle_move(const Command& cmd) noexcept {
  switch (mode_) {
    case Mode::kDisabled:
    case Mode::kEnabling:
      return reply(cmd, false, "robot is not enabled: send ENABLE and wait for holding");
    case Mode::kFault: return reply(cmd, false, "fault latched: send FAULT_RESET first");
    case Mode::kStopping: return reply(cmd, false, "robot is stopping: wait for holding");
    case Mode::kJogging: return reply(cmd, false, "robot is jogging: wait for holding or send STOP");
    case Mode::kStreaming:
      return reply(cmd, false, "robot is streaming: send STREAM_STOP or STOP first");
    case Mode::kMoving:
      if (owner_ != cmd.client_id) {
        return reply(cmd, false, "robot is moving on another client's command");
      }
      if (queue_size_ == kQueueCapacity) return reply(cmd, false, "move queue full: retry later");
      break;
    case Mode::kHolding: break;
  }
  Move move;
  if (const char* why = check_limits(cmd, move)) return reply(cmd, false, why);
  // Start where the move before it ends, in its own space.
  Vec3 from_tcp = tcp_cmd_;
  Vec3 from_theta = theta_cmd_;
  if (mode_ == Mode::kMoving) {
    const Move& last = queue_size_ > 0
                           ? queue_[(queue_head_ + queue_size_ - 1) % kQueueCapacity]
                           : active_;
    from_tcp = goal_tcp_of(last);
    if (last.joint_space) {
      from_theta = last.goal;
    } else if (!joints_for(from_tcp, from_theta)) {
      return reply(cmd, false, "target unreachable or outside the joint limits");
    }
  }
  if (const char* why = check_path(move, move.joint_space ? from_theta : from_tcp)) {
    return reply(cmd, false, why);
  }
  if (mode_ == Mode::kMoving) {
    queue_[(queue_head_ + queue_size_) % kQueueCapacity] = move;
    ++queue_size_;
  } else {
    start_move(move);
  }
  reply(cmd, true, "");
}

void Controller::handle_jog(const Command& cmd) noexcept {
  if (mode_ != Mode::kHolding && !(mode_ == Mode::kJogging && owner_ == cmd.client_id)) {
    return reply(cmd, false, mode_ == Mode::kJogging ? "robot is jogging for another client"
                                                     : "jog needs the robot holding");
  }
  const Vec3 v = to_vec(cmd.target);
  if (!v.allFinite() || !std::isfinite(cmd.timeout_s)) return reply(cmd, false, "jog velocity and timeout must be finite");
  if (v.norm() > config_.jog_max_speed_m_s) return reply(cmd, false, "jog speed above the configured maximum");
  if (!(cmd.timeout_s > 0.0) || cmd.timeout_s > config_.jog_max_timeout_s) {
    return reply(cmd, false, "jog timeout must be positive and at most the configured maximum");
  }
  if (mode_ == Mode::kHolding) {
    ramp_.reset(tcp_cmd_, Vec3::Zero());
    owner_ = cmd.client_id;
    active_ = Move{cmd.client_id, cmd.seq, false, tcp_cmd_, {}};
    motion_ = Motion::kJog;
    set_mode(Mode::kJogging);
  }
  ramp_.set_limits(motion::VelocityLimits{config_.jog_max_speed_m_s, config_.jog_accel_m_s2});
  jog_velocity_ = v;
  jog_until_ns_ = now_ns_ + static_cast<std::int64_t>(cmd.timeout_s * 1e9);
  reply(cmd, true, "");
}

void Controller::handle_stream_start(const Command& cmd) noexcept {
  if (mode_ != Mode::kHolding) return reply(cmd, false, "stream needs the robot holding");
  stream_.clear();
  stream_points_ = 0;
  stream_ending_ = false;
  owner_ = cmd.client_id;
  active_ = Move{cmd.client_id, cmd.seq, false, tcp_cmd_, {}};
  motion_ = Motion::kStream;
  tcp_prev_ = tcp_cmd_;
  set_mode(Mode::kStreaming);
  reply(cmd, true, "");
}

void Controller::handle_cancel(const Command& cmd) noexcept {
  if (cmd.ref_seq != 0 && active_.seq == cmd.ref_seq && active_.client_id == cmd.client_id &&
      mode_ == Mode::kMoving) {
    // The running move: stop it, then the queue goes on.
    cancel_continues_ = true;
    stop_motion(/*keep_queue=*/true);
    return reply(cmd, true, "");
  }
  for (std::size_t i = 0; i < queue_size_; ++i) {
    const std::size_t at = (queue_head_ + i) % kQueueCapacity;
    if (queue_[at].seq == cmd.ref_seq && queue_[at].client_id == cmd.client_id) {
      event(EventKind::kMoveCancelled, queue_[at].client_id, queue_[at].seq, 0, "cancelled");
      for (std::size_t j = i; j + 1 < queue_size_; ++j) {
        queue_[(queue_head_ + j) % kQueueCapacity] = queue_[(queue_head_ + j + 1) % kQueueCapacity];
      }
      --queue_size_;
      return reply(cmd, true, "");
    }
  }
  reply(cmd, false, "no running or queued move of this client has that seq");
}

// ---- motion -----------------------------------------------------------------------------------

void Controller::start_move(const Move& move) noexcept {
  active_ = move;
  owner_ = move.client_id;
  (void)path_.plan(move.joint_space ? theta_cmd_ : tcp_cmd_, move.goal, move.limits);  // checked
  path_time_s_ = 0.0;
  motion_ = Motion::kPath;
  set_mode(Mode::kMoving);
}

// Every queued move that will not run gets its MOVE_CANCELLED (at most kQueueCapacity events:
// the event ring has room, see the middleware's in-flight limit).
void Controller::drop_queue(std::uint32_t code, const char* why) noexcept {
  for (std::size_t i = 0; i < queue_size_; ++i) {
    const Move& m = queue_[(queue_head_ + i) % kQueueCapacity];
    event(EventKind::kMoveCancelled, m.client_id, m.seq, code, why);
  }
  queue_size_ = 0;
}

void Controller::stop_motion(bool keep_queue) noexcept {
  if (!keep_queue) {
    drop_queue(0, "dropped from the queue by a stop");
    cancel_continues_ = false;
  }
  if (mode_ == Mode::kStopping) return;  // already on the way to rest
  switch (motion_) {
    case Motion::kNone: return;
    case Motion::kPath: {
      // Path time runs at the override factor k: a real deceleration a is a/k² in path time.
      const double k = override_.factor();
      (void)override_.set_target(k);  // frozen while stopping
      if (k < kPausedFactor) {  // paused: at rest already, where it stands
        finish_path(false);
        return;
      }
      const double scale = active_.joint_space
                               ? config_.joint_accel_rad_s2 / config_.default_limits.max_accel_m_s2
                               : 1.0;
      path_.stop(path_time_s_, scale * config_.stop_decel_m_s2 / (k * k),
                 scale * config_.stop_jerk_m_s3 / (k * k * k));
      set_mode(Mode::kStopping);
      return;
    }
    case Motion::kJog:
    case Motion::kBrake:
      brake(ramp_.velocity());
      return;
    case Motion::kStream:
      brake((tcp_cmd_ - tcp_prev_) / cycle_dt_s());
      return;
  }
}

void Controller::brake(const Vec3& velocity) noexcept {
  ramp_.reset(tcp_cmd_, velocity.allFinite() ? velocity : Vec3::Zero());
  ramp_.set_limits(motion::VelocityLimits{std::max(config_.max_limits.max_speed_m_s, velocity.norm()),
                                          config_.stop_decel_m_s2});
  ramp_.set_target(Vec3::Zero());
  motion_ = Motion::kBrake;
  set_mode(Mode::kStopping);
}

void Controller::finish_path(bool reached) noexcept {
  const Move done = active_;
  if (reached) {
    event(EventKind::kMoveDone, done.client_id, done.seq, 0, "");
  } else {
    event(EventKind::kMoveCancelled, done.client_id, done.seq, 0, "stopped before its goal");
  }
  const bool go_on = reached || cancel_continues_;
  cancel_continues_ = false;
  if (go_on && queue_size_ > 0 && !disable_after_stop_) {
    const Move next = queue_[queue_head_];
    queue_head_ = (queue_head_ + 1) % kQueueCapacity;
    --queue_size_;
    (void)override_.set_target(override_target_);
    start_move(next);
    return;
  }
  drop_queue(0, "dropped from the queue: the move before it did not reach its goal");
  (void)override_.set_target(override_target_);
  enter_holding();
}

bool Controller::apply_theta(const Vec3& theta, const Vec3& tcp) noexcept {
  const double max_step = config_.max_joint_speed_rad_s * motion_dt_s_ * 1.5;
  if ((theta - theta_cmd_).cwiseAbs().maxCoeff() > max_step) {
    enter_fault(kFaultJointStep, "joint setpoint step above the joint speed limit");
    return false;
  }
  theta_cmd_ = theta;
  tcp_prev_ = tcp_cmd_;
  tcp_cmd_ = tcp;
  return true;
}

// The workspace is checked where the TCP targets come from (a move's whole path when it is
// planned, each streamed point on arrival, a jog's stopping point every cycle), not again here.
bool Controller::apply_tcp(const Vec3& tcp) noexcept {
  Vec3 theta;
  if (!joints_for(tcp, theta)) {
    enter_fault(kFaultIkFailed, "no joint solution on the path");
    return false;
  }
  return apply_theta(theta, tcp);
}

void Controller::step_path(double dt) noexcept {
  path_time_s_ += override_.step(dt);
  const Vec3 p = path_.position(path_time_s_);
  const bool ok = active_.joint_space ? apply_theta(p, tcp_of(p)) : apply_tcp(p);
  if (!ok) return;
  if (path_time_s_ >= path_.duration_s()) finish_path(mode_ == Mode::kMoving);
}

void Controller::step_ramp(double dt) noexcept {
  if (motion_ == Motion::kJog) {
    if (now_ns_ >= jog_until_ns_) jog_velocity_ = Vec3::Zero();
    ramp_.set_target(jog_velocity_ * override_.factor());
    // Never jog past the workspace: brake when the stopping point would leave it.
    motion::VelocityRamp next = ramp_;
    next.step(dt);
    Vec3 theta;
    const Vec3 stop_at = next.stopping_point();
    if (!geometry_.workspace.contains(stop_at) || !joints_for(stop_at, theta)) {
      jog_velocity_ = Vec3::Zero();
      ramp_.set_target(Vec3::Zero());
    }
  }
  ramp_.step(dt);
  if (!apply_tcp(ramp_.position())) return;
  if (ramp_.at_rest() && (motion_ == Motion::kBrake || jog_velocity_.isZero())) {
    if (motion_ == Motion::kBrake && active_.seq != 0 && mode_ == Mode::kStopping &&
        active_.client_id != 0) {
      event(EventKind::kMoveCancelled, active_.client_id, active_.seq, 0, "stopped");
    }
    enter_holding();
  }
}

void Controller::take_setpoints() noexcept {
  Setpoint sp;
  while (setpoints_.try_pop(sp)) {
    if (mode_ != Mode::kStreaming || sp.client_id != owner_ || motion_ != Motion::kStream ||
        stream_ending_) {
      continue;  // not of the running stream: dropped
    }
    const Vec3 p = to_vec(sp.target_m);
    const char* why = nullptr;
    Vec3 theta;
    if (!p.allFinite() || !std::isfinite(sp.t_s)) {
      why = "stream ended: a setpoint is not finite";
    } else if (!geometry_.workspace.contains(p) || !joints_for(p, theta)) {
      why = "stream ended: a setpoint is outside the workspace or unreachable";
    } else if (stream_points_ == 0 && (p - tcp_cmd_).norm() > config_.stream_start_tolerance_m) {
      why = "stream ended: the first setpoint is not at the TCP";
    } else if (stream_points_ > 0) {
      const double dt = sp.t_s - stream_last_t_;
      if (!(dt > 0.0)) {
        why = "stream ended: setpoint times must increase";
      } else {
        const Vec3 v = (p - stream_last_p_) / dt;
        if (v.norm() > config_.max_limits.max_speed_m_s) {
          why = "stream ended: a setpoint is faster than the path speed limit";
        } else if (stream_points_ > 1 &&
                   (v - stream_last_v_).norm() / dt > config_.stream_max_accel_m_s2) {
          why = "stream ended: a setpoint exceeds the stream acceleration limit";
        }
        stream_last_v_ = v;
      }
    }
    if (why == nullptr) {
      using Push = motion::StreamInterpolator::PushStatus;
      const Push st = stream_.push(sp.t_s, p);
      if (st == Push::kFull) why = "stream ended: more setpoints than it buffers";
      if (st != Push::kOk && why == nullptr) why = "stream ended: setpoint refused";
    }
    if (why != nullptr) {
      event(EventKind::kStreamEnded, owner_, active_.seq, 0, why);
      stop_motion();
      continue;
    }
    if (stream_points_ == 0) stream_.start(static_cast<double>(motion_clock_ns_) * 1e-9, config_.stream_delay_s);
    if (stream_points_ < 1000000) ++stream_points_;
    stream_last_t_ = sp.t_s;
    stream_last_p_ = p;
  }
}

void Controller::step_stream() noexcept {
  if (stream_points_ == 0) {  // waiting for the first point: hold
    if (stream_ending_) {
      event(EventKind::kStreamEnded, owner_, active_.seq, 0, "stream ended before any setpoint");
      enter_holding();
    }
    tcp_prev_ = tcp_cmd_;
    return;
  }
  Vec3 p;
  using Sample = motion::StreamInterpolator::SampleStatus;
  // A stream plays in the cell's time, on the motion clock: after a late cycle it catches up by
  // at most max_catch_up_periods; a longer stall plays the rest later (the ring holds it, or
  // the stream ends "more setpoints than it buffers"). The velocity estimates below divide by
  // the motion clock's advance.
  const Sample st = stream_.sample(static_cast<double>(motion_clock_ns_) * 1e-9, p);
  if (st == Sample::kStarved) {
    const Vec3 v = (tcp_cmd_ - tcp_prev_) / cycle_dt_s();
    if (stream_ending_ && v.norm() <= config_.stop_decel_m_s2 * config_.period_s) {
      event(EventKind::kStreamEnded, owner_, active_.seq, 0, "stream ended at its last setpoint");
      enter_holding();
      return;
    }
    event(EventKind::kStreamEnded, owner_, active_.seq, 0,
          stream_ending_ ? "stream ended moving: braking from its last setpoint"
                         : "stream starved: no setpoint within the stream delay, braking");
    brake(v);
    step_ramp(motion_dt_s_);
    return;
  }
  if (st != Sample::kOk) {  // before the first point's play time: hold
    tcp_prev_ = tcp_cmd_;
    return;
  }
  (void)apply_tcp(p);
}

void Controller::step_fault_reset(const DriveFeedback& fb) noexcept {
  if (!reset_pending_) return;
  if (mode_ != Mode::kFault) {  // cleared (or left fault otherwise)
    reset_pending_ = false;
    return;
  }
  request_.fault_reset = reset_edge_;  // one edge per FAULT_RESET command
  request_.quick_stop = false;
  const bool edge_sent = !reset_edge_;
  reset_edge_ = false;
  const Command who{reset_client_, reset_seq_, CommandKind::kFaultReset};
  // A drive configured again by the reset (SDO, bounded by the master's SDO timeouts): the
  // outcome comes when that is done; the timeout runs from there.
  if (fb.recovering) {
    reset_until_ns_ = std::max(reset_until_ns_,
                               now_ns_ + static_cast<std::int64_t>(config_.fault_reset_timeout_s * 1e9));
  }
  if (edge_sent && !fb.fault) {
    fault_code_ = 0;
    fault_text_ = "";
    reset_pending_ = false;
    set_mode(Mode::kDisabled);
    event(EventKind::kFaultCleared, reset_client_, reset_seq_, 0, "");
    reply(who, true, "");
  } else if (now_ns_ >= reset_until_ns_) {
    reset_pending_ = false;
    // Named as the drives report it now: with overlapping faults, not always the first cause.
    reply(who, false, "the fault is still present after the reset; clear its cause",
          fb.fault ? fb.fault_code : 0, fb.fault ? fb.fault_text : "");
  }
}

double Controller::cycle_dt_s() const noexcept { return motion_dt_s_; }

// The time base: the motion advances by the cycle's measured time, at least one period (the
// first cycle, a clock that stood still) and at most 1 + max_catch_up_periods periods.
void Controller::advance_motion_clock() noexcept {
  const double measured = static_cast<double>(now_ns_ - previous_now_ns_) * 1e-9;
  const double most = config_.period_s * (1.0 + config_.max_catch_up_periods);
  motion_dt_s_ = std::clamp(measured, config_.period_s, most);
  motion_clock_ns_ += static_cast<std::int64_t>(std::llround(motion_dt_s_ * 1e9));
}

// ---- the cycle --------------------------------------------------------------------------------

void Controller::step(std::int64_t now_ns, DriveBus& bus) noexcept {
  previous_now_ns_ = cycle_ == 0 ? now_ns : now_ns_;
  now_ns_ = now_ns;
  if (cycle_ == 0) motion_clock_ns_ = now_ns;
  ++cycle_;
  advance_motion_clock();
  DriveFeedback fb{};
  bus.read_feedback(now_ns, fb);
  const Vec3 actual = to_vec(fb.theta_rad);
  const bool active = mode_ == Mode::kHolding || mode_ == Mode::kMoving ||
                      mode_ == Mode::kStopping || mode_ == Mode::kJogging ||
                      mode_ == Mode::kStreaming;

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

  // Commands, while their replies (and a deferred one) have room: none is lost in here.
  Command cmd;
  while (replies_.capacity() - replies_.size() >= 2 && commands_.try_pop(cmd)) handle(cmd);
  take_setpoints();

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
          theta_cmd_ = actual;
          tcp_cmd_ = tcp;
          tcp_prev_ = tcp;
          enter_holding();
        } else {
          enter_fault(kFaultIkFailed, "actual joints have no forward solution");
        }
      } else if (static_cast<double>(now_ns - mode_since_ns_) * 1e-9 > config_.enable_timeout_s) {
        enter_fault(kFaultEnableTimeout, "drives did not reach Operation enabled in time");
      }
      break;
    case Mode::kHolding:
      request_.enable = true;
      tcp_prev_ = tcp_cmd_;
      break;
    case Mode::kMoving:
    case Mode::kStopping:
    case Mode::kJogging:
    case Mode::kStreaming:
      request_.enable = true;
      switch (motion_) {
        case Motion::kPath: step_path(motion_dt_s_); break;
        case Motion::kJog:
        case Motion::kBrake: step_ramp(motion_dt_s_); break;
        case Motion::kStream: step_stream(); break;
        case Motion::kNone: enter_holding(); break;
      }
      break;
    case Mode::kFault:
      break;
  }
  if (mode_ == Mode::kFault) {
    request_.enable = false;
    request_.quick_stop = !fb.fault;  // a drive in fault reacts by itself
    if (fb.valid) theta_cmd_ = actual;
    step_fault_reset(fb);
  } else if (mode_ == Mode::kDisabled) {
    request_.enable = false;
  }
  if (mode_ != Mode::kFault) reset_pending_ = false;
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
    snapshot_.motion_owner = owner_;
    snapshot_.active_seq = active_.seq;
    snapshot_.queue_length = static_cast<std::uint16_t>(queue_size_);
    snapshot_.speed_override = override_target_;
    snapshot_.replies_dropped = replies_.rejected();
    snapshots_.try_push(snapshot_);
  }
}

}  // namespace tau::loop
