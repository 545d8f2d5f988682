#pragma once
// Pure CANopen (CiA 301) and CiA 402 frame codecs over `struct can_frame` (linux/can.h).
//
// Everything here is noexcept, allocation-free and has no I/O, so both the master (controller)
// and the fake drive (slave side) use the same code: a slave decodes NMT/SYNC/RPDO/SDO requests
// and encodes TPDO/heartbeat/EMCY/SDO responses, the master the other way round.
//
// Conventions (see ../shared/design/canopen-reference.md §1, §2):
// - 11-bit identifiers of the predefined connection set, "base + node-ID", node-ID 1..127.
// - TPDO/RPDO are named from the drive's point of view: the master sends RPDOs (0x200 + n) and
//   receives TPDOs (0x180 + n). SDO requests go to 0x600 + n, responses come from 0x580 + n.
// - All multi-byte payloads are little-endian.
// - decode() returns false (and leaves `out` unspecified) when the frame is not that message:
//   wrong COB-ID, extended/RTR/error frame, wrong length, or an invalid command byte.
#include <linux/can.h>

#include <array>
#include <cstdint>
#include <string_view>

namespace tau::canopen {

// ---- COB-IDs -------------------------------------------------------------------------------
inline constexpr std::uint32_t kCobNmt = 0x000;
inline constexpr std::uint32_t kCobSync = 0x080;
inline constexpr std::uint32_t kCobEmcyBase = 0x080;
inline constexpr std::uint32_t kCobTime = 0x100;
inline constexpr std::uint32_t kCobTpdo1Base = 0x180;
inline constexpr std::uint32_t kCobRpdo1Base = 0x200;
inline constexpr std::uint32_t kCobTpdo2Base = 0x280;
inline constexpr std::uint32_t kCobRpdo2Base = 0x300;
inline constexpr std::uint32_t kCobTpdo3Base = 0x380;
inline constexpr std::uint32_t kCobRpdo3Base = 0x400;
inline constexpr std::uint32_t kCobTpdo4Base = 0x480;
inline constexpr std::uint32_t kCobRpdo4Base = 0x500;
inline constexpr std::uint32_t kCobSdoResponseBase = 0x580;  ///< server (drive) -> client
inline constexpr std::uint32_t kCobSdoRequestBase = 0x600;   ///< client (master) -> server
inline constexpr std::uint32_t kCobHeartbeatBase = 0x700;
inline constexpr std::uint8_t kMaxNodeId = 127;

/// Function of an 11-bit COB-ID in the predefined connection set.
enum class Function : std::uint8_t {
  kNmt,
  kSync,
  kEmcy,
  kTime,
  kTpdo1,
  kRpdo1,
  kTpdo2,
  kRpdo2,
  kTpdo3,
  kRpdo3,
  kTpdo4,
  kRpdo4,
  kSdoResponse,  ///< 0x580 + n, server -> client
  kSdoRequest,   ///< 0x600 + n, client -> server
  kHeartbeat,    ///< 0x700 + n, heartbeat and boot-up
  kUnknown,      ///< anything else, including extended, RTR and error frames
};

struct CobId {
  Function function = Function::kUnknown;
  std::uint8_t node = 0;  ///< 1..127 for per-node functions, 0 for NMT/SYNC/TIME/unknown
};

/// COB-ID of `function` for `node` (node ignored for NMT, SYNC, TIME). kUnknown -> 0xFFFFFFFF.
[[nodiscard]] std::uint32_t cob_id(Function function, std::uint8_t node) noexcept;
/// Classifies a received frame identifier (can_frame::can_id, flags included).
[[nodiscard]] CobId classify(canid_t can_id) noexcept;
[[nodiscard]] std::string_view to_string(Function function) noexcept;
[[nodiscard]] constexpr bool valid_node_id(unsigned node) noexcept {
  return node >= 1 && node <= kMaxNodeId;
}

// ---- NMT (0x000, DLC 2) ----------------------------------------------------------------------
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};

struct Nmt {
  NmtCommand command = NmtCommand::kStart;
  std::uint8_t node = 0;  ///< 0 = all nodes
};

