#include "tau/canopen/frames.hpp"

#include <cstring>

namespace tau::canopen {
namespace {

struct FunctionRange {
  Function function;
  std::uint32_t base;
};

// Per-node functions in the predefined connection set, base + 1..127.
constexpr FunctionRange kPerNode[] = {
    {Function::kEmcy, kCobEmcyBase},        {Function::kTpdo1, kCobTpdo1Base},
    {Function::kRpdo1, kCobRpdo1Base},      {Function::kTpdo2, kCobTpdo2Base},
    {Function::kRpdo2, kCobRpdo2Base},      {Function::kTpdo3, kCobTpdo3Base},
    {Function::kRpdo3, kCobRpdo3Base},      {Function::kTpdo4, kCobTpdo4Base},
    {Function::kRpdo4, kCobRpdo4Base},      {Function::kSdoResponse, kCobSdoResponseBase},
    {Function::kSdoRequest, kCobSdoRequestBase}, {Function::kHeartbeat, kCobHeartbeatBase},
};

void start(can_frame& frame, std::uint32_t id, std::uint8_t len) noexcept {
  std::memset(&frame, 0, sizeof frame);
  frame.can_id = id;
  frame.len = len;
}

// A standard data frame (no EFF/RTR/ERR flag) with exactly this identifier.
bool is_sff(const can_frame& frame, std::uint32_t id) noexcept {
  return frame.can_id == id;
}

bool per_node(const can_frame& frame, std::uint32_t base, std::uint8_t& node) noexcept {
  if ((frame.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0) return false;
  const std::uint32_t id = frame.can_id & CAN_SFF_MASK;
  if (id <= base || id > base + kMaxNodeId) return false;
  node = static_cast<std::uint8_t>(id - base);
  return true;
}

}  // namespace

std::uint32_t cob_id(Function function, std::uint8_t node) noexcept {
  switch (function) {
    case Function::kNmt: return kCobNmt;
    case Function::kSync: return kCobSync;
    case Function::kTime: return kCobTime;
    case Function::kUnknown: return 0xFFFFFFFFU;
    default: break;
  }
  for (const FunctionRange& r : kPerNode) {
    if (r.function == function) return r.base + node;
  }
  return 0xFFFFFFFFU;
}

CobId classify(canid_t can_id) noexcept {
  if ((can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0) return {};
  const std::uint32_t id = can_id & CAN_SFF_MASK;
  if (id == kCobNmt) return {Function::kNmt, 0};
  if (id == kCobSync) return {Function::kSync, 0};
  if (id == kCobTime) return {Function::kTime, 0};
  for (const FunctionRange& r : kPerNode) {
    if (id > r.base && id <= r.base + kMaxNodeId) {
      return {r.function, static_cast<std::uint8_t>(id - r.base)};
    }
  }
  return {};
}

std::string_view to_string(Function function) noexcept {
  switch (function) {
    case Function::kNmt: return "NMT";
    case Function::kSync: return "SYNC";
    case Function::kEmcy: return "EMCY";
    case Function::kTime: return "TIME";
    case Function::kTpdo1: return "TPDO1";
    case Function::kRpdo1: return "RPDO1";
    case Function::kTpdo2: return "TPDO2";
    case Function::kRpdo2: return "RPDO2";
    case Function::kTpdo3: return "TPDO3";
    case Function::kRpdo3: return "RPDO3";
    case Function::kTpdo4: return "TPDO4";
    case Function::kRpdo4: return "RPDO4";
    case Function::kSdoResponse: return "SDO response";
    case Function::kSdoRequest: return "SDO request";
    case Function::kHeartbeat: return "heartbeat";
    case Function::kUnknown: break;
  }
  return "unknown";
}

// ---- NMT ------------------------------------------------------------------------------------
void encode(const Nmt& msg, can_frame& frame) noexcept {
  start(frame, kCobNmt, 2);
  frame.data[0] = static_cast<std::uint8_t>(msg.command);
  frame.data[1] = msg.node;
}

bool decode(const can_frame& frame, Nmt& out) noexcept {
  if (!is_sff(frame, kCobNmt) || frame.len != 2) return false;
  switch (frame.data[0]) {
    case 0x01: case 0x02: case 0x80: case 0x81: case 0x82: break;
    default: return false;
  }
  if (frame.data[1] > kMaxNodeId) return false;
  out.command = static_cast<NmtCommand>(frame.data[0]);
  out.node = frame.data[1];
  return true;
}

std::string_view to_string(NmtCommand command) noexcept {
  switch (command) {
    case NmtCommand::kStart: return "start remote node";
    case NmtCommand::kStop: return "stop remote node";
    case NmtCommand::kEnterPreOperational: return "enter pre-operational";
    case NmtCommand::kResetNode: return "reset node";
    case NmtCommand::kResetCommunication: return "reset communication";
  }
  return "unknown NMT command";
}

// ---- SYNC -----------------------------------------------------------------------------------
void encode(const Sync& msg, can_frame& frame) noexcept {
  start(frame, kCobSync, msg.has_counter ? 1 : 0);
  if (msg.has_counter) frame.data[0] = msg.counter;
}

bool decode(const can_frame& frame, Sync& out) noexcept {
  if (!is_sff(frame, kCobSync) || frame.len > 1) return false;
  out.has_counter = frame.len == 1;
  out.counter = out.has_counter ? frame.data[0] : 0;
  return true;
}

// ---- Heartbeat ------------------------------------------------------------------------------
void encode(const Heartbeat& msg, can_frame& frame) noexcept {
  start(frame, kCobHeartbeatBase + msg.node, 1);
  frame.data[0] = static_cast<std::uint8_t>(msg.state);
}

bool decode(const can_frame& frame, Heartbeat& out) noexcept {
  std::uint8_t node = 0;
  if (!per_node(frame, kCobHeartbeatBase, node) || frame.len != 1) return false;
  switch (frame.data[0]) {
    case 0x00: case 0x04: case 0x05: case 0x7F: break;
    default: return false;
  }
  out.node = node;
  out.state = static_cast<NmtState>(frame.data[0]);
  return true;
}

std::string_view to_string(NmtState state) noexcept {
  switch (state) {
    case NmtState::kBootUp: return "boot-up";
    case NmtState::kStopped: return "stopped";
    case NmtState::kOperational: return "operational";
    case NmtState::kPreOperational: return "pre-operational";
  }
  return "unknown NMT state";
}

// ---- EMCY -----------------------------------------------------------------------------------
void encode(const Emcy& msg, can_frame& frame) noexcept {
  start(frame, kCobEmcyBase + msg.node, 8);
  put_u16(frame.data, msg.error_code);
  frame.data[2] = msg.error_register;
  std::memcpy(frame.data + 3, msg.manufacturer.data(), msg.manufacturer.size());
}

bool decode(const can_frame& frame, Emcy& out) noexcept {
  std::uint8_t node = 0;
  if (!per_node(frame, kCobEmcyBase, node) || frame.len != 8) return false;
  out.node = node;
  out.error_code = get_u16(frame.data);
  out.error_register = frame.data[2];
  std::memcpy(out.manufacturer.data(), frame.data + 3, out.manufacturer.size());
  return true;
}

std::string_view emcy_code_text(std::uint16_t code) noexcept {
  switch (code) {
    case 0x0000: return "error reset or no error";
    case 0x1000: return "generic error";
    case 0x2310: return "continuous over-current";
    case 0x2320: return "short circuit at outputs";
    case 0x3210: return "DC link over-voltage";
    case 0x3220: return "DC link under-voltage";
    case 0x4210: return "excess temperature device";
    case 0x5530: return "EEPROM / data storage failure";
    case 0x6100: return "internal software error";
    case 0x7121: return "motor blocked";
    case 0x7305: return "incremental sensor 1 fault";
    case 0x8100: return "communication error (SYNC timeout)";
    case 0x8110: return "CAN overrun (objects lost)";
    case 0x8120: return "CAN in error passive mode";
    case 0x8130: return "life guard or heartbeat error";
    case 0x8140: return "recovered from bus-off";
    case 0x8150: return "CAN-ID collision";
    case 0x8210: return "PDO not processed due to length error";
    case 0x8220: return "PDO length exceeded";
    case 0x8240: return "unexpected SYNC data length";
    case 0x8250: return "RPDO timeout";
    case 0x8611: return "following error";
    case 0x8612: return "reference limit";
    case 0xFF00: return "device specific";
    default: break;
  }
  switch (code >> 12) {
    case 0x1: return "generic error";
    case 0x2: return "current error";
    case 0x3: return "voltage error";
    case 0x4: return "temperature error";
    case 0x5: return "device hardware error";
    case 0x6: return "device software error";
    case 0x7: return "additional modules error";
    case 0x8: return (code >> 8) == 0x81 ? "communication error"
                     : (code >> 8) == 0x82 ? "protocol error"
                     : (code >> 8) == 0x86 ? "control (positioning) error"
                                            : "monitoring error";
    case 0x9: return "external error";
    case 0xF: return (code >> 8) == 0xFF ? "device specific error" : "additional functions error";
    default: break;
  }
  return "unknown emergency code";
}

// ---- SDO ------------------------------------------------------------------------------------
void encode(const Sdo& msg, can_frame& frame) noexcept {
  const bool to_server = msg.kind == SdoKind::kDownloadRequest ||
                         msg.kind == SdoKind::kDownloadSegmented ||
                         msg.kind == SdoKind::kUploadRequest || msg.kind == SdoKind::kAbortByClient ||
                         msg.kind == SdoKind::kUnsupported;
  start(frame, (to_server ? kCobSdoRequestBase : kCobSdoResponseBase) + msg.node, 8);
  std::uint8_t size = msg.size;
  if (size < 1 || size > 4) size = 4;
  const std::uint8_t n = static_cast<std::uint8_t>((4 - size) << 2);
  std::uint32_t data = msg.value;
  switch (msg.kind) {
    case SdoKind::kDownloadRequest: frame.data[0] = static_cast<std::uint8_t>(0x23 | n); break;
    case SdoKind::kDownloadResponse: frame.data[0] = 0x60; data = 0; break;
    case SdoKind::kUploadRequest: frame.data[0] = 0x40; data = 0; break;
    case SdoKind::kUploadResponse: frame.data[0] = static_cast<std::uint8_t>(0x43 | n); break;
    case SdoKind::kUploadSegmented: frame.data[0] = 0x41; break;
    case SdoKind::kDownloadSegmented: frame.data[0] = 0x21; break;
    case SdoKind::kAbortByClient:
    case SdoKind::kAbortByServer: frame.data[0] = 0x80; break;
    case SdoKind::kUnsupported: frame.data[0] = 0x80; data = kSdoAbortCommand; break;
  }
  if (size < 4 && (msg.kind == SdoKind::kDownloadRequest || msg.kind == SdoKind::kUploadResponse)) {
    data &= (1U << (8 * size)) - 1U;
  }
  put_u16(frame.data + 1, msg.index);
  frame.data[3] = msg.subindex;
  put_u32(frame.data + 4, data);
}

bool decode(const can_frame& frame, Sdo& out) noexcept {
  std::uint8_t node = 0;
  bool request = false;
  if (per_node(frame, kCobSdoRequestBase, node)) {
    request = true;
  } else if (!per_node(frame, kCobSdoResponseBase, node)) {
    return false;
  }
  if (frame.len != 8) return false;
  const std::uint8_t cmd = frame.data[0];
  out.node = node;
  out.index = get_u16(frame.data + 1);
  out.subindex = frame.data[3];
  out.value = get_u32(frame.data + 4);
  out.size = 0;
  const std::uint8_t ccs = cmd >> 5;
  const bool expedited = (cmd & 0x02) != 0;
  const bool size_indicated = (cmd & 0x01) != 0;
  const std::uint8_t size =
      size_indicated ? static_cast<std::uint8_t>(4 - ((cmd >> 2) & 0x03)) : std::uint8_t{4};
  if (ccs == 4) {  // abort, both directions
    out.kind = request ? SdoKind::kAbortByClient : SdoKind::kAbortByServer;
    return true;
  }
  if (request) {
    if (ccs == 1 && expedited) {  // initiate download, expedited
      out.kind = SdoKind::kDownloadRequest;
      out.size = size;
    } else if (ccs == 1 && (cmd & 0x1F) == 0x01) {  // initiate download, segmented, size given
      out.kind = SdoKind::kDownloadSegmented;
    } else if (ccs == 2 && (cmd & 0x1F) == 0) {  // initiate upload
      out.kind = SdoKind::kUploadRequest;
      out.value = 0;
    } else {
      out.kind = SdoKind::kUnsupported;
    }
  } else {
    if (ccs == 3 && (cmd & 0x1F) == 0) {  // initiate download response
      out.kind = SdoKind::kDownloadResponse;
      out.value = 0;
    } else if (ccs == 2 && expedited) {  // initiate upload response, expedited
      out.kind = SdoKind::kUploadResponse;
      out.size = size;
    } else if (ccs == 2) {  // initiate upload response, segmented
      out.kind = SdoKind::kUploadSegmented;
      if (!size_indicated) out.value = 0;
    } else {
      out.kind = SdoKind::kUnsupported;
    }
  }
  if (out.size != 0 && out.size < 4) out.value &= (1U << (8 * out.size)) - 1U;
  return true;
}

// The segments that carry data (upload segment response scs 0, download segment ccs 0): command
// 000t nnnc (toggle, 7 - bytes used, last), then up to 7 bytes; and the ones that only carry
// the toggle (upload segment request ccs 3, download segment response scs 1).
namespace {

void encode_data_segment(const SdoSegment& msg, canid_t base, can_frame& frame) noexcept {
  start(frame, base + msg.node, 8);
  const std::uint8_t length = msg.length > 7 ? 7 : msg.length;
  frame.data[0] = static_cast<std::uint8_t>((msg.toggle ? 0x10 : 0x00) | ((7 - length) << 1) |
                                            (msg.last ? 0x01 : 0x00));
  for (std::uint8_t i = 0; i < length; ++i) frame.data[1 + i] = msg.data[i];
}

void encode_toggle_segment(const SdoSegment& msg, canid_t base, std::uint8_t command,
                           can_frame& frame) noexcept {
  start(frame, base + msg.node, 8);
  frame.data[0] = static_cast<std::uint8_t>(command | (msg.toggle ? 0x10 : 0x00));
}

bool decode_data_segment(const can_frame& frame, canid_t base, SdoSegment& out) noexcept {
  std::uint8_t node = 0;
  if (!per_node(frame, base, node) || frame.len != 8) return false;
  const std::uint8_t cmd = frame.data[0];
  if ((cmd >> 5) != 0) return false;  // specifier 0
  out = SdoSegment{};
  out.node = node;
  out.toggle = (cmd & 0x10) != 0;
  out.last = (cmd & 0x01) != 0;
  out.length = static_cast<std::uint8_t>(7 - ((cmd >> 1) & 0x07));
  for (std::uint8_t i = 0; i < out.length; ++i) out.data[i] = frame.data[1 + i];
  return true;
}

bool decode_toggle_segment(const can_frame& frame, canid_t base, std::uint8_t command,
                           SdoSegment& out) noexcept {
  std::uint8_t node = 0;
  if (!per_node(frame, base, node) || frame.len != 8) return false;
  if ((frame.data[0] & 0xEF) != command) return false;  // only the toggle bit may be set
  out = SdoSegment{};
  out.node = node;
  out.toggle = (frame.data[0] & 0x10) != 0;
  return true;
}

}  // namespace

void encode_segment_request(const SdoSegment& msg, can_frame& frame) noexcept {
  encode_toggle_segment(msg, kCobSdoRequestBase, 0x60, frame);  // ccs 3
}

void encode_segment_response(const SdoSegment& msg, can_frame& frame) noexcept {
  encode_data_segment(msg, kCobSdoResponseBase, frame);  // scs 0
}

bool decode_segment_request(const can_frame& frame, SdoSegment& out) noexcept {
  return decode_toggle_segment(frame, kCobSdoRequestBase, 0x60, out);
}

bool decode_segment_response(const can_frame& frame, SdoSegment& out) noexcept {
  return decode_data_segment(frame, kCobSdoResponseBase, out);
}

void encode_download_segment(const SdoSegment& msg, can_frame& frame) noexcept {
  encode_data_segment(msg, kCobSdoRequestBase, frame);  // ccs 0
}

void encode_download_segment_response(const SdoSegment& msg, can_frame& frame) noexcept {
  encode_toggle_segment(msg, kCobSdoResponseBase, 0x20, frame);  // scs 1
}

bool decode_download_segment(const can_frame& frame, SdoSegment& out) noexcept {
  return decode_data_segment(frame, kCobSdoRequestBase, out);
}

bool decode_download_segment_response(const can_frame& frame, SdoSegment& out) noexcept {
  return decode_toggle_segment(frame, kCobSdoResponseBase, 0x20, out);
}

std::string_view sdo_abort_text(std::uint32_t code) noexcept {
  switch (code) {
    case 0x05030000: return "toggle bit not altered";
    case 0x05040000: return "SDO protocol timed out";
    case 0x05040001: return "client/server command specifier not valid or unknown";
    case 0x05040002: return "invalid block size";
    case 0x05040003: return "invalid sequence number";
    case 0x05040004: return "CRC error";
    case 0x05040005: return "out of memory";
    case 0x06010000: return "unsupported access to an object";
    case 0x06010001: return "attempt to read a write only object";
    case 0x06010002: return "attempt to write a read only object";
    case 0x06020000: return "object does not exist in the object dictionary";
    case 0x06040041: return "object cannot be mapped to the PDO";
    case 0x06040042: return "number and length of objects to be mapped exceeds PDO length";
    case 0x06040043: return "general parameter incompatibility";
    case 0x06040047: return "general internal incompatibility in the device";
    case 0x06060000: return "access failed due to a hardware error";
    case 0x06070010: return "data type does not match, length of service parameter does not match";
    case 0x06070012: return "data type does not match, length of service parameter too high";
    case 0x06070013: return "data type does not match, length of service parameter too low";
    case 0x06090011: return "sub-index does not exist";
    case 0x06090030: return "invalid value for parameter (download only)";
    case 0x06090031: return "value of parameter written too high (download only)";
    case 0x06090032: return "value of parameter written too low (download only)";
    case 0x06090036: return "maximum value is less than minimum value";
    case 0x060A0023: return "resource not available: SDO connection";
    case 0x08000000: return "general error";
    case 0x08000020: return "data cannot be transferred or stored to the application";
    case 0x08000021: return "data cannot be transferred or stored because of local control";
    case 0x08000022: return "data cannot be transferred or stored because of the present device state";
    case 0x08000023: return "object dictionary dynamic generation fails or no object dictionary is present";
    case 0x08000024: return "no data available";
    default: break;
  }
  return "unknown abort code";
}

// ---- PDOs -----------------------------------------------------------------------------------
void encode(const Rpdo1& msg, can_frame& frame) noexcept {
  start(frame, kCobRpdo1Base + msg.node, kRpdo1Length);
  put_u16(frame.data, msg.controlword);
  put_u32(frame.data + 2, static_cast<std::uint32_t>(msg.target_position));
}

void encode(const Tpdo1& msg, can_frame& frame) noexcept {
  start(frame, kCobTpdo1Base + msg.node, kTpdo1Length);
  put_u16(frame.data, msg.statusword);
  put_u32(frame.data + 2, static_cast<std::uint32_t>(msg.position_actual));
}

void encode(const Tpdo2& msg, can_frame& frame) noexcept {
  start(frame, kCobTpdo2Base + msg.node, kTpdo2Length);
  put_u32(frame.data, static_cast<std::uint32_t>(msg.velocity_actual));
  put_u32(frame.data + 4, static_cast<std::uint32_t>(msg.following_error_actual));
}

bool decode(const can_frame& frame, Rpdo1& out) noexcept {
  std::uint8_t node = 0;
  if (!per_node(frame, kCobRpdo1Base, node) || frame.len != kRpdo1Length) return false;
  out.node = node;
  out.controlword = get_u16(frame.data);
  out.target_position = static_cast<std::int32_t>(get_u32(frame.data + 2));
  return true;
}

bool decode(const can_frame& frame, Tpdo1& out) noexcept {
  std::uint8_t node = 0;
  if (!per_node(frame, kCobTpdo1Base, node) || frame.len != kTpdo1Length) return false;
  out.node = node;
  out.statusword = get_u16(frame.data);
  out.position_actual = static_cast<std::int32_t>(get_u32(frame.data + 2));
  return true;
}

bool decode(const can_frame& frame, Tpdo2& out) noexcept {
  std::uint8_t node = 0;
  if (!per_node(frame, kCobTpdo2Base, node) || frame.len != kTpdo2Length) return false;
  out.node = node;
  out.velocity_actual = static_cast<std::int32_t>(get_u32(frame.data));
  out.following_error_actual = static_cast<std::int32_t>(get_u32(frame.data + 4));
  return true;
}

}  // namespace tau::canopen

namespace tau::cia402 {

std::string_view to_string(PowerState state) noexcept {
  switch (state) {
    case PowerState::kNotReadyToSwitchOn: return "Not ready to switch on";
    case PowerState::kSwitchOnDisabled: return "Switch on disabled";
    case PowerState::kReadyToSwitchOn: return "Ready to switch on";
    case PowerState::kSwitchedOn: return "Switched on";
    case PowerState::kOperationEnabled: return "Operation enabled";
    case PowerState::kQuickStopActive: return "Quick stop active";
    case PowerState::kFaultReactionActive: return "Fault reaction active";
    case PowerState::kFault: return "Fault";
    case PowerState::kUnknown: break;
  }
  return "unknown power state";
}

std::string_view to_string(Command command) noexcept {
  switch (command) {
    case Command::kDisableVoltage: return "Disable voltage";
    case Command::kQuickStop: return "Quick stop";
    case Command::kShutdown: return "Shutdown";
    case Command::kSwitchOn: return "Switch on";
    case Command::kEnableOperation: return "Enable operation";
  }
  return "unknown command";
}

}  // namespace tau::cia402
