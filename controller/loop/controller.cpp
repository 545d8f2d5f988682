// The orchestrator: supervision, the mode machine, replies, events and snapshots. The commands
// are in controller_commands.cpp, the motion in controller_motion.cpp; the parts they use are
// types of their own (include/tau/loop/).
#include "tau/loop/controller.hpp"

#include <cmath>
#include <stdexcept>

#include "tau/loop/command_checks.hpp"

namespace tau::loop {
namespace {

Vec3 to_vec(const std::array<double, 3>& a) noexcept {
  return Vec3(a[0], a[1], a[2]);
}
std::array<double, 3> to_array(const Vec3& v) noexcept {
  return {v.x(), v.y(), v.z()};
}

}  // namespace

const char* to_string(Mode mode) noexcept {
  switch (mode) {
    case Mode::kDisabled:
      return "disabled";
    case Mode::kEnabling:
      return "enabling";
    case Mode::kHolding:
      return "holding";
    case Mode::kMoving:
      return "moving";
    case Mode::kStopping:
      return "stopping";
    case Mode::kFault:
      return "fault";
    case Mode::kJogging:
      return "jogging";
    case Mode::kStreaming:
      return "streaming";
  }
  return "unknown";
}

Controller::Controller(const kin::Geometry& geometry, const comp::Table* table,
                       const ControllerConfig& config)
    : arm_(geometry, table),
      config_((validate(config), config)),
      clock_(config.period_s, config.max_catch_up_periods),
      motion_(stream_buffer_points(config)),
      override_(config.override_rate_per_s),
      reset_(config.fault_reset_timeout_s) {
  if (table != nullptr && table->geometry_hash() != kin::geometry_hash(geometry)) {
    throw std::invalid_argument(
        "the compensation table was built for another geometry: rebuild it with "
        "`tau-calib table` for this geometry");
  }
}

// ---- replies, events, modes -------------------------------------------------------------------

void Controller::reply(const Command& cmd, bool accepted, const char* reason,
                       std::uint32_t fault_code, const char* fault_text,
                       const Vec3* joints) noexcept {
  if (cmd.kind == CommandKind::kLinkLost || cmd.client_id == 0) return;  // our own
  Reply r{cmd.client_id, cmd.seq, accepted, accepted ? "" : reason, fault_code, fault_text};
  if (joints != nullptr) {
    r.has_joints = true;
    r.joint_actual_rad = to_array(*joints);
  }
  // Room was checked before the command was taken; a refusal is still counted.
  (void)io_.replies.try_push(r);
  if (!accepted) event(EventKind::kRejected, cmd.client_id, cmd.seq, 0, reason);
}

void Controller::event(EventKind kind, std::uint32_t client, std::uint64_t seq, std::uint32_t code,
                       const char* text) noexcept {
  // Counted by the ring if full.
  const bool names_a_stop = kind != EventKind::kRejected && kind != EventKind::kMoveDone;
  (void)io_.events.try_push(Event{kind, mode_, clock_.now_ns(), client, seq, code, text,
                                  names_a_stop ? motion_.after_stop.category : kNoStop});
}

void Controller::set_mode(Mode mode) noexcept {
  if (mode == mode_) return;
  mode_ = mode;
  mode_since_ns_ = clock_.now_ns();
  event(EventKind::kMode, motion_.move.client_id, motion_.move.seq, 0, to_string(mode));
}

bool Controller::moving() const noexcept {
  return mode_ == Mode::kMoving || mode_ == Mode::kJogging || mode_ == Mode::kStreaming ||
         mode_ == Mode::kStopping;
}

void Controller::enter_fault(std::uint32_t code, const char* text) noexcept {
  if (mode_ == Mode::kFault) return;
  fault_ = Fault{code, text};
  note_stop(StopCategory::k0);  // every fault: power off at once (stops.hpp)
  if (motion_.source != Source::kNone && motion_.move.seq != 0) {
    event(EventKind::kMoveCancelled, motion_.move.client_id, motion_.move.seq, code, text);
  }
  drop_queue(code, text);
  motion_.source = Source::kNone;
  motion_.move = Move{};
  motion_.after_stop.disable = false;
  set_mode(Mode::kFault);
  event(EventKind::kFault, 0, 0, code, text);
}

void Controller::enter_holding() noexcept {
  motion_.source = Source::kNone;
  motion_.move = Move{};
  pose_.tcp_known = true;
  if (motion_.after_stop.disable) {
    motion_.after_stop.disable = false;
    set_mode(Mode::kDisabled);
  } else {
    set_mode(Mode::kHolding);
  }
}

void Controller::step_fault_reset(const DriveFeedback& fb, DriveRequest& request) noexcept {
  if (!reset_.pending()) return;
  switch (reset_.step(clock_.now_ns(), fb, request)) {
    case FaultReset::Outcome::kRunning:
      return;
    case FaultReset::Outcome::kCleared:
      fault_ = Fault{};
      motion_.after_stop.category = kNoStop;
      set_mode(Mode::kDisabled);
      event(EventKind::kFaultCleared, reset_.command().client_id, reset_.command().seq, 0, "");
      return reply(reset_.command(), true, "");
    case FaultReset::Outcome::kFailed:
      // Named as the drives report it now: with overlapping faults, not always the first cause.
      return reply(reset_.command(), false,
                   "the fault is still present after the reset; clear its cause",
                   fb.fault ? fb.fault_code : 0, fb.fault ? fb.fault_text : "");
  }
}

// ---- the cycle --------------------------------------------------------------------------------

// Supervision first: a fault outranks any command of this cycle.
void Controller::supervise(const DriveFeedback& fb, const Vec3& actual) noexcept {
  const bool active = mode_ == Mode::kHolding || moving();
  watch_.invalid_feedback_cycles = fb.valid ? 0 : watch_.invalid_feedback_cycles + 1;
  watch_.sto_mask = fb.sto_mask;
  watch_.actual_valid = fb.valid;
  watch_.actual = actual;
  if ((active || mode_ == Mode::kEnabling) && fb.sto_mask != 0) {
    enter_fault(kFaultSafeTorqueOff, sto_text(fb.sto_mask));  // category 0, named STO
  } else if (fb.fault) {
    enter_fault(fb.fault_code != 0 ? fb.fault_code : kFaultDriveDisabled,
                fb.fault_text[0] != '\0' ? fb.fault_text : "drive fault");
  } else if ((active || mode_ == Mode::kEnabling) &&
             watch_.invalid_feedback_cycles >= config_.feedback_loss_cycles) {
    enter_fault(kFaultFeedbackLost, "drive feedback lost");
  } else if (active && fb.valid && !fb.enabled) {
    enter_fault(kFaultDriveDisabled, "a drive left Operation enabled");
  } else if (active && fb.valid &&
             (pose_.theta - actual).cwiseAbs().maxCoeff() > config_.following_window_rad) {
    enter_fault(kFaultFollowingError, "following error: actual joints too far from the setpoint");
  }
}

void Controller::run_mode(const DriveFeedback& fb, const Vec3& actual,
                          DriveRequest& request) noexcept {
  switch (mode_) {
    case Mode::kDisabled:
      if (fb.valid) pose_.theta = actual;
      break;
    case Mode::kEnabling:
      // No power before the actual joints passed the check (ENABLE did, when it came with
      // valid feedback): a wrong zero offset never enables a drive.
      if (!watch_.pose_checked && fb.valid) {
        if (const char* why = check_actual_pose(config_, arm_, actual)) {
          enter_fault(kFaultIkFailed, why);
          break;
        }
        watch_.pose_checked = true;
      }
      request.enable = watch_.pose_checked;
      if (fb.valid) pose_.theta = actual;  // seed: enabling never makes a jump
      if (fb.valid && fb.enabled) {
        const Vec3 tcp = arm_.tcp_of(actual);
        if (tcp.allFinite()) {
          pose_.tcp = tcp;
          pose_.tcp_prev = tcp;
          enter_holding();
        } else {
          enter_fault(kFaultIkFailed, "actual joints have no forward solution");
        }
      } else if (static_cast<double>(clock_.now_ns() - mode_since_ns_) * 1e-9 >
                 config_.enable_timeout_s) {
        enter_fault(kFaultEnableTimeout, "drives did not reach Operation enabled in time");
      }
      break;
    case Mode::kHolding:
      request.enable = true;
      pose_.tcp_prev = pose_.tcp;
      break;
    case Mode::kMoving:
    case Mode::kStopping:
    case Mode::kJogging:
    case Mode::kStreaming:
      request.enable = true;
      step_motion();
      break;
    case Mode::kFault:
      break;
  }
  if (mode_ == Mode::kFault) {
    // Every fault is a category 0 stop (stops.hpp): Disable voltage to every drive at once.
    request.enable = false;
    request.power_off = true;
    if (fb.valid) pose_.theta = actual;
    step_fault_reset(fb, request);
  } else if (mode_ == Mode::kDisabled) {
    request.enable = false;
  }
  if (mode_ != Mode::kFault) reset_.cancel();
}

void Controller::publish_snapshot(const DriveFeedback& fb, const Vec3& actual) noexcept {
  snapshot_.cycle = clock_.cycle();
  snapshot_.stamp_ns = clock_.now_ns();
  snapshot_.mode = mode_;
  snapshot_.tcp_command_m = to_array(pose_.tcp_known ? pose_.tcp : arm_.tcp_of(pose_.theta));
  snapshot_.tcp_actual_m = to_array(fb.valid ? arm_.tcp_of(actual) : Vec3::Constant(std::nan("")));
  snapshot_.joint_command_rad = to_array(pose_.theta);
  snapshot_.joint_actual_rad = fb.theta_rad;
  snapshot_.statusword = fb.statusword;
  snapshot_.fault_code = fault_.code;
  snapshot_.fault_text = fault_.text;
  snapshot_.last_command_seq = last_seq_;
  snapshot_.motion_owner = motion_.move.client_id;
  snapshot_.active_seq = motion_.move.seq;
  snapshot_.queue_length = static_cast<std::uint16_t>(queue_.size());
  snapshot_.speed_override = override_.target();
  snapshot_.replies_dropped = io_.replies.rejected();
  snapshot_.stop_category = motion_.after_stop.category;
  io_.snapshots.try_push(snapshot_);
}

void Controller::step(std::int64_t now_ns, DriveBus& bus) noexcept {
  clock_.tick(now_ns);
  DriveFeedback fb{};
  bus.read_feedback(now_ns, fb);
  const Vec3 actual = to_vec(fb.theta_rad);
  supervise(fb, actual);
  supervise_timing();

  // Commands, while their replies (and a deferred one) have room: none is lost in here.
  Command cmd;
  while (io_.replies.capacity() - io_.replies.size() >= 2 && io_.commands.try_pop(cmd)) {
    handle(cmd);
  }
  take_setpoints();

  DriveRequest request{};
  run_mode(fb, actual, request);
  request.theta_rad = to_array(pose_.theta);
  bus.write_request(now_ns, request);

  const std::uint64_t cycle = clock_.cycle();
  if (cycle % static_cast<std::uint64_t>(config_.snapshot_every) == 0 || cycle == 1) {
    publish_snapshot(fb, actual);
  }
}

}  // namespace tau::loop
