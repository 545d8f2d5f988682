// The fake drive's CiA 402 state machine, errors and EMCY, and the motion it makes in cyclic
// synchronous position mode.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "drive_internal.hpp"
#include "tau/canopen/objects.hpp"
#include "tau/fake/drive.hpp"

namespace tau::fake {

namespace co = tau::canopen;
namespace od = tau::canopen::od;
using cia402::Command;
using namespace internal;  // this drive's own constants (drive_internal.hpp)

// ---- CiA 402 --------------------------------------------------------------------------------

void Drive::apply_controlword(std::uint16_t cw, std::int64_t now_ns) noexcept {
  const bool edge =
      cia402::fault_reset_edge(cia402_.latched_cw, cw);  // against the last applied one
  cia402_.latched_cw = cw;
  od_.set(od::kControlword, 0, cw);
  if (cia402_.power == PowerState::kFault) {
    if (edge && !cia402_.fault_latched) {  // transition 15
      cia402_.following_error = false;
      cia402_.fe_since_ns = -1;
      od_.set(od::kErrorCode, 0, 0);
      errors_.fault_register = 0;
      // Errors whose cause is gone are reset with the fault; a lost SYNC or heartbeat that is
      // still lost stays (and is reset when it comes back).
      std::uint8_t persisting = sync_.timed_out ? kErrSyncTimeout : 0;
      if (std::any_of(consumers_.begin(), consumers_.end(),
                      [](const Consumer& c) { return c.timed_out; })) {
        persisting = static_cast<std::uint8_t>(persisting | kErrHeartbeat);
      }
      errors_.comm &= persisting;
      update_error_register();
      set_power(PowerState::kSwitchOnDisabled, now_ns);
      send_emcy(co::kEmcyNoError, now_ns);
    }
    return;
  }
  if ((cw & cia402::kCwFaultReset) != 0) return;  // fault reset outside Fault: no command
  const Command cmd = cia402::decode_command(cw);
  const std::int16_t qs_option = static_cast<std::int16_t>(od_.i32(od::kQuickStopOption, 0));
  switch (cia402_.power) {
    case PowerState::kSwitchOnDisabled:
      if (cmd == Command::kShutdown) set_power(PowerState::kReadyToSwitchOn, now_ns);  // 2
      break;
    case PowerState::kReadyToSwitchOn:
      if (cmd == Command::kSwitchOn) {
        set_power(PowerState::kSwitchedOn, now_ns);  // 3
      } else if (cmd == Command::kEnableOperation) {
        set_power(PowerState::kOperationEnabled, now_ns);  // 3+4
      } else if (cmd == Command::kDisableVoltage || cmd == Command::kQuickStop) {
        set_power(PowerState::kSwitchOnDisabled, now_ns);  // 7
      }
      break;
    case PowerState::kSwitchedOn:
      if (cmd == Command::kEnableOperation) {
        set_power(PowerState::kOperationEnabled, now_ns);  // 4
      } else if (cmd == Command::kShutdown) {
        set_power(PowerState::kReadyToSwitchOn, now_ns);  // 6
      } else if (cmd == Command::kDisableVoltage || cmd == Command::kQuickStop) {
        set_power(PowerState::kSwitchOnDisabled, now_ns);  // 10
      }
      break;
    case PowerState::kOperationEnabled:
      if (cmd == Command::kSwitchOn) {
        set_power(PowerState::kSwitchedOn, now_ns);  // 5
      } else if (cmd == Command::kShutdown) {
        set_power(PowerState::kReadyToSwitchOn, now_ns);  // 8
      } else if (cmd == Command::kDisableVoltage) {
        set_power(PowerState::kSwitchOnDisabled, now_ns);  // 9
      } else if (cmd == Command::kQuickStop) {  // 11 (option 0: disable drive function at once)
        set_power(qs_option == 0 ? PowerState::kSwitchOnDisabled : PowerState::kQuickStopActive,
                  now_ns);
      }
      break;
    case PowerState::kQuickStopActive:
      if (cmd == Command::kDisableVoltage) {
        set_power(PowerState::kSwitchOnDisabled, now_ns);  // 12
      } else if (cmd == Command::kEnableOperation && qs_option >= 5) {
        set_power(PowerState::kOperationEnabled, now_ns);  // 16
      }
      break;
    default:
      break;
  }
}

void Drive::set_power(PowerState state, std::int64_t now_ns) noexcept {
  if (state == cia402_.power) return;
  // Safe torque off: no state with the power stage on (Switch on and Enable operation are not
  // honoured; Ready to switch on, the drive function off, is still reached).
  if (injected_.sto &&
      (state == PowerState::kSwitchedOn || state == PowerState::kOperationEnabled ||
       state == PowerState::kQuickStopActive)) {
    return;
  }
  cia402_.power = state;
  if (state == PowerState::kOperationEnabled) {
    hold_here(now_ns);  // no jump: the demand starts at the actual position
    cia402_.latched_target = position_actual_counts();
    cia402_.fe_since_ns = -1;
    cia402_.internal_limit = false;
  }
  if (state == PowerState::kFaultReactionActive && motor_.at_rest()) {
    cia402_.power = PowerState::kFault;
  }
}

// STO removes the power stage at once: the drive leaves Switched on / Operation enabled /
// Quick stop active for Switch on disabled, as KEB (COMBIVERT F6: "Switch on disabled is
// reached when ... the release at the safety module (STO) is not present", transitions 9, 10)
// and Lenze (i700: STO -> "Switch on disabled" with a warning, STO in statusword bit 15)
// document. No torque: the fake stops the axis where it is (its holding brake; a real axis
// coasts to rest).
void Drive::set_sto(bool active, std::int64_t now_ns) noexcept {
  if (active == injected_.sto) return;
  if (active && nmt_.online) {
    advance_motor(now_ns);
    motor_.set_position(motor_.position_counts());
    hold_here(now_ns);
  }
  injected_.sto = active;
  if (active &&
      (cia402_.power == PowerState::kSwitchedOn || cia402_.power == PowerState::kOperationEnabled ||
       cia402_.power == PowerState::kQuickStopActive)) {
    set_power(PowerState::kSwitchOnDisabled, now_ns);
  }
}

void Drive::enter_fault(std::uint16_t code, std::int64_t now_ns) noexcept {
  od_.set(od::kErrorCode, 0, code);
  errors_.fault_register =
      static_cast<std::uint8_t>(errors_.fault_register | error_register_for(code));
  update_error_register();
  send_emcy(code, now_ns);
  if (cia402_.power != PowerState::kFault) set_power(PowerState::kFaultReactionActive, now_ns);
}

void Drive::communication_error(std::uint8_t error, std::uint16_t code,
                                std::int64_t now_ns) noexcept {
  const bool faults =
      cia402_.power == PowerState::kOperationEnabled && od_.i32(od::kAbortConnectionOption, 0) == 1;
  raise_error(error, code, !faults, now_ns);  // when it faults, enter_fault() sends the EMCY
  connection_lost(code, now_ns);
}

void Drive::raise_error(std::uint8_t error, std::uint16_t code, bool emcy,
                        std::int64_t now_ns) noexcept {
  const bool fresh = (errors_.comm & error) == 0;
  errors_.comm = static_cast<std::uint8_t>(errors_.comm | error);
  update_error_register();
  if (fresh && emcy) send_emcy(code, now_ns);
}

void Drive::clear_error(std::uint8_t error, std::int64_t now_ns) noexcept {
  if ((errors_.comm & error) == 0) return;
  if (cia402_.power == PowerState::kFault || cia402_.power == PowerState::kFaultReactionActive) {
    return;  // the occurrence lasts until fault reset
  }
  errors_.comm = static_cast<std::uint8_t>(errors_.comm & ~error);
  update_error_register();
  send_emcy(co::kEmcyNoError, now_ns);  // CiA 301 "error reset", with what remains in 0x1001
}

void Drive::update_error_register() noexcept {
  const std::uint8_t comm = errors_.comm != 0 ? kErrorRegisterCommunication : 0;
  od_.set(od::kErrorRegister, 0, errors_.fault_register | errors_.stored_register | comm);
}

void Drive::push_error_history(std::uint16_t code) noexcept {
  const std::uint32_t n = od_.u32(kErrorHistory, 0);
  for (auto s = static_cast<std::uint8_t>(std::min<std::uint32_t>(n + 1, kErrorHistoryDepth));
       s > 1; --s) {
    od_.set(kErrorHistory, s, od_.u32(kErrorHistory, static_cast<std::uint8_t>(s - 1)));
  }
  od_.set(kErrorHistory, 1, code);  // bits 16..31 (manufacturer-specific information) = 0
  od_.set(kErrorHistory, 0, std::min<std::uint32_t>(n + 1, kErrorHistoryDepth));
}

void Drive::clear_error_history() noexcept {
  for (std::uint8_t s = 0; s <= kErrorHistoryDepth; ++s) od_.set(kErrorHistory, s, 0);
}

void Drive::connection_lost(std::uint16_t code, std::int64_t now_ns) noexcept {
  if (cia402_.power != PowerState::kOperationEnabled) return;  // 0x6007 acts on a powered drive
  switch (od_.i32(od::kAbortConnectionOption, 0)) {
    case 1:
      enter_fault(code, now_ns);
      break;
    case 2:
      set_power(PowerState::kSwitchOnDisabled, now_ns);
      break;
    case 3: {
      const auto qs_option = od_.i32(od::kQuickStopOption, 0);
      set_power(qs_option == 0 ? PowerState::kSwitchOnDisabled : PowerState::kQuickStopActive,
                now_ns);
      break;
    }
    default:
      break;
  }
}

bool Drive::follows_target() const noexcept {
  return cia402_.power == PowerState::kOperationEnabled && !injected_.ignore_target &&
         od_.i32(od::kModesOfOperationDisplay, 0) == cia402::kModeCyclicSyncPosition;
}

std::int64_t Drive::interpolation_period_ns() const noexcept {
  const auto value = static_cast<double>(od_.u32(od::kInterpolationTimePeriod, 1));
  const auto exponent = od_.i32(od::kInterpolationTimePeriod, 2);
  const double period_s = value * std::pow(10.0, exponent);
  return static_cast<std::int64_t>(std::llround(period_s * 1e9));
}

double Drive::Demand::at(std::int64_t t_ns) const noexcept {
  if (len_ns <= 0 || t_ns >= start_ns + len_ns) return to;
  if (t_ns <= start_ns) return from;
  const double s = static_cast<double>(t_ns - start_ns) / static_cast<double>(len_ns);
  return from + (to - from) * s;
}

double Drive::Demand::velocity_at(std::int64_t t_ns) const noexcept {
  if (len_ns <= 0 || t_ns < start_ns || t_ns >= start_ns + len_ns) return 0.0;
  return (to - from) * 1e9 / static_cast<double>(len_ns);
}

bool Drive::Demand::ramping() const noexcept {
  return len_ns > 0 && motor_time_ns < start_ns + len_ns;
}

void Drive::latch_target(std::int32_t target, std::int64_t now_ns) noexcept {
  od_.set(od::kTargetPosition, 0, static_cast<std::uint32_t>(target));
  // Software position limits 0x607D (active when min < max): the axis stops at the limit and
  // statusword bit 11 (internal limit active) says so.
  const std::int32_t lo = od_.i32(kSoftwarePositionLimit, 1);
  const std::int32_t hi = od_.i32(kSoftwarePositionLimit, 2);
  cia402_.internal_limit = lo < hi && (target < lo || target > hi);
  if (cia402_.internal_limit) target = std::clamp(target, lo, hi);
  cia402_.latched_target = target;
  if (!follows_target()) return;
  // CSP: interpolate from the present demand to the new target over one period (0x60C2).
  demand_.from = demand_.at(now_ns);
  demand_.to = static_cast<double>(target);
  demand_.start_ns = now_ns;
  demand_.len_ns = interpolation_period_ns();
}

void Drive::hold_here(std::int64_t now_ns) noexcept {
  demand_.from = demand_.to = motor_.position_counts();
  demand_.start_ns = now_ns;
  demand_.len_ns = 0;
}

void Drive::advance_motor(std::int64_t now_ns) noexcept {
  const std::int64_t max_step = motor_.params().max_step_ns;
  while (demand_.motor_time_ns < now_ns) {
    const std::int64_t h = std::min(now_ns - demand_.motor_time_ns, max_step);
    const std::int64_t t_end = demand_.motor_time_ns + h;
    if (cia402_.power == PowerState::kOperationEnabled) {
      if (follows_target()) {
        motor_.step(demand_.at(demand_.motor_time_ns), demand_.velocity_at(demand_.motor_time_ns),
                    h);
      } else {
        motor_.step(demand_.to, 0.0, h);  // hold the demand it had
      }
    } else {
      motor_.brake(h);  // disabled, quick stop, fault reaction: brake at the limit
      hold_here(t_end);
    }
    demand_.motor_time_ns = t_end;
    if (motor_.at_rest()) {
      if (cia402_.power == PowerState::kFaultReactionActive) {
        cia402_.power = PowerState::kFault;  // 14
      } else if (cia402_.power == PowerState::kQuickStopActive) {
        const auto qs_option = od_.i32(od::kQuickStopOption, 0);
        if (qs_option >= 0 && qs_option <= 4) cia402_.power = PowerState::kSwitchOnDisabled;  // 12
      }
    }
  }
  if (demand_.motor_time_ns < now_ns) demand_.motor_time_ns = now_ns;
}

void Drive::check_following_error(std::int64_t now_ns) noexcept {
  if (!follows_target()) {
    cia402_.fe_since_ns = -1;
    return;
  }
  const std::uint32_t window = od_.u32(od::kFollowingErrorWindow, 0);
  const double fe = std::abs(demand_.at(now_ns) - motor_.position_counts());
  if (window == kFollowingErrorOff || fe <= static_cast<double>(window)) {
    cia402_.fe_since_ns = -1;
    return;
  }
  if (cia402_.fe_since_ns < 0) cia402_.fe_since_ns = now_ns;
  const auto timeout_ns =
      static_cast<std::int64_t>(od_.u32(od::kFollowingErrorTimeout, 0)) * kNsPerMs;
  if (now_ns - cia402_.fe_since_ns >= timeout_ns) {
    cia402_.following_error = true;
    enter_fault(co::kEmcyFollowingError, now_ns);
  }
}

}  // namespace tau::fake
