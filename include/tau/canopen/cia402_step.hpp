#pragma once
// One cycle of the CiA 402 power state machine for one drive in CSP, as a pure function: no
// I/O, no clock. From the power state (statusword), the request, the fault-reset phase and the positions it
// chooses the controlword and the target to send:
// - Enable walks Shutdown -> Switch on -> Enable operation with the target seeded to the actual
//   position (no jump); the caller's target is taken from the second cycle seen enabled, limited
//   to `max_step_counts` per cycle when > 0.
// - Quick stop sends Quick stop (Disable voltage from Fault); Disable walks down.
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

[[nodiscard]] Cia402Output cia402_step(const Cia402Input& in, const Cia402Memory& memory) noexcept;

}  // namespace tau::canopen
