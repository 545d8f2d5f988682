#include "tau/canopen/cia402_step.hpp"

namespace tau::canopen {
namespace {

using cia402::PowerState;

/// The caller's target, moved at most `max_step` from the previous one.
std::int32_t limit_step(const Cia402Input& in, bool& limited) noexcept {
  const std::int32_t step = in.max_step_counts;
  const std::int64_t d = static_cast<std::int64_t>(in.caller_target_counts) - in.previous_target_counts;
  limited = false;
  if (step <= 0) return in.caller_target_counts;
  if (d > step) {
    limited = true;
    return static_cast<std::int32_t>(in.previous_target_counts + static_cast<std::int64_t>(step));
  }
  if (d < -step) {
    limited = true;
    return static_cast<std::int32_t>(in.previous_target_counts - static_cast<std::int64_t>(step));
  }
  return in.caller_target_counts;
}

void enable(const Cia402Input& in, PowerState p, bool was_enabled, Cia402Output& out) noexcept {
  using namespace cia402;
  switch (p) {
    case PowerState::kSwitchOnDisabled: out.controlword = kCmdShutdown; break;
    case PowerState::kReadyToSwitchOn: out.controlword = kCmdSwitchOn; break;
    case PowerState::kSwitchedOn: out.controlword = kCmdEnableOperation; break;
    case PowerState::kOperationEnabled:
      out.controlword = kCmdEnableOperation;
      // The first cycle seen enabled, the drive still holds the seed: start from there.
      out.target_counts = was_enabled ? limit_step(in, out.target_limited) : in.previous_target_counts;
      break;
    default: out.controlword = kCmdDisableVoltage; break;  // Not ready, Quick stop active, Fault, unknown
  }
}

std::uint16_t disable(PowerState p) noexcept {
  using namespace cia402;
  switch (p) {
    case PowerState::kOperationEnabled: return kCmdDisableOperation;
    case PowerState::kSwitchOnDisabled:
    case PowerState::kReadyToSwitchOn:
    case PowerState::kSwitchedOn: return kCmdShutdown;
    default: return kCmdDisableVoltage;
  }
}

}  // namespace

Cia402Output cia402_step(const Cia402Input& in, const Cia402Memory& memory) noexcept {
  using namespace cia402;
  const PowerState p = in.power;
  const bool in_fault = p == PowerState::kFault || p == PowerState::kFaultReactionActive;
  Cia402Output out;
  out.memory = memory;
  out.controlword = kCmdDisableVoltage;
  out.target_counts = in.position_actual_counts;  // seed: hold the actual position (no jump)

  Cia402Memory& m = out.memory;
  if (m.reset_phase == ResetPhase::kLow) {
    // bit 7 low for one cycle (Disable voltage), so the next one is a rising edge
    m.reset_phase = ResetPhase::kHigh;
    m.reset_cycles = 0;
  } else if (m.reset_phase == ResetPhase::kHigh) {
    if (in_fault && ++m.reset_cycles < kResetCycles) {
      out.controlword = kCmdFaultReset;
    } else {
      m.reset_phase = ResetPhase::kNone;  // left Fault (or gave up): bit 7 drops again below
    }
  }
  if (m.reset_phase == ResetPhase::kNone) {
    switch (in.request) {
      case Request::kEnable: enable(in, p, memory.was_enabled, out); break;
      case Request::kDisable: out.controlword = disable(p); break;
      case Request::kQuickStop: out.controlword = in_fault ? kCmdDisableVoltage : kCmdQuickStop; break;
    }
  }
  m.was_enabled = p == PowerState::kOperationEnabled;
  return out;
}

}  // namespace tau::canopen
