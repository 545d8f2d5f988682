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
  const bool edge = cia402::fault_reset_edge(latched_cw_, cw);  // against the last applied one
  latched_cw_ = cw;
  od_.set(od::kControlword, 0, cw);
  if (power_ == PowerState::kFault) {
    if (edge && !fault_latched_) {  // transition 15
      following_error_ = false;
      fe_since_ns_ = -1;
      od_.set(od::kErrorCode, 0, 0);
      fault_register_ = 0;
      // Errors whose cause is gone are reset with the fault; a lost SYNC or heartbeat that is
      // still lost stays (and is reset when it comes back).
      std::uint8_t persisting = sync_timed_out_ ? kErrSyncTimeout : 0;
      if (std::any_of(consumers_.begin(), consumers_.end(),
                      [](const Consumer& c) { return c.timed_out; })) {
        persisting = static_cast<std::uint8_t>(persisting | kErrHeartbeat);
      }
      comm_errors_ &= persisting;
      update_error_register();
      set_power(PowerState::kSwitchOnDisabled, now_ns);
      send_emcy(co::kEmcyNoError, now_ns);
    }
    return;
  }
  if ((cw & cia402::kCwFaultReset) != 0) return;  // fault reset outside Fault: no command
  const Command cmd = cia402::decode_command(cw);
  const std::int16_t qs_option = static_cast<std::int16_t>(od_.i32(od::kQuickStopOption, 0));
  switch (power_) {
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
  if (state == power_) return;
  power_ = state;
  if (state == PowerState::kOperationEnabled) {
    hold_here(now_ns);  // no jump: the demand starts at the actual position
    latched_target_ = position_actual_counts();
    fe_since_ns_ = -1;
    internal_limit_ = false;
  }
  if (state == PowerState::kFaultReactionActive && motor_.at_rest()) power_ = PowerState::kFault;
}

void Drive::enter_fault(std::uint16_t code, std::int64_t now_ns) noexcept {
  od_.set(od::kErrorCode, 0, code);
  fault_register_ = static_cast<std::uint8_t>(fault_register_ | error_register_for(code));
  update_error_register();
  send_emcy(code, now_ns);
  if (power_ != PowerState::kFault) set_power(PowerState::kFaultReactionActive, now_ns);
}

void Drive::communication_error(std::uint8_t error, std::uint16_t code,
                                std::int64_t now_ns) noexcept {
  const bool faults =
      power_ == PowerState::kOperationEnabled && od_.i32(od::kAbortConnectionOption, 0) == 1;
  raise_error(error, code, !faults, now_ns);  // when it faults, enter_fault() sends the EMCY
  connection_lost(code, now_ns);
}

void Drive::raise_error(std::uint8_t error, std::uint16_t code, bool emcy,
                        std::int64_t now_ns) noexcept {
  const bool fresh = (comm_errors_ & error) == 0;
  comm_errors_ = static_cast<std::uint8_t>(comm_errors_ | error);
  update_error_register();
  if (fresh && emcy) send_emcy(code, now_ns);
}

void Drive::clear_error(std::uint8_t error, std::int64_t now_ns) noexcept {
  if ((comm_errors_ & error) == 0) return;
  if (power_ == PowerState::kFault || power_ == PowerState::kFaultReactionActive) {
    return;  // the occurrence lasts until fault reset
  }
  comm_errors_ = static_cast<std::uint8_t>(comm_errors_ & ~error);
  update_error_register();
  send_emcy(co::kEmcyNoError, now_ns);  // CiA 301 "error reset", with what remains in 0x1001
}

void Drive::update_error_register() noexcept {
  const std::uint8_t comm = comm_errors_ != 0 ? kErrorRegisterCommunication : 0;
  od_.set(od::kErrorRegister, 0, fault_register_ | stored_register_ | comm);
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
  if (power_ != PowerState::kOperationEnabled) return;  // 0x6007 acts on a powered drive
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
  return power_ == PowerState::kOperationEnabled && !inj_ignore_target_ &&
         od_.i32(od::kModesOfOperationDisplay, 0) == cia402::kModeCyclicSyncPosition;
}

std::int64_t Drive::interpolation_period_ns() const noexcept {
  const auto value = static_cast<double>(od_.u32(od::kInterpolationTimePeriod, 1));
  const auto exponent = od_.i32(od::kInterpolationTimePeriod, 2);
  const double period_s = value * std::pow(10.0, exponent);
  return static_cast<std::int64_t>(std::llround(period_s * 1e9));
}

