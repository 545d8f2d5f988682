#pragma once
// One cycle of the CiA 402 power state machine for one drive in CSP, as a pure function: no
// I/O, no clock. From the power state (statusword), the request, the fault-reset phase and the
// positions it chooses the controlword and the target to send:
// - Enable walks Shutdown -> Switch on -> Enable operation with the target seeded to the actual
//   position (no jump); the caller's target is taken from the second cycle seen enabled, limited
//   to `max_step_counts` per cycle when > 0.
// - Quick stop sends Quick stop (Disable voltage from Fault); Disable walks down; Disable voltage
//   sends Disable voltage in every state (power removed at once, stop category 0).
// - A fault reset holds bit 7 low for one cycle, then high until the drive leaves Fault (at
//   most kResetCycles), so the drive sees a rising edge.
#include <cstdint>

#include "tau/canopen/drive_state.hpp"

namespace tau::canopen {

enum class ResetPhase : std::uint8_t { kNone, kLow, kHigh };

/// What the step function remembers from one cycle to the next.
struct Cia402Memory {
  ResetPhase reset_phase = ResetPhase::kNone;
  std::uint32_t reset_cycles = 0;  ///< cycles with bit 7 high so far
  bool was_enabled = false;        ///< the last statusword was Operation enabled
};

struct Cia402Input {
  cia402::PowerState power = cia402::PowerState::kUnknown;  ///< decoded from the statusword
  Request request = Request::kDisable;
  std::int32_t position_actual_counts = 0;
  std::int32_t previous_target_counts = 0;  ///< what the last cycle sent
  std::int32_t caller_target_counts = 0;
  std::int32_t max_step_counts = 0;  ///< 0 = no limit
};

struct Cia402Output {
  std::uint16_t controlword = 0;
  std::int32_t target_counts = 0;
  bool target_limited = false;  ///< the step limit clamped the caller's target
  Cia402Memory memory{};        ///< for the next cycle
};

/// Cycles a fault reset keeps bit 7 high waiting for the drive to leave Fault.
inline constexpr std::uint32_t kResetCycles = 200;

// Defined here, inline: the cycle runs it for every drive every period, and out of line (the
// inputs and outputs through memory) it cost about 4 % of canopen_cycle_bench.
namespace detail {

/// The caller's target, moved at most `max_step_counts` from the previous one.
[[nodiscard]] inline std::int32_t limit_step(const Cia402Input& in, bool& limited) noexcept {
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

inline void enable(const Cia402Input& in, bool was_enabled, Cia402Output& out) noexcept {
  using cia402::PowerState;
  switch (in.power) {
    case PowerState::kSwitchOnDisabled: out.controlword = cia402::kCmdShutdown; break;
    case PowerState::kReadyToSwitchOn: out.controlword = cia402::kCmdSwitchOn; break;
    case PowerState::kSwitchedOn: out.controlword = cia402::kCmdEnableOperation; break;
    case PowerState::kOperationEnabled:
      out.controlword = cia402::kCmdEnableOperation;
      // The first cycle seen enabled, the drive still holds the seed: start from there.
      out.target_counts = was_enabled ? limit_step(in, out.target_limited) : in.previous_target_counts;
      break;
    default: out.controlword = cia402::kCmdDisableVoltage; break;  // Not ready, Quick stop active, Fault, unknown
  }
}

[[nodiscard]] inline std::uint16_t disable(cia402::PowerState p) noexcept {
  using cia402::PowerState;
  switch (p) {
    case PowerState::kOperationEnabled: return cia402::kCmdDisableOperation;
    case PowerState::kSwitchOnDisabled:
    case PowerState::kReadyToSwitchOn:
    case PowerState::kSwitchedOn: return cia402::kCmdShutdown;
    default: return cia402::kCmdDisableVoltage;
  }
}

}  // namespace detail

[[nodiscard]] inline Cia402Output cia402_step(const Cia402Input& in, const Cia402Memory& memory) noexcept {
  using cia402::PowerState;
  const bool in_fault = in.power == PowerState::kFault || in.power == PowerState::kFaultReactionActive;
  Cia402Output out;
  out.memory = memory;
  out.controlword = cia402::kCmdDisableVoltage;
  out.target_counts = in.position_actual_counts;  // seed: hold the actual position (no jump)

  Cia402Memory& m = out.memory;
  if (m.reset_phase == ResetPhase::kLow) {
    // bit 7 low for one cycle (Disable voltage), so the next one is a rising edge
    m.reset_phase = ResetPhase::kHigh;
    m.reset_cycles = 0;
  } else if (m.reset_phase == ResetPhase::kHigh) {
    if (in_fault && ++m.reset_cycles < kResetCycles) {
      out.controlword = cia402::kCmdFaultReset;
    } else {
      m.reset_phase = ResetPhase::kNone;  // left Fault (or gave up): bit 7 drops again below
    }
  }
  if (m.reset_phase == ResetPhase::kNone) {
    switch (in.request) {
      case Request::kEnable: detail::enable(in, memory.was_enabled, out); break;
      case Request::kDisable: out.controlword = detail::disable(in.power); break;
      case Request::kQuickStop:
        out.controlword = in_fault ? cia402::kCmdDisableVoltage : cia402::kCmdQuickStop;
        break;
      case Request::kDisableVoltage:
        out.controlword = cia402::kCmdDisableVoltage;
        break;
    }
  }
  m.was_enabled = in.power == PowerState::kOperationEnabled;
  return out;
}

}  // namespace tau::canopen
