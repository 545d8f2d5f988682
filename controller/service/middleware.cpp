#include "tau/service/middleware.hpp"

#include <cstring>
#include <optional>

namespace tau::service {
namespace {

using loop::CommandKind;
using loop::Mode;

// The loop's modes are published as the IDL's RobotMode by value.
static_assert(static_cast<int>(Mode::kDisabled) == tau_msg_MODE_DISABLED);
static_assert(static_cast<int>(Mode::kEnabling) == tau_msg_MODE_ENABLING);
static_assert(static_cast<int>(Mode::kHolding) == tau_msg_MODE_HOLDING);
static_assert(static_cast<int>(Mode::kMoving) == tau_msg_MODE_MOVING);
static_assert(static_cast<int>(Mode::kStopping) == tau_msg_MODE_STOPPING);
static_assert(static_cast<int>(Mode::kFault) == tau_msg_MODE_FAULT);

template <std::size_t N>
void copy3(double (&to)[N], const std::array<double, 3>& from) noexcept {
  static_assert(N == 3);
  for (std::size_t i = 0; i < 3; ++i) to[i] = from[i];
}

}  // namespace

loop::Command to_loop(const tau_msg_Command& m, bool& known) noexcept {
  loop::Command c;
  c.seq = m.seq;
  known = true;
  // A newer cell controller may send a kind this build's IDL does not name: read the wire value
  // as the integer it is (loading it as the enum would be undefined behaviour).
  int kind = 0;
  static_assert(sizeof kind == sizeof m.kind);
  std::memcpy(&kind, &m.kind, sizeof kind);
  switch (kind) {
    case tau_msg_COMMAND_ENABLE:
      c.kind = CommandKind::kEnable;
      break;
    case tau_msg_COMMAND_DISABLE:
      c.kind = CommandKind::kDisable;
      break;
    case tau_msg_COMMAND_MOVE_TO:
      c.kind = CommandKind::kMoveTo;
      break;
    case tau_msg_COMMAND_STOP:
      c.kind = CommandKind::kStop;
      break;
    case tau_msg_COMMAND_FAULT_RESET:
      c.kind = CommandKind::kFaultReset;
      break;
    default:
      known = false;
  }
  c.target_m = {m.target_m[0], m.target_m[1], m.target_m[2]};
  c.max_speed_m_s = m.max_speed_m_s;
  c.max_accel_m_s2 = m.max_accel_m_s2;
  return c;
}

tau_msg_RobotState to_dds(const loop::Snapshot& s, const LoopTiming& timing) noexcept {
  tau_msg_RobotState m{};
  m.cycle = s.cycle;
  m.stamp_ns = s.stamp_ns;
  m.mode = static_cast<tau_msg_RobotMode>(s.mode);
  copy3(m.tcp_command_m, s.tcp_command_m);
  copy3(m.tcp_actual_m, s.tcp_actual_m);
  copy3(m.joint_command_rad, s.joint_command_rad);
  copy3(m.joint_actual_rad, s.joint_actual_rad);
  for (std::size_t i = 0; i < 3; ++i) m.drive_state[i] = s.statusword[i];
  m.fault_code = s.fault_code;
  dds::copy_bounded(m.fault_text, sizeof m.fault_text, s.fault_text);
  m.overruns = timing.overruns;
  m.max_latency_ns = timing.max_latency_ns;
  m.last_command_seq = s.last_command_seq;
  m.replies_dropped = s.replies_dropped;
  return m;
}

void Middleware::poll(int timeout_ms, bool accepting, const LoopTiming& timing) {
  if (auto cmd = endpoint_.take_command(timeout_ms)) {
    bool known = false;
    const loop::Command c = to_loop(*cmd, known);
    if (!known) {
      endpoint_.reply(cmd->seq, false, "unknown command kind");
    } else if (!accepting) {
      endpoint_.reply(cmd->seq, false, "controller is shutting down");
    } else if (!controller_.commands().try_push(c)) {
      endpoint_.reply(cmd->seq, false, "command queue full: retry");
    }
  }
  loop::Reply r;
  while (controller_.replies().try_pop(r)) endpoint_.reply(r.seq, r.accepted, r.reason);
  loop::Snapshot s;
  std::optional<loop::Snapshot> latest;
  while (controller_.snapshots().try_pop(s)) latest = s;
  if (latest) endpoint_.publish_state(to_dds(*latest, timing));
}

}  // namespace tau::service