double Drive::demand_at(std::int64_t t_ns) const noexcept {
  if (ramp_len_ns_ <= 0 || t_ns >= ramp_start_ns_ + ramp_len_ns_) return ramp_to_;
  if (t_ns <= ramp_start_ns_) return ramp_from_;
  const double s = static_cast<double>(t_ns - ramp_start_ns_) / static_cast<double>(ramp_len_ns_);
  return ramp_from_ + (ramp_to_ - ramp_from_) * s;
}

double Drive::demand_velocity_at(std::int64_t t_ns) const noexcept {
  if (ramp_len_ns_ <= 0 || t_ns < ramp_start_ns_ || t_ns >= ramp_start_ns_ + ramp_len_ns_) {
    return 0.0;
  }
  return (ramp_to_ - ramp_from_) * 1e9 / static_cast<double>(ramp_len_ns_);
}

void Drive::latch_target(std::int32_t target, std::int64_t now_ns) noexcept {
  od_.set(od::kTargetPosition, 0, static_cast<std::uint32_t>(target));
  // Software position limits 0x607D (active when min < max): the axis stops at the limit and
  // statusword bit 11 (internal limit active) says so.
  const std::int32_t lo = od_.i32(kSoftwarePositionLimit, 1);
  const std::int32_t hi = od_.i32(kSoftwarePositionLimit, 2);
  internal_limit_ = lo < hi && (target < lo || target > hi);
  if (internal_limit_) target = std::clamp(target, lo, hi);
  latched_target_ = target;
  if (!follows_target()) return;
  // CSP: interpolate from the present demand to the new target over one period (0x60C2).
  ramp_from_ = demand_at(now_ns);
  ramp_to_ = static_cast<double>(target);
  ramp_start_ns_ = now_ns;
  ramp_len_ns_ = interpolation_period_ns();
}

void Drive::hold_here(std::int64_t now_ns) noexcept {
  ramp_from_ = ramp_to_ = motor_.position_counts();
  ramp_start_ns_ = now_ns;
  ramp_len_ns_ = 0;
}

void Drive::advance_motor(std::int64_t now_ns) noexcept {
  const std::int64_t max_step = motor_.params().max_step_ns;
  while (motor_time_ns_ < now_ns) {
    const std::int64_t h = std::min(now_ns - motor_time_ns_, max_step);
    const std::int64_t t_end = motor_time_ns_ + h;
    if (power_ == PowerState::kOperationEnabled) {
      if (follows_target()) {
        motor_.step(demand_at(motor_time_ns_), demand_velocity_at(motor_time_ns_), h);
      } else {
        motor_.step(ramp_to_, 0.0, h);  // hold the demand it had
      }
    } else {
      motor_.brake(h);  // disabled, quick stop, fault reaction: brake at the limit
      hold_here(t_end);
    }
    motor_time_ns_ = t_end;
    if (motor_.at_rest()) {
      if (power_ == PowerState::kFaultReactionActive) {
        power_ = PowerState::kFault;  // 14
      } else if (power_ == PowerState::kQuickStopActive) {
        const auto qs_option = od_.i32(od::kQuickStopOption, 0);
        if (qs_option >= 0 && qs_option <= 4) power_ = PowerState::kSwitchOnDisabled;  // 12
      }
    }
  }
  if (motor_time_ns_ < now_ns) motor_time_ns_ = now_ns;
}

void Drive::check_following_error(std::int64_t now_ns) noexcept {
  if (!follows_target()) {
    fe_since_ns_ = -1;
    return;
  }
  const std::uint32_t window = od_.u32(od::kFollowingErrorWindow, 0);
  const double fe = std::abs(demand_at(now_ns) - motor_.position_counts());
  if (window == kFollowingErrorOff || fe <= static_cast<double>(window)) {
    fe_since_ns_ = -1;
    return;
  }
  if (fe_since_ns_ < 0) fe_since_ns_ = now_ns;
  const auto timeout_ns =
      static_cast<std::int64_t>(od_.u32(od::kFollowingErrorTimeout, 0)) * kNsPerMs;
  if (now_ns - fe_since_ns_ >= timeout_ns) {
    following_error_ = true;
    enter_fault(co::kEmcyFollowingError, now_ns);
  }
}

}  // namespace tau::fake
