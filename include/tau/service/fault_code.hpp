#pragma once
// The fault code the cell sees (RobotState.fault_code, Event.code, Reply.fault_code): its layout
// is defined once, in the IDL (FAULT_* in idl/tau.idl); these are the same values for C++ code
// that does not include the generated types, tied to the IDL by static_asserts in
// controller/service/middleware.cpp. The loop's own codes are loop::LoopFault (loop/faults.hpp).
#include <cstdint>

namespace tau::service::fault_code {

inline constexpr std::uint32_t kNodeShift = 24;     ///< drive faults: node-ID in bits 24..31
inline constexpr std::uint32_t kCauseShift = 16;    ///< the CANopen fault's bit number, 16..23
inline constexpr std::uint32_t kEmcyMask = 0xFFFF;  ///< the drive's last EMCY code, 0..15
inline constexpr std::uint32_t kBus = 0xFF000000;   ///< a bus fault with no drive named

/// A drive fault: node-ID, the bit number of its canopen::FaultBit, its last EMCY code.
[[nodiscard]] constexpr std::uint32_t drive(std::uint32_t node_id, std::uint32_t cause_bit,
                                            std::uint32_t emcy_code) noexcept {
  return (node_id << kNodeShift) | ((cause_bit & 0xFF) << kCauseShift) | (emcy_code & kEmcyMask);
}

/// The drive a fault code names (1..127), or 0 (none, the bus, the loop's own).
[[nodiscard]] constexpr std::uint32_t node_of(std::uint32_t code) noexcept {
  const std::uint32_t node = code >> kNodeShift;
  return code != 0 && node >= 1 && node <= 127 ? node : 0;
}

static_assert(node_of(drive(3, 3, 0)) == 3);
static_assert(node_of(kBus) == 0 && node_of(0xF0000001) == 0 && node_of(0) == 0);

}  // namespace tau::service::fault_code