void encode(const Nmt& msg, can_frame& frame) noexcept;
[[nodiscard]] bool decode(const can_frame& frame, Nmt& out) noexcept;
[[nodiscard]] std::string_view to_string(NmtCommand command) noexcept;

// ---- SYNC (0x080, DLC 0, or 1 with the counter when 0x1019 != 0) --------------------------------
struct Sync {
  bool has_counter = false;
  std::uint8_t counter = 0;  ///< 1..overflow (0x1019), only with has_counter
};

void encode(const Sync& msg, can_frame& frame) noexcept;
/// Accepts DLC 0 and 1 only (consumers reject other lengths, EMCY 0x8240).
[[nodiscard]] bool decode(const can_frame& frame, Sync& out) noexcept;

// ---- Heartbeat / boot-up (0x700 + n, DLC 1) -------------------------------------------------
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};

struct Heartbeat {
  std::uint8_t node = 0;
  NmtState state = NmtState::kBootUp;
};

void encode(const Heartbeat& msg, can_frame& frame) noexcept;
/// Rejects DLC != 1 and unknown state bytes.
[[nodiscard]] bool decode(const can_frame& frame, Heartbeat& out) noexcept;
[[nodiscard]] std::string_view to_string(NmtState state) noexcept;

// ---- EMCY (0x080 + n, DLC 8) ----------------------------------------------------------------
inline constexpr std::uint16_t kEmcyNoError = 0x0000;
inline constexpr std::uint16_t kEmcyGeneric = 0x1000;
inline constexpr std::uint16_t kEmcyCommunication = 0x8100;
inline constexpr std::uint16_t kEmcyCanOverrun = 0x8110;
inline constexpr std::uint16_t kEmcyCanPassive = 0x8120;
inline constexpr std::uint16_t kEmcyHeartbeat = 0x8130;
inline constexpr std::uint16_t kEmcyBusOffRecovered = 0x8140;
inline constexpr std::uint16_t kEmcyPdoLength = 0x8210;
inline constexpr std::uint16_t kEmcyPdoLengthExceeded = 0x8220;
inline constexpr std::uint16_t kEmcySyncLength = 0x8240;
inline constexpr std::uint16_t kEmcyRpdoTimeout = 0x8250;
inline constexpr std::uint16_t kEmcyFollowingError = 0x8611;

struct Emcy {
  std::uint8_t node = 0;
  std::uint16_t error_code = 0;     ///< 0x0000 = error reset / no error
  std::uint8_t error_register = 0;  ///< object 0x1001
  std::array<std::uint8_t, 5> manufacturer{};
};

void encode(const Emcy& msg, can_frame& frame) noexcept;
/// Requires DLC 8 (CiA 301); shorter EMCY frames are rejected as malformed.
[[nodiscard]] bool decode(const can_frame& frame, Emcy& out) noexcept;
/// Text for an emergency error code: exact for the codes above and the common CiA 402 ones,
/// otherwise the CiA 301 class ("current", "voltage", ...). Never empty.
[[nodiscard]] std::string_view emcy_code_text(std::uint16_t error_code) noexcept;

// ---- SDO, expedited (request 0x600 + n, response 0x580 + n, DLC 8) -----------------------------
enum class SdoKind : std::uint8_t {
  kDownloadRequest,   ///< client writes `value` (`size` bytes) to index/subindex
  kDownloadResponse,  ///< server confirms a download
  kUploadRequest,     ///< client reads index/subindex
  kUploadResponse,    ///< server answers with `value` (`size` bytes), expedited
  kUploadSegmented,   ///< server starts a segmented upload; `value` = size if indicated
  kDownloadSegmented,  ///< client starts a segmented download; `value` = size (indicated)
  kAbortByClient,     ///< abort on the request COB-ID, `value` = abort code
  kAbortByServer,     ///< abort on the response COB-ID, `value` = abort code
  kUnsupported,       ///< a well-formed SDO frame with a command this codec does not handle
};

struct Sdo {
  std::uint8_t node = 0;
  SdoKind kind = SdoKind::kUploadRequest;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 0;    ///< data bytes 1..4 (download request, upload response); else 0
  std::uint32_t value = 0;  ///< data (little-endian, zero-extended) or abort code
};

