// The fake drive's SDO server: expedited and segmented transfers, the object dictionary's
// write checks and what a write changes.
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
using namespace internal;  // this drive's own constants (drive_internal.hpp)

// ---- SDO server -----------------------------------------------------------------------------

const char* Drive::string_object(std::uint16_t index, std::uint8_t sub) const noexcept {
  if (sub != 0) return nullptr;
  switch (index) {
    case od::kDeviceName:
      return config_.identity.device_name.data();
    case od::kHardwareVersion:
      return config_.identity.hardware_version.data();
    case od::kSoftwareVersion:
      return config_.identity.software_version.data();
    case kLabelObject:
      return sdo_.label.data();
    default:
      return nullptr;
  }
}

// CiA 301 segmented upload, server side: each request (toggle t) gets the next up to 7 bytes
// with the same toggle; a wrong toggle aborts with 0x05030000.
void Drive::upload_segment(const can_frame& frame, std::int64_t now_ns) noexcept {
  co::SdoSegment req{};
  if (!co::decode_segment_request(frame, req)) {
    // ccs 3 with reserved bits set: counted as a request, so answered (CiA 301: command
    // specifier not valid), and a segmented upload in progress ends.
    send_sdo_abort(sdo_.upload.text != nullptr ? sdo_.upload.index : 0, 0, co::kSdoAbortCommand,
                   now_ns);
    sdo_.upload.text = nullptr;
    return;
  }
  if (sdo_.upload.text == nullptr) {
    send_sdo_abort(0, 0, co::kSdoAbortCommand, now_ns);  // no segmented transfer in progress
    return;
  }
  if (req.toggle != sdo_.upload.toggle) {
    send_sdo_abort(sdo_.upload.index, 0, co::kSdoAbortToggle, now_ns);
    sdo_.upload.text = nullptr;
    return;
  }
  co::SdoSegment r{config_.node_id, sdo_.upload.toggle};
  r.length =
      static_cast<std::uint8_t>(std::min<std::size_t>(7, sdo_.upload.length - sdo_.upload.offset));
  for (std::uint8_t i = 0; i < r.length; ++i) {
    r.data[i] = static_cast<std::uint8_t>(sdo_.upload.text[sdo_.upload.offset + i]);
  }
  sdo_.upload.offset += r.length;
  r.last = sdo_.upload.offset >= sdo_.upload.length;
  if (r.last) sdo_.upload.text = nullptr;
  sdo_.upload.toggle = !sdo_.upload.toggle;
  can_frame f{};
  co::encode_segment_response(r, f);
  send(f, now_ns);
}

// CiA 301 segmented download, server side (the label 0x2100 only): the initiate announced the
// size; each segment (toggle t, alternating from 0) is confirmed with t; the last one commits
// the text if the sizes agree.
void Drive::download_segment(const can_frame& frame, std::int64_t now_ns) noexcept {
  co::SdoSegment seg{};
  if (!co::decode_download_segment(frame, seg)) return;
  if (!sdo_.download.active) {
    send_sdo_abort(0, 0, co::kSdoAbortCommand, now_ns);  // no segmented download in progress
    return;
  }
  if (seg.toggle != sdo_.download.toggle) {
    sdo_.download.active = false;
    send_sdo_abort(kLabelObject, 0, co::kSdoAbortToggle, now_ns);
    return;
  }
  if (sdo_.download.length + seg.length > sdo_.download.announced) {
    sdo_.download.active = false;
    send_sdo_abort(kLabelObject, 0, co::kSdoAbortLengthTooHigh, now_ns);
    return;
  }
  for (std::uint8_t i = 0; i < seg.length; ++i) {
    sdo_.download.text[sdo_.download.length++] = static_cast<char>(seg.data[i]);
  }
  if (seg.last) {
    sdo_.download.active = false;
    if (sdo_.download.length != sdo_.download.announced) {
      send_sdo_abort(kLabelObject, 0, co::kSdoAbortLengthTooLow, now_ns);
      return;
    }
    sdo_.download.text[sdo_.download.length] = '\0';
    sdo_.label = sdo_.download.text;
  }
  can_frame f{};
  co::encode_download_segment_response(co::SdoSegment{config_.node_id, seg.toggle}, f);
  sdo_.download.toggle = !sdo_.download.toggle;
  send(f, now_ns);
}

