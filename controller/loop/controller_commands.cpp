// The controller's commands: each checked (command_checks.hpp) and handed to its part, with one
// reply (a FAULT_RESET's when its outcome is known).
#include <algorithm>
#include <cstdint>

#include "tau/loop/command_checks.hpp"
#include "tau/loop/controller.hpp"

namespace tau::loop {

void Controller::note_taken(std::uint32_t client_id, std::uint64_t seq) noexcept {
  // Move to the front: this client's slot, else the first empty one, else the least recent.
  auto& taken = snapshot_.taken;
  auto slot = std::find_if(taken.begin(), taken.end(), [client_id](const ClientSeq& c) {
    return c.client_id == client_id || c.client_id == 0;
  });
  if (slot == taken.end()) slot = taken.end() - 1;
  std::copy_backward(taken.begin(), slot, slot + 1);
  taken.front() = ClientSeq{client_id, seq};
}

void Controller::handle(const Command& cmd) noexcept {
  if (cmd.client_id != 0 && cmd.kind != CommandKind::kLinkLost) {
    last_seq_ = cmd.seq;
    note_taken(cmd.client_id, cmd.seq);
  }
  switch (cmd.kind) {
    case CommandKind::kEnable:
      return handle_enable(cmd);
    case CommandKind::kDisable:
      return handle_disable(cmd);
    case CommandKind::kMoveTo:
    case CommandKind::kMoveJoints:
      return handle_move(cmd);
    case CommandKind::kStop:
      if (moving()) {
        note_stop(config_.stops[StopCause::kStop]);
        controlled_stop(config_.stops[StopCause::kStop]);
      }
      return reply(cmd, true, "");
    case CommandKind::kFaultReset:
      return handle_fault_reset(cmd);
    case CommandKind::kJog:
      return handle_jog(cmd);
    case CommandKind::kStreamStart:
      return handle_stream_start(cmd);
    case CommandKind::kStreamStop:
      return handle_stream_stop(cmd);
    case CommandKind::kSetOverride:
      return handle_override(cmd);
    case CommandKind::kCancel:
      return handle_cancel(cmd);
    case CommandKind::kLinkLost:
      return handle_link_lost(cmd);
    case CommandKind::kShutdown:  // the service's own (client 0), never a cell's
      if (cmd.client_id != 0) return reply(cmd, false, "not a cell command: the service's own stop");
      return handle_shutdown();
  }
  reply(cmd, false, "unknown command kind");
}

void Controller::handle_enable(const Command& cmd) noexcept {
  if (mode_ == Mode::kFault) return reply(cmd, false, "fault latched: send FAULT_RESET first");
  if (watch_.sto_mask != 0) return reply(cmd, false, sto_text(watch_.sto_mask));
  if (mode_ == Mode::kDisabled && watch_.actual_valid) {
    if (const char* why = check_actual_pose(config_, arm_, watch_.actual)) {
      return reply(cmd, false, why, 0, "", &watch_.actual);
    }
  }
  if (mode_ == Mode::kDisabled) {
    motion_.after_stop.category = kNoStop;
    watch_.pose_checked = watch_.actual_valid;  // and passed above
    set_mode(Mode::kEnabling);
  }
  reply(cmd, true, "");
}

void Controller::handle_disable(const Command& cmd) noexcept {
  if (moving() || mode_ == Mode::kHolding || mode_ == Mode::kEnabling) {
    note_stop(config_.stops[StopCause::kDisable]);
    controlled_stop(config_.stops[StopCause::kDisable]);
  }
  reply(cmd, true, "");
}

void Controller::handle_fault_reset(const Command& cmd) noexcept {
  if (mode_ != Mode::kFault) return reply(cmd, true, "");  // nothing latched
  if (!reset_.begin(cmd, clock_.now_ns())) {
    return reply(cmd, false, "a fault reset is already running");
  }
  // answered with the outcome (step_fault_reset)
}

const char* Controller::refuse_move_in_mode(const Command& cmd) const noexcept {
  switch (mode_) {
    case Mode::kDisabled:
    case Mode::kEnabling:
      return "robot is not enabled: send ENABLE and wait for holding";
    case Mode::kFault:
      return "fault latched: send FAULT_RESET first";
    case Mode::kStopping:
      return "robot is stopping: wait for holding";
    case Mode::kJogging:
      return "robot is jogging: wait for holding or send STOP";
    case Mode::kStreaming:
      return "robot is streaming: send STREAM_STOP or STOP first";
    case Mode::kMoving:
      if (motion_.move.client_id != cmd.client_id) {
        return "robot is moving on another client's command";
      }
      if (queue_.full()) return "move queue full: retry later";
      return nullptr;
    case Mode::kHolding:
      return nullptr;
  }
  return "unknown mode";
}

void Controller::handle_move(const Command& cmd) noexcept {
  if (const char* why = refuse_move_in_mode(cmd)) return reply(cmd, false, why);
  Move move;
  if (const char* why = check_limits(config_, cmd, move)) return reply(cmd, false, why);
  // Start where the move before it ends, in its own space.
  Vec3 from_tcp = pose_.tcp;
  Vec3 from_theta = pose_.theta;
  if (mode_ == Mode::kMoving) {
    const Move& last = queue_.empty() ? motion_.move : queue_.back();
    from_tcp = goal_tcp_of(last);
    if (last.joint_space) {
      from_theta = last.goal;
    } else if (!arm_.joints_for(from_tcp, from_theta)) {
      return reply(cmd, false, "target unreachable or outside the joint limits");
    }
  }
  if (const char* why = check_path(config_, arm_, move, move.joint_space ? from_theta : from_tcp)) {
    return reply(cmd, false, why);
  }
  if (mode_ == Mode::kMoving) {
    (void)queue_.push(move);  // not full: refuse_move_in_mode
  } else {
    start_move(move);
  }
  reply(cmd, true, "");
}

void Controller::handle_jog(const Command& cmd) noexcept {
  if (mode_ != Mode::kHolding &&
      !(mode_ == Mode::kJogging && motion_.move.client_id == cmd.client_id)) {
    return reply(cmd, false,
                 mode_ == Mode::kJogging ? "robot is jogging for another client"
                                         : "jog needs the robot holding");
  }
  if (const char* why = check_jog(config_, cmd)) return reply(cmd, false, why);
  if (mode_ == Mode::kHolding) {
    motion_.ramp.start_jog(pose_.tcp);
    motion_.move = Move{cmd.client_id, cmd.seq, false, pose_.tcp, {}};
    motion_.source = Source::kJog;
    motion_.after_stop.category = kNoStop;
    set_mode(Mode::kJogging);
  }
  motion_.ramp.jog(Vec3(cmd.target[0], cmd.target[1], cmd.target[2]),
                   clock_.now_ns() + static_cast<std::int64_t>(cmd.timeout_s * 1e9),
                   motion::VelocityLimits{config_.jog_max_speed_m_s, config_.jog_accel_m_s2});
  reply(cmd, true, "");
}

void Controller::handle_stream_start(const Command& cmd) noexcept {
  if (mode_ != Mode::kHolding) return reply(cmd, false, "stream needs the robot holding");
  motion_.stream.begin();
  motion_.move = Move{cmd.client_id, cmd.seq, false, pose_.tcp, {}};
  motion_.source = Source::kStream;
  motion_.after_stop.category = kNoStop;
  pose_.tcp_prev = pose_.tcp;
  set_mode(Mode::kStreaming);
  reply(cmd, true, "");
}

void Controller::handle_stream_stop(const Command& cmd) noexcept {
  if (mode_ != Mode::kStreaming || motion_.move.client_id != cmd.client_id) {
    return reply(cmd, false, "no stream of this client is running");
  }
  motion_.stream.request_end();
  reply(cmd, true, "");
}

void Controller::handle_override(const Command& cmd) noexcept {
  if (const char* why = check_override(cmd)) return reply(cmd, false, why);
  override_.set(cmd.fraction, /*frozen=*/mode_ == Mode::kStopping);
  reply(cmd, true, "");
}

void Controller::handle_cancel(const Command& cmd) noexcept {
  if (cmd.ref_seq != 0 && motion_.move.seq == cmd.ref_seq &&
      motion_.move.client_id == cmd.client_id && mode_ == Mode::kMoving) {
    // The running move: stop it, then the queue goes on.
    motion_.after_stop.queue_goes_on = true;
    stop_motion(/*keep_queue=*/true);
    return reply(cmd, true, "");
  }
  if (queue_.remove(cmd.client_id, cmd.ref_seq)) {
    event(EventKind::kMoveCancelled, cmd.client_id, cmd.ref_seq, 0, "cancelled");
    return reply(cmd, true, "");
  }
  reply(cmd, false, "no running or queued move of this client has that seq");
}

void Controller::handle_link_lost(const Command& cmd) noexcept {
  if (moving() && mode_ != Mode::kStopping && motion_.move.client_id == cmd.client_id) {
    stop_for(StopCause::kLinkLost, EventKind::kLinkLost,
             "cell link lost: no command, setpoint or heartbeat within the link timeout");
  }
}

}  // namespace tau::loop