/// kUnsupported cannot be encoded (the frame is set to an abort 0x05040001 by the client).
void encode(const Sdo& msg, can_frame& frame) noexcept;
/// Decodes a frame on 0x580+n or 0x600+n with DLC 8. Expedited frames without the size bit
/// count as 4 bytes. Unknown command specifiers decode to kUnsupported (so a server can abort
/// with 0x05040001 naming index/subindex).
[[nodiscard]] bool decode(const can_frame& frame, Sdo& out) noexcept;

// ---- SDO, segmented upload (CiA 301: upload segment request ccs 3, response scs 0) ------------
/// One segment: a request (toggle; a download segment also carries data) or a response
/// (toggle; an upload segment response carries 1..7 data bytes and `last`). Segments carry no
/// index: they belong to the transfer in progress.
struct SdoSegment {
  std::uint8_t node = 0;
  bool toggle = false;
  bool last = false;
  std::uint8_t length = 0;  ///< data bytes of a response, 0..7
  std::array<std::uint8_t, 7> data{};
};

void encode_segment_request(const SdoSegment& msg, can_frame& frame) noexcept;
void encode_segment_response(const SdoSegment& msg, can_frame& frame) noexcept;
/// An upload segment request on 0x600+n (DLC 8, command 0x60/0x70).
[[nodiscard]] bool decode_segment_request(const can_frame& frame, SdoSegment& out) noexcept;
/// An upload segment response on 0x580+n (DLC 8, scs 0).
[[nodiscard]] bool decode_segment_response(const can_frame& frame, SdoSegment& out) noexcept;

// ---- SDO, segmented download (CiA 301: download segment request ccs 0, response scs 1) --------
/// The client's download segment (toggle, 1..7 data bytes, last) on 0x600+n.
void encode_download_segment(const SdoSegment& msg, can_frame& frame) noexcept;
/// The server's download segment response (toggle) on 0x580+n.
void encode_download_segment_response(const SdoSegment& msg, can_frame& frame) noexcept;
/// A download segment on 0x600+n (DLC 8, ccs 0).
[[nodiscard]] bool decode_download_segment(const can_frame& frame, SdoSegment& out) noexcept;
/// A download segment response on 0x580+n (DLC 8, command 0x20/0x30).
[[nodiscard]] bool decode_download_segment_response(const can_frame& frame, SdoSegment& out) noexcept;

inline constexpr std::uint32_t kSdoAbortToggle = 0x05030000;
inline constexpr std::uint32_t kSdoAbortTimeout = 0x05040000;
inline constexpr std::uint32_t kSdoAbortCommand = 0x05040001;
inline constexpr std::uint32_t kSdoAbortOutOfMemory = 0x05040005;
inline constexpr std::uint32_t kSdoAbortUnsupportedAccess = 0x06010000;
inline constexpr std::uint32_t kSdoAbortWriteOnly = 0x06010001;
inline constexpr std::uint32_t kSdoAbortReadOnly = 0x06010002;
inline constexpr std::uint32_t kSdoAbortNoObject = 0x06020000;
inline constexpr std::uint32_t kSdoAbortTypeMismatch = 0x06070010;
inline constexpr std::uint32_t kSdoAbortLengthTooHigh = 0x06070012;
inline constexpr std::uint32_t kSdoAbortLengthTooLow = 0x06070013;
inline constexpr std::uint32_t kSdoAbortNoSubindex = 0x06090011;
inline constexpr std::uint32_t kSdoAbortInvalidValue = 0x06090030;
inline constexpr std::uint32_t kSdoAbortValueTooHigh = 0x06090031;
inline constexpr std::uint32_t kSdoAbortValueTooLow = 0x06090032;
inline constexpr std::uint32_t kSdoAbortGeneral = 0x08000000;
inline constexpr std::uint32_t kSdoAbortDeviceState = 0x08000022;
inline constexpr std::uint32_t kSdoAbortNoData = 0x08000024;

/// Text for an SDO abort code (CiA 301 table); unknown codes give "unknown abort code".
[[nodiscard]] std::string_view sdo_abort_text(std::uint32_t abort_code) noexcept;