void Drive::handle_sdo(const can_frame& frame, std::int64_t now_ns) noexcept {
  if (frame.len == 8 && (frame.data[0] >> 5) == 3) {  // upload segment request
    ++counters_.sdo_requests;
    upload_segment(frame, now_ns);
    return;
  }
  if (frame.len == 8 && (frame.data[0] >> 5) == 0) {  // download segment
    ++counters_.sdo_requests;
    download_segment(frame, now_ns);
    return;
  }
  co::Sdo req{};
  if (!co::decode(frame, req)) {
    ++counters_.malformed_received;
    return;
  }
  ++counters_.sdo_requests;
  if (req.kind != co::SdoKind::kAbortByClient) {  // a new request ends a segmented transfer
    sdo_.upload.text = nullptr;
    sdo_.download.active = false;
  }
  switch (req.kind) {
    case co::SdoKind::kDownloadSegmented:
      sdo_download_initiate_segmented(req, now_ns);
      return;
    case co::SdoKind::kUploadRequest:
      sdo_upload(req, now_ns);
      return;
    case co::SdoKind::kDownloadRequest:
      sdo_download(frame, req, now_ns);
      return;
    case co::SdoKind::kAbortByClient:
      sdo_.upload.text = nullptr;  // ends a segmented transfer; nothing else is in progress
      sdo_.download.active = false;
      return;
    default:
      send_sdo_abort(req.index, req.subindex, co::kSdoAbortCommand, now_ns);
      return;
  }
}

// Initiate of a segmented download: only the label 0x2100 takes one.
void Drive::sdo_download_initiate_segmented(const co::Sdo& req, std::int64_t now_ns) noexcept {
  if (req.index != kLabelObject || req.subindex != 0) {
    // Every other object of this drive is 1..4 bytes (or a read-only string).
    const bool exists = string_object(req.index, req.subindex) != nullptr ||
                        od_.find(req.index, req.subindex) != nullptr;
    send_sdo_abort(req.index, req.subindex,
                   !exists                                  ? co::kSdoAbortNoObject
                   : string_object(req.index, 0) != nullptr ? co::kSdoAbortReadOnly
                                                            : co::kSdoAbortLengthTooHigh,
                   now_ns);
    return;
  }
  if (req.value > kLabelBytes) {
    send_sdo_abort(req.index, 0, co::kSdoAbortLengthTooHigh, now_ns);
    return;
  }
  sdo_.download.active = true;
  sdo_.download.toggle = false;
  sdo_.download.length = 0;
  sdo_.download.announced = req.value;
  can_frame f{};
  co::encode(co::Sdo{config_.node_id, co::SdoKind::kDownloadResponse, req.index, 0, 0, 0}, f);
  send(f, now_ns);
}

// Initiate of an upload: a string (expedited up to 4 bytes, else segmented) or a table entry.
void Drive::sdo_upload(const co::Sdo& req, std::int64_t now_ns) noexcept {
  if (const char* text = string_object(req.index, req.subindex)) {
    sdo_upload_string(req, text, now_ns);
    return;
  }
  refresh_process_objects();
  const OdEntry* e = od_.find(req.index, req.subindex);
  if (e == nullptr) {
    send_sdo_abort(req.index, req.subindex,
                   od_.has_index(req.index) ? co::kSdoAbortNoSubindex : co::kSdoAbortNoObject,
                   now_ns);
    return;
  }
  if (req.index == kErrorHistory && req.subindex > od_.u32(kErrorHistory, 0)) {
    send_sdo_abort(req.index, req.subindex, co::kSdoAbortNoData, now_ns);  // past the count
    return;
  }
  can_frame f{};
  co::encode(co::Sdo{config_.node_id, co::SdoKind::kUploadResponse, req.index, req.subindex,
                     e->size_bytes, e->value},
             f);
  send(f, now_ns);
}

void Drive::sdo_upload_string(const co::Sdo& req, const char* text, std::int64_t now_ns) noexcept {
  const std::size_t length = std::strlen(text);
  can_frame f{};
  if (length >= 1 && length <= 4) {  // an empty string goes segmented: size 0, no data
    std::uint32_t v = 0;
    for (std::size_t i = 0; i < length; ++i) {
      v |= static_cast<std::uint32_t>(static_cast<std::uint8_t>(text[i])) << (8 * i);
    }
    co::encode(co::Sdo{config_.node_id, co::SdoKind::kUploadResponse, req.index, 0,
                       static_cast<std::uint8_t>(length), v},
               f);
  } else {
    sdo_.upload.text = text;
    sdo_.upload.index = req.index;
    sdo_.upload.offset = 0;
    sdo_.upload.length = length;
    sdo_.upload.toggle = false;
    co::encode(co::Sdo{config_.node_id, co::SdoKind::kUploadSegmented, req.index, 0, 0,
                       static_cast<std::uint32_t>(length)},
               f);
  }
  send(f, now_ns);
}

