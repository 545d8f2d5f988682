#pragma once
// Object dictionary indices used by the CiA 402 CSP master and the fake drive (reference §1, §2.3).
#include <cstdint>

namespace tau::canopen::od {

// CiA 301 communication profile
inline constexpr std::uint16_t kDeviceType = 0x1000;         ///< U32; 0x00020192 = CiA 402 servo
inline constexpr std::uint16_t kErrorRegister = 0x1001;      ///< U8
inline constexpr std::uint16_t kPreDefinedErrorField = 0x1003;  ///< U32 array: sub0 count (write 0 clears), sub1 newest
inline constexpr std::uint16_t kSyncCobId = 0x1005;          ///< U32
inline constexpr std::uint16_t kCommunicationCyclePeriod = 0x1006;  ///< U32, us
inline constexpr std::uint16_t kSyncWindowLength = 0x1007;   ///< U32, us
inline constexpr std::uint16_t kEmcyCobId = 0x1014;          ///< U32
inline constexpr std::uint16_t kInhibitTimeEmcy = 0x1015;    ///< U16, 100 us
inline constexpr std::uint16_t kConsumerHeartbeatTime = 0x1016;  ///< U32 array: node<<16 | ms
inline constexpr std::uint16_t kProducerHeartbeatTime = 0x1017;  ///< U16, ms
inline constexpr std::uint16_t kDeviceName = 0x1008;        ///< VISIBLE_STRING
inline constexpr std::uint16_t kHardwareVersion = 0x1009;   ///< VISIBLE_STRING
inline constexpr std::uint16_t kSoftwareVersion = 0x100A;   ///< VISIBLE_STRING
inline constexpr std::uint16_t kIdentity = 0x1018;           ///< sub1 vendor, 2 product, 3 rev, 4 serial
inline constexpr std::uint16_t kSyncCounterOverflow = 0x1019;  ///< U8, 0 or 2..240
inline constexpr std::uint16_t kErrorBehaviour = 0x1029;     ///< U8 array
inline constexpr std::uint16_t kRpdo1Communication = 0x1400;
inline constexpr std::uint16_t kRpdo1Mapping = 0x1600;
inline constexpr std::uint16_t kTpdo1Communication = 0x1800;
inline constexpr std::uint16_t kTpdo2Communication = 0x1801;
inline constexpr std::uint16_t kTpdo1Mapping = 0x1A00;
inline constexpr std::uint16_t kTpdo2Mapping = 0x1A01;

// CiA 402 drive profile
inline constexpr std::uint16_t kAbortConnectionOption = 0x6007;  ///< I16: 0 none, 1 fault, 2 disable voltage, 3 quick stop
inline constexpr std::uint16_t kErrorCode = 0x603F;          ///< U16
inline constexpr std::uint16_t kControlword = 0x6040;        ///< U16
inline constexpr std::uint16_t kStatusword = 0x6041;         ///< U16
inline constexpr std::uint16_t kQuickStopOption = 0x605A;    ///< I16
inline constexpr std::uint16_t kFaultReactionOption = 0x605E;  ///< I16
inline constexpr std::uint16_t kModesOfOperation = 0x6060;   ///< I8, 8 = CSP
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;  ///< I8
inline constexpr std::uint16_t kPositionActual = 0x6064;     ///< I32, counts
inline constexpr std::uint16_t kFollowingErrorWindow = 0x6065;  ///< U32, counts; 0xFFFFFFFF = off
inline constexpr std::uint16_t kFollowingErrorTimeout = 0x6066;  ///< U16, ms
inline constexpr std::uint16_t kVelocityActual = 0x606C;     ///< I32, counts/s
inline constexpr std::uint16_t kTorqueActual = 0x6077;       ///< I16, per mille of rated torque
inline constexpr std::uint16_t kTargetPosition = 0x607A;     ///< I32, counts
inline constexpr std::uint16_t kSoftwarePositionLimit = 0x607D;  ///< sub1 min, sub2 max: I32, counts
inline constexpr std::uint16_t kVelocityOffset = 0x60B1;     ///< I32, counts/s (an RPDO may carry it)
inline constexpr std::uint16_t kTorqueOffset = 0x60B2;       ///< I16, per mille (an RPDO may carry it)
inline constexpr std::uint16_t kInterpolationTimePeriod = 0x60C2;  ///< sub1 U8 value, sub2 I8 exponent
inline constexpr std::uint16_t kFollowingErrorActual = 0x60F4;  ///< I32, counts
inline constexpr std::uint16_t kSupportedDriveModes = 0x6502;  ///< U32

inline constexpr std::uint32_t kDeviceTypeCia402Servo = 0x00020192;

/// The size in bytes of a CiA 301/402 object a drive's parameters commonly set (0x6065 U32,
/// 0x6081 U32, 0x608F:1 U32, 0x6073 U16, 0x605A I16...); 0 when it is not one of them (then
/// the drive's EDS or the entry itself must say).
[[nodiscard]] std::uint8_t profile_object_size(std::uint16_t index, std::uint8_t subindex) noexcept;

}  // namespace tau::canopen::od