// ---- Default PDO mapping (transmission type 1, synchronous) --------------------------------------
/// RPDO1 (0x200 + n, 6 bytes): controlword 0x6040 (U16) + target position 0x607A (I32).
struct Rpdo1 {
  std::uint8_t node = 0;
  std::uint16_t controlword = 0;
  std::int32_t target_position = 0;  ///< drive counts
};
/// TPDO1 (0x180 + n, 6 bytes): statusword 0x6041 (U16) + position actual 0x6064 (I32).
struct Tpdo1 {
  std::uint8_t node = 0;
  std::uint16_t statusword = 0;
  std::int32_t position_actual = 0;  ///< drive counts
};
/// TPDO2 (0x280 + n, 8 bytes, every n-th SYNC): velocity actual 0x606C (I32, counts/s) +
/// following error actual 0x60F4 (I32, counts).
struct Tpdo2 {
  std::uint8_t node = 0;
  std::int32_t velocity_actual = 0;
  std::int32_t following_error_actual = 0;
};
inline constexpr std::uint8_t kRpdo1Length = 6;
inline constexpr std::uint8_t kTpdo1Length = 6;
inline constexpr std::uint8_t kTpdo2Length = 8;

void encode(const Rpdo1& msg, can_frame& frame) noexcept;
void encode(const Tpdo1& msg, can_frame& frame) noexcept;
void encode(const Tpdo2& msg, can_frame& frame) noexcept;
/// PDOs must have exactly the mapped length (a wrong length is EMCY 0x8210/0x8220 on a drive).
[[nodiscard]] bool decode(const can_frame& frame, Rpdo1& out) noexcept;
[[nodiscard]] bool decode(const can_frame& frame, Tpdo1& out) noexcept;
[[nodiscard]] bool decode(const can_frame& frame, Tpdo2& out) noexcept;

// ---- Little-endian helpers ------------------------------------------------------------------
[[nodiscard]] constexpr std::uint16_t get_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
[[nodiscard]] constexpr std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
constexpr void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v & 0xFF);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
constexpr void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF);
}

}  // namespace tau::canopen

namespace tau::cia402 {

// ---- Statusword 0x6041 ----------------------------------------------------------------------
inline constexpr std::uint16_t kSwReadyToSwitchOn = 1U << 0;
inline constexpr std::uint16_t kSwSwitchedOn = 1U << 1;
inline constexpr std::uint16_t kSwOperationEnabled = 1U << 2;
inline constexpr std::uint16_t kSwFault = 1U << 3;
inline constexpr std::uint16_t kSwVoltageEnabled = 1U << 4;
inline constexpr std::uint16_t kSwQuickStop = 1U << 5;  ///< active-low: 0 = quick stop active
inline constexpr std::uint16_t kSwSwitchOnDisabled = 1U << 6;
inline constexpr std::uint16_t kSwWarning = 1U << 7;
inline constexpr std::uint16_t kSwRemote = 1U << 9;
inline constexpr std::uint16_t kSwTargetReached = 1U << 10;  ///< not meaningful in CSP
inline constexpr std::uint16_t kSwInternalLimit = 1U << 11;
inline constexpr std::uint16_t kSwFollowingTarget = 1U << 12;  ///< CSP: drive follows 0x607A
inline constexpr std::uint16_t kSwFollowingError = 1U << 13;   ///< CSP: following error

enum class PowerState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  ///< a bit pattern outside the CiA 402 table
};

/// Power state from a statusword, masks 0x4F / 0x6F (reference §2.1).
[[nodiscard]] constexpr PowerState decode_power_state(std::uint16_t statusword) noexcept {
  switch (statusword & 0x4F) {
    case 0x00: return PowerState::kNotReadyToSwitchOn;
    case 0x40: return PowerState::kSwitchOnDisabled;
    case 0x0F: return PowerState::kFaultReactionActive;
    case 0x08: return PowerState::kFault;
    default: break;
  }
  switch (statusword & 0x6F) {
    case 0x21: return PowerState::kReadyToSwitchOn;
    case 0x23: return PowerState::kSwitchedOn;
    case 0x27: return PowerState::kOperationEnabled;
    case 0x07: return PowerState::kQuickStopActive;
    default: return PowerState::kUnknown;
  }
}