// Expedited download: the label (up to 4 bytes) or a table entry through sdo_write().
void Drive::sdo_download(const can_frame& frame, const co::Sdo& req, std::int64_t now_ns) noexcept {
  if (req.index == kLabelObject && req.subindex == 0) {  // a label of up to 4 bytes
    for (std::size_t i = 0; i < 4; ++i) sdo_.label[i] = static_cast<char>(req.value >> (8 * i));
    sdo_.label[req.size] = '\0';
    can_frame f{};
    co::encode(co::Sdo{config_.node_id, co::SdoKind::kDownloadResponse, req.index, 0, 0, 0}, f);
    send(f, now_ns);
    return;
  }
  const bool size_given = (frame.data[0] & 0x01U) != 0;
  const std::uint32_t abort =
      sdo_write(req.index, req.subindex, req.size, size_given, req.value, now_ns);
  if (abort != 0) {
    send_sdo_abort(req.index, req.subindex, abort, now_ns);
    return;
  }
  can_frame f{};
  co::encode(
      co::Sdo{config_.node_id, co::SdoKind::kDownloadResponse, req.index, req.subindex, 0, 0}, f);
  send(f, now_ns);
  after_write(req.index, req.subindex, now_ns);  // side effects after the confirmation
}

std::uint32_t Drive::sdo_write(std::uint16_t index, std::uint8_t sub, std::uint8_t size,
                               bool size_given, std::uint32_t value, std::int64_t now_ns) noexcept {
  OdEntry* e = od_.find(index, sub);
  if (e == nullptr) return od_.has_index(index) ? co::kSdoAbortNoSubindex : co::kSdoAbortNoObject;
  if (e->access == Access::kReadOnly) return co::kSdoAbortReadOnly;
  if (size_given && size != e->size_bytes) return co::kSdoAbortTypeMismatch;
  value = mask_to_size(value, e->size_bytes);
  if (const std::uint32_t abort = check_write(*e, value); abort != 0) return abort;
  if (index == od::kControlword) {  // takes effect at once (not PDO-latched)
    advance_motor(now_ns);
    apply_controlword(static_cast<std::uint16_t>(value), now_ns);
    return 0;
  }
  if (index == od::kTargetPosition) {  // like an RPDO: latched at the next SYNC
    if (nmt_.state == NmtState::kOperational || nmt_.state == NmtState::kPreOperational) {
      if (!pdo_.pending.valid) {
        pdo_.pending = PendingRpdo{};
        pdo_.pending.valid = true;
        pdo_.pending.record = TargetRecord{
            config_.node_id, sync_.count + 1, -1, now_ns, cia402_.latched_cw, 0, false};
      }
      pdo_.pending.has_target = true;  // merged with an RPDO waiting for the same SYNC
      pdo_.pending.target = static_cast<std::int32_t>(value);
      pdo_.pending.record.target_counts = pdo_.pending.target;
    }
  }
  e->value = value;
  return 0;
}

