#pragma once
// The fake drive's own constants and object-dictionary rules, shared by its source files
// (drive.cpp: NMT, PDOs, timers, output; sdo_server.cpp; cia402.cpp). Not a public header.
#include <cstdint>
#include <limits>

#include "tau/canopen/objects.hpp"
#include "tau/fake/drive.hpp"

namespace tau::fake::internal {

inline constexpr std::int64_t kNsPerMs = 1'000'000;
inline constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();
inline constexpr std::uint32_t kFollowingErrorOff = 0xFFFFFFFFU;
inline constexpr std::uint32_t kPdoInvalid = 0x80000000U;
inline constexpr std::uint16_t kEmcyNmtStop = canopen::kEmcyCommunication;
inline constexpr std::uint8_t kErrorRegisterCommunication = 0x11;  // generic + communication

// Objects of this drive that the master's object list (tau/canopen/objects.hpp) does not name.
inline constexpr std::uint16_t kErrorHistory = 0x1003;  // pre-defined error field, U32 array
inline constexpr std::uint16_t kMaxTorque = 0x6072;     // U16, per mille of rated torque
inline constexpr std::uint16_t kMaxCurrent = 0x6073;    // U16, per mille of rated current
inline constexpr std::uint16_t kSoftwarePositionLimit = 0x607D;  // sub1 min, sub2 max, I32 counts
inline constexpr std::uint16_t kProfileVelocity = 0x6081;        // U32, counts/s
inline constexpr std::uint16_t kProfileAcceleration = 0x6083;    // U32, counts/s^2
inline constexpr std::uint16_t kPositionEncoderResolution =
    0x608F;                                          // sub1 increments, sub2 motor revs
inline constexpr std::uint16_t kGearRatio = 0x6091;  // sub1 motor revs, sub2 shaft revs

inline constexpr std::uint8_t kMapEntries = 8;  // sub-indices 1..8 of every mapping object
inline constexpr std::uint32_t kMaxPdoBits = 64;
inline constexpr std::uint32_t kSdoAbortNotMappable = 0x06040041;
inline constexpr std::uint32_t kSdoAbortMappingLength = 0x06040042;

// Default mappings (object << 16 | subindex << 8 | bits).
inline constexpr std::uint32_t kMapControlword = 0x60400010;
inline constexpr std::uint32_t kMapTarget = 0x607A0020;
inline constexpr std::uint32_t kMapStatusword = 0x60410010;
inline constexpr std::uint32_t kMapPosition = 0x60640020;
inline constexpr std::uint32_t kMapVelocity = 0x606C0020;
inline constexpr std::uint32_t kMapFollowingError = 0x60F40020;

/// CiA 301 error register bits for an emergency error code.
inline std::uint8_t error_register_for(std::uint16_t code) noexcept {
  if (code == 0) return 0;
  std::uint8_t reg = 0x01;  // generic
  switch (code >> 12) {
    case 0x2:
      reg |= 0x02;
      break;  // current
    case 0x3:
      reg |= 0x04;
      break;  // voltage
    case 0x4:
      reg |= 0x08;
      break;  // temperature
    case 0x8:
      reg |= (code & 0x0F00) <= 0x0200 ? 0x10 : 0x20;  // 81xx/82xx communication, else profile
      break;
    case 0xF:
      reg |= 0x80;
      break;  // manufacturer (0xFFxx device specific)
    default:
      break;
  }
  return reg;
}

inline bool is_pdo_mapping(std::uint16_t index) noexcept {
  return index == canopen::od::kRpdo1Mapping || index == canopen::od::kTpdo1Mapping ||
         index == canopen::od::kTpdo2Mapping;
}
inline std::uint16_t communication_of(std::uint16_t mapping) noexcept {
  return mapping == canopen::od::kRpdo1Mapping   ? canopen::od::kRpdo1Communication
         : mapping == canopen::od::kTpdo1Mapping ? canopen::od::kTpdo1Communication
                                                 : canopen::od::kTpdo2Communication;
}
inline bool valid_mode(std::int8_t mode) noexcept {
  return mode == 0 || mode == cia402::kModeCyclicSyncPosition;
}
inline bool is_pdo_communication(std::uint16_t index) noexcept {
  return index == canopen::od::kRpdo1Communication || index == canopen::od::kTpdo1Communication ||
         index == canopen::od::kTpdo2Communication;
}

}  // namespace tau::fake::internal