/// Canonical statusword bits 0..6 for a state (what a drive reports, bit 4 voltage excluded).
[[nodiscard]] constexpr std::uint16_t statusword_bits(PowerState state) noexcept {
  switch (state) {
    case PowerState::kNotReadyToSwitchOn: return 0x0000;
    case PowerState::kSwitchOnDisabled: return 0x0040;
    case PowerState::kReadyToSwitchOn: return 0x0021;
    case PowerState::kSwitchedOn: return 0x0023;
    case PowerState::kOperationEnabled: return 0x0027;
    case PowerState::kQuickStopActive: return 0x0007;
    case PowerState::kFaultReactionActive: return 0x000F;
    case PowerState::kFault: return 0x0008;
    case PowerState::kUnknown: break;
  }
  return 0x0000;
}

[[nodiscard]] std::string_view to_string(PowerState state) noexcept;

// ---- Controlword 0x6040 ---------------------------------------------------------------------
inline constexpr std::uint16_t kCwSwitchOn = 1U << 0;
inline constexpr std::uint16_t kCwEnableVoltage = 1U << 1;
inline constexpr std::uint16_t kCwQuickStop = 1U << 2;  ///< active-low: 0 = quick stop
inline constexpr std::uint16_t kCwEnableOperation = 1U << 3;
inline constexpr std::uint16_t kCwFaultReset = 1U << 7;  ///< acts on the rising edge
inline constexpr std::uint16_t kCwHalt = 1U << 8;

inline constexpr std::uint16_t kCmdShutdown = 0x0006;
inline constexpr std::uint16_t kCmdSwitchOn = 0x0007;
inline constexpr std::uint16_t kCmdEnableOperation = 0x000F;  ///< also "switch on + enable"
inline constexpr std::uint16_t kCmdDisableOperation = 0x0007;
inline constexpr std::uint16_t kCmdDisableVoltage = 0x0000;
inline constexpr std::uint16_t kCmdQuickStop = 0x0002;
inline constexpr std::uint16_t kCmdFaultReset = 0x0080;

/// Device-control command encoded in a controlword (bits 0-3; bit 7 handled separately as an
/// edge, see fault_reset_edge()).
enum class Command : std::uint8_t {
  kDisableVoltage,    ///< bit1 = 0
  kQuickStop,         ///< bit1 = 1, bit2 = 0
  kShutdown,          ///< x110
  kSwitchOn,          ///< 0111 (also "disable operation")
  kEnableOperation,   ///< 1111
};

[[nodiscard]] constexpr Command decode_command(std::uint16_t controlword) noexcept {
  if ((controlword & kCwEnableVoltage) == 0) return Command::kDisableVoltage;
  if ((controlword & kCwQuickStop) == 0) return Command::kQuickStop;
  if ((controlword & kCwSwitchOn) == 0) return Command::kShutdown;
  if ((controlword & kCwEnableOperation) == 0) return Command::kSwitchOn;
  return Command::kEnableOperation;
}

/// True when bit 7 rose between two consecutive controlwords (fault reset, transition 15).
[[nodiscard]] constexpr bool fault_reset_edge(std::uint16_t previous, std::uint16_t current) noexcept {
  return (previous & kCwFaultReset) == 0 && (current & kCwFaultReset) != 0;
}

[[nodiscard]] std::string_view to_string(Command command) noexcept;

// ---- Modes of operation 0x6060 / 0x6061 ----------------------------------------------------
inline constexpr std::int8_t kModeProfilePosition = 1;
inline constexpr std::int8_t kModeProfileVelocity = 3;
inline constexpr std::int8_t kModeHoming = 6;
inline constexpr std::int8_t kModeInterpolatedPosition = 7;
inline constexpr std::int8_t kModeCyclicSyncPosition = 8;
inline constexpr std::int8_t kModeCyclicSyncVelocity = 9;
inline constexpr std::int8_t kModeCyclicSyncTorque = 10;

}  // namespace tau::cia402