std::uint32_t Drive::check_write(const OdEntry& e, std::uint32_t value) const noexcept {
  const bool enabled = cia402_.power == PowerState::kOperationEnabled ||
                       cia402_.power == PowerState::kQuickStopActive;
  const auto as_i8 = static_cast<std::int8_t>(value & 0xFF);
  const auto as_i16 = static_cast<std::int16_t>(value & 0xFFFF);
  switch (e.index) {
    case od::kSyncCobId:
      return (value & 0x7FF) == co::kCobSync && (value & 0x40000000U) == 0
                 ? 0
                 : co::kSdoAbortInvalidValue;
    case od::kSyncCounterOverflow:
      if (od_.u32(od::kCommunicationCyclePeriod, 0) != 0) return co::kSdoAbortDeviceState;
      return value == 0 || (value >= 2 && value <= 240) ? 0 : co::kSdoAbortInvalidValue;
    case od::kErrorBehaviour:
      return value <= 2 ? 0 : co::kSdoAbortInvalidValue;
    case od::kConsumerHeartbeatTime:
      return (value & 0xFF000000U) == 0 ? 0 : co::kSdoAbortInvalidValue;
    case od::kAbortConnectionOption:
      return as_i16 >= 0 && as_i16 <= 3 ? 0 : co::kSdoAbortInvalidValue;
    case od::kQuickStopOption:
      switch (as_i16) {
        case 0:
        case 1:
        case 2:
        case 5:
        case 6:
          return 0;
        default:
          return co::kSdoAbortInvalidValue;
      }
    case kErrorHistory:  // CiA 301: only 0 may be written (clears the history)
      return value == 0 ? 0 : co::kSdoAbortInvalidValue;
    case od::kModesOfOperation:  // any PDS state, also Operation enabled (README)
      return valid_mode(as_i8) ? 0 : co::kSdoAbortInvalidValue;
    case od::kInterpolationTimePeriod:
      if (enabled) return co::kSdoAbortDeviceState;
      if (e.subindex == 1) return value >= 1 ? 0 : co::kSdoAbortValueTooLow;
      return as_i8 >= -6 && as_i8 <= -1 ? 0 : co::kSdoAbortInvalidValue;
    default:
      break;
  }
  if (is_pdo_communication(e.index) || is_pdo_mapping(e.index)) {
    if (nmt_.state == NmtState::kOperational) return co::kSdoAbortDeviceState;
    if (is_pdo_communication(e.index) && e.subindex == 1) {
      // Only the predefined identifier is supported; bit 31 disables the PDO.
      return (value & 0x7FF) == (e.default_value & 0x7FF) ? 0 : co::kSdoAbortInvalidValue;
    }
    if (is_pdo_communication(e.index) && e.subindex == 2) {
      if (e.index == od::kRpdo1Communication) {
        return value <= 240 || value >= 254 ? 0 : co::kSdoAbortInvalidValue;
      }
      return value >= 1 && value <= 240 ? 0 : co::kSdoAbortInvalidValue;
    }
    // Mapping, CiA 301 procedure: only while the PDO is disabled (COB-ID bit 31), entries only
    // while sub0 = 0 (CANopenNode refuses both with 0x06010000). An entry must name an
    // existing (0x06020000), mappable (0x06040041; an RPDO needs a writable object) whole
    // object; sub0 = n checks entries 1..n again and their total of at most 64 bits (0x06040042).
    if ((od_.u32(communication_of(e.index), 1) & kPdoInvalid) == 0) {
      return co::kSdoAbortUnsupportedAccess;
    }
    if (e.subindex == 0) return check_mapping_count(e.index, value);
    if (od_.u32(e.index, 0) != 0) return co::kSdoAbortUnsupportedAccess;
    return check_map_entry(value, e.index == od::kRpdo1Mapping);
  }
  return 0;
}

void Drive::after_write(std::uint16_t index, std::uint8_t sub, std::int64_t now_ns) noexcept {
  switch (index) {
    case od::kProducerHeartbeatTime: {
      // Writing 0x1017 sends a heartbeat at once (CANopenNode OD_write_1017).
      const auto period_ms = static_cast<std::int64_t>(od_.u32(index, 0));
      if (period_ms > 0) {
        send_heartbeat(now_ns);
        nmt_.next_heartbeat_ns = now_ns + period_ms * kNsPerMs;
      }
      break;
    }
    case od::kConsumerHeartbeatTime:
      load_consumers();
      break;
    case od::kModesOfOperation:
      set_mode(static_cast<std::int8_t>(od_.u32(od::kModesOfOperation, 0)), now_ns);
      break;
    case kErrorHistory:  // 0x1003:0 = 0: history and the stored errors are cleared
      clear_error_history();
      if (errors_.stored_present) {
        errors_.stored_present = false;
        errors_.stored_register = 0;
        update_error_register();
        send_emcy(co::kEmcyNoError, now_ns);
      }
      break;
    case od::kRpdo1Mapping:
    case od::kTpdo1Mapping:
    case od::kTpdo2Mapping:
      if (sub == 0) compile_maps();
      break;
    case od::kRpdo1Communication:
      if (sub == 1) compile_maps();
      break;
    case od::kTpdo1Communication:
      if (sub == 2) pdo_.tpdo1_countdown = 1;
      if (sub == 1) compile_maps();
      break;
    case od::kTpdo2Communication:
      if (sub == 2) pdo_.tpdo2_countdown = 1;
      if (sub == 1) compile_maps();
      break;
    default:
      break;
  }
}

void Drive::load_consumers() noexcept {
  for (std::size_t s = 1; s <= consumers_.size(); ++s) {
    const std::uint32_t v = od_.u32(od::kConsumerHeartbeatTime, static_cast<std::uint8_t>(s));
    Consumer& c = consumers_[s - 1];
    c = Consumer{};
    c.node = static_cast<std::uint8_t>((v >> 16) & 0xFF);
    c.timeout_ms = v & 0xFFFF;
  }
}

void Drive::refresh_process_objects() noexcept {
  od_.set(od::kStatusword, 0, statusword());
  od_.set(od::kPositionActual, 0, static_cast<std::uint32_t>(position_actual_counts()));
  od_.set(od::kVelocityActual, 0, static_cast<std::uint32_t>(velocity_actual_counts_per_s()));
  od_.set(od::kFollowingErrorActual, 0, static_cast<std::uint32_t>(following_error_counts()));
}

}  // namespace tau::fake
