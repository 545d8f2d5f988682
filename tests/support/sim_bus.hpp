#pragma once
// In-process fake channel, shared by the master's unit tests, the CanopenDriveBus test and the
// master fuzz target (include "support/sim_bus.hpp"; header-only over tau::canopen): frames the
// master sends go straight to small simulated CiA 402 drives (written here independently of the
// fake-drive library, as a cross-check), whose answers queue up for the master's next receive().
// Deterministic: no sockets, no threads, time only through tick(now_ns).
#include <linux/can.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <deque>
#include <map>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "tau/canopen/channel.hpp"
#include "tau/canopen/frames.hpp"
#include "tau/canopen/objects.hpp"

namespace tau::test {

using namespace tau::canopen;
namespace c402 = tau::cia402;

class SimDrive {
 public:
  explicit SimDrive(std::uint8_t node, std::int32_t position = 0) : node_(node), position_(position) {}

  // knobs for tests
  bool answers = true;                 ///< false: completely silent (no boot-up, no SDO)
  bool silent_pdo = false;             ///< no TPDOs
  bool heartbeat_on = true;            ///< produce heartbeats when 0x1017 != 0
  bool ignore_target = false;          ///< hold position, bit 12 = 0
  std::uint16_t abort_index = 0;       ///< SDO writes to this index are aborted with abort_code
  std::uint32_t abort_code = kSdoAbortInvalidValue;
  std::int8_t mode_display_override = 0;  ///< != 0: 0x6061 reads this
  std::uint16_t extra_status_bits = 0;    ///< OR-ed into the statusword (e.g. bit 13)
  bool log = true;                        ///< record controlwords/targets (allocates)
  // What the node says it is (read-only objects).
  std::uint32_t device_type = od::kDeviceTypeCia402Servo;
  std::uint32_t vendor_id = 0x00000A1D;
  std::uint32_t product_code = 0x00000402;
  std::uint32_t revision = 0x00010000;
  std::uint32_t supported_modes = 1U << 7;  ///< 0x6502: bit 7 CSP
  bool upload_without_size = false;         ///< expedited upload answers without the size bit
  int drop_sdo_requests = 0;                ///< ignore this many SDO requests (a lost frame)
  std::string device_name;                  ///< 0x1008 (uploaded segmented); empty = no object
  bool bad_toggle = false;                  ///< answer the second segment with the wrong toggle
  // Errors kept from before the boot (CiA 301): 0x1001 and the 0x1003 history, newest first.
  // While the register is set the node refuses NMT start; writing 0x1003:0 = 0 clears the
  // history and, unless error_persists, the register.
  std::uint8_t error_register = 0;
  std::vector<std::uint32_t> error_history;
  bool error_persists = false;  ///< the error is present, not only stored
  bool has_error_history = true;  ///< false: no 0x1003 object
  /// 0x1003:0 reports this many more than the history holds (a history cleared between the
  /// master's reads); a sub-index past the history is aborted with 0x08000024, no data.
  std::uint32_t error_count_extra = 0;
  /// An SDO write of 0x6040 takes effect at once. A quick stop from Operation enabled enters
  /// Quick stop active, which the next SDO read of 0x6041 finds ended in Switch on disabled (the
  /// ramp done, 0x605A 1..3); true: it holds there (0x605A 5..7) until disable voltage.
  bool quick_stop_holds = false;
  bool ignore_sdo_controlword = false;  ///< SDO writes of 0x6040 are taken but do nothing
  /// SDO writes of 0x60C2 are refused (0x08000022, device state) while the drive is enabled.

  // The identity objects answer from the knobs above (set them any time before start()).
  [[nodiscard]] bool identity_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& v) const {
    if (index == od::kDeviceType && sub == 0) v = device_type;
    else if (index == od::kIdentity && sub == 1) v = vendor_id;
    else if (index == od::kIdentity && sub == 2) v = product_code;
    else if (index == od::kIdentity && sub == 3) v = revision;
    else if (index == od::kSupportedDriveModes && sub == 0) v = supported_modes;
    else if (index == od::kErrorRegister && sub == 0) v = error_register;
    else if (index == od::kPreDefinedErrorField && has_error_history && sub == 0) v = static_cast<std::uint32_t>(error_history.size()) + error_count_extra;
    else if (index == od::kPreDefinedErrorField && has_error_history && sub <= error_history.size()) v = error_history[sub - 1U];
    else return false;
    return true;
  }
  std::uint64_t rpdo_length_errors = 0;  ///< RPDO1s whose length was not the mapping's
  bool bad_download_toggle = false;      ///< answer download segments with the wrong toggle
  /// What segmented downloads wrote, by (index, subindex).
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::string> downloaded;
  [[nodiscard]] std::uint32_t download_announced() const { return download_announced_; }
  [[nodiscard]] std::uint32_t last_rpdo_other() const { return last_rpdo_other_; }
  /// SDO requests received, in order: (download?, index, subindex).
  std::vector<std::tuple<bool, std::uint16_t, std::uint8_t>> sdo_log;

  std::uint8_t node() const { return node_; }
  std::int32_t position() const { return position_; }
  NmtState nmt() const { return nmt_; }
  c402::PowerState power() const { return power_; }
  const std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t>& od() const { return od_; }
  std::uint32_t od_value(std::uint16_t index, std::uint8_t sub) const {
    auto it = od_.find({index, sub});
    return it == od_.end() ? 0xDEADBEEF : it->second;
  }
  const std::vector<std::uint16_t>& controlwords() const { return controlwords_; }
  const std::vector<std::int32_t>& targets() const { return targets_; }
  std::uint64_t syncs() const { return syncs_; }
  std::uint64_t nmt_starts() const { return nmt_starts_; }

  void fault(std::uint16_t code, std::vector<can_frame>& out) {
    power_ = c402::PowerState::kFault;
    Emcy e{node_, code, 0x01, {}};
    can_frame f{};
    encode(e, f);
    out.push_back(f);
  }

  void reboot(std::vector<can_frame>& out) {
    od_.clear();
    nmt_ = NmtState::kPreOperational;
    power_ = c402::PowerState::kSwitchOnDisabled;
    can_frame f{};
    encode(Heartbeat{node_, NmtState::kBootUp}, f);
    out.push_back(f);
  }

  /// A frame the master sent: each protocol's handler in turn takes it or passes it on.
  void on_frame(const can_frame& f, std::vector<can_frame>& out) {
    if (!answers) return;
    if (on_nmt(f, out) || on_download_segment(f, out) || on_upload_segment_request(f, out) ||
        on_sdo_request(f, out) || on_rpdo1(f)) {
      return;
    }
    Sync sync{};
    if (decode(f, sync) && nmt_ == NmtState::kOperational) on_sync(out);
  }

  void tick(std::int64_t now_ns, std::vector<can_frame>& out) {
    if (!answers || !heartbeat_on) return;
    const std::uint32_t period_ms = od_value(od::kProducerHeartbeatTime, 0);
    if (period_ms == 0 || period_ms == 0xDEADBEEF) return;
    if (now_ns >= next_heartbeat_ns_) {
      can_frame f{};
      encode(Heartbeat{node_, nmt_}, f);
      out.push_back(f);
      next_heartbeat_ns_ = now_ns + static_cast<std::int64_t>(period_ms) * 1'000'000;
    }
  }

 private:
  // ---- on_frame's handlers: true when the frame was theirs ----

  bool on_nmt(const can_frame& f, std::vector<can_frame>& out) {
    Nmt nmt{};
    if (!decode(f, nmt)) return false;
    if (nmt.node != 0 && nmt.node != node_) return true;
    switch (nmt.command) {
      case NmtCommand::kResetCommunication:
      case NmtCommand::kResetNode: {
        nmt_ = NmtState::kPreOperational;
        if (power_ == c402::PowerState::kNotReadyToSwitchOn) power_ = c402::PowerState::kSwitchOnDisabled;
        can_frame b{};
        encode(Heartbeat{node_, NmtState::kBootUp}, b);
        out.push_back(b);
        if (error_register != 0 && !error_history.empty()) {  // the stored error, announced
          encode(Emcy{node_, static_cast<std::uint16_t>(error_history.front()), error_register, {}}, b);
          out.push_back(b);
        }
        break;
      }
      case NmtCommand::kStart:
        if (error_register != 0) break;  // a node in error stays pre-operational
        nmt_ = NmtState::kOperational;
        ++nmt_starts_;
        break;
      case NmtCommand::kStop: nmt_ = NmtState::kStopped; break;
      case NmtCommand::kEnterPreOperational: nmt_ = NmtState::kPreOperational; break;
    }
    return true;
  }

  // A segment of the segmented download in progress (begun by on_sdo_request).
  bool on_download_segment(const can_frame& f, std::vector<can_frame>& out) {
    SdoSegment seg{};
    if (!decode_download_segment(f, seg) || seg.node != node_ || download_index_ == 0) return false;
    if (log) sdo_log.emplace_back(true, download_index_, download_sub_);
    can_frame rf{};
    if (seg.toggle != download_toggle_) {
      encode(Sdo{node_, SdoKind::kAbortByServer, download_index_, download_sub_, 0, kSdoAbortToggle}, rf);
      download_index_ = 0;
    } else {
      download_.append(reinterpret_cast<const char*>(seg.data.data()), seg.length);  // NOLINT
      SdoSegment r{node_, bad_download_toggle ? !seg.toggle : seg.toggle};
      encode_download_segment_response(r, rf);
      download_toggle_ = !download_toggle_;
      if (seg.last) {
        downloaded[{download_index_, download_sub_}] = download_;
        download_index_ = 0;
      }
    }
    out.push_back(rf);
    return true;
  }

  // The next segment of the segmented upload of 0x1008 (begun by on_sdo_request).
  bool on_upload_segment_request(const can_frame& f, std::vector<can_frame>& out) {
    SdoSegment seg{};
    if (!decode_segment_request(f, seg) || seg.node != node_) return false;
    if (log) sdo_log.emplace_back(false, od::kDeviceName, 0);
    SdoSegment r{node_, seg.toggle};
    if (bad_toggle && segment_offset_ > 0) r.toggle = !seg.toggle;
    r.length = static_cast<std::uint8_t>(std::min<std::size_t>(7, device_name.size() - segment_offset_));
    for (std::uint8_t i = 0; i < r.length; ++i) {
      r.data[i] = static_cast<std::uint8_t>(device_name[segment_offset_ + i]);
    }
    segment_offset_ += r.length;
    r.last = segment_offset_ >= device_name.size();
    can_frame rf{};
    encode_segment_response(r, rf);
    out.push_back(rf);
    return true;
  }

  // An SDO initiate request: the upload of 0x1008 goes segmented, the rest expedited (or a
  // segmented download's initiate).
  bool on_sdo_request(const can_frame& f, std::vector<can_frame>& out) {
    Sdo sdo{};
    if (!decode(f, sdo) || sdo.node != node_) return false;
    if (sdo.kind == SdoKind::kUploadRequest && sdo.index == od::kDeviceName && !device_name.empty()) {
      begin_name_upload(sdo, out);
      return true;
    }
    if (sdo.kind != SdoKind::kDownloadRequest && sdo.kind != SdoKind::kUploadRequest &&
        sdo.kind != SdoKind::kDownloadSegmented) {
      return false;
    }
    if (log) sdo_log.emplace_back(sdo.kind == SdoKind::kDownloadRequest, sdo.index, sdo.subindex);
    if (drop_sdo_requests > 0) {
      --drop_sdo_requests;
      return true;
    }
    Sdo r{node_, SdoKind::kDownloadResponse, sdo.index, sdo.subindex, 0, 0};
    if (sdo.kind == SdoKind::kDownloadSegmented) {
      begin_download(sdo);
    } else if (sdo.kind == SdoKind::kDownloadRequest) {
      download(sdo, r);
    } else {
      upload(sdo, r);
    }
    can_frame rf{};
    encode(r, rf);
    if (upload_without_size && r.kind == SdoKind::kUploadResponse) {
      rf.data[0] = 0x42;  // expedited, size not indicated: all four bytes carry data
      if (r.size < 4) {
        for (std::size_t b = 4 + r.size; b < 8; ++b) rf.data[b] = 0xFF;  // junk past the object
      }
    }
    out.push_back(rf);
    return true;
  }

  void begin_name_upload(const Sdo& sdo, std::vector<can_frame>& out) {
    if (log) sdo_log.emplace_back(false, sdo.index, sdo.subindex);
    segment_offset_ = 0;
    can_frame rf{};
    encode(Sdo{node_, SdoKind::kUploadSegmented, sdo.index, 0, 0, static_cast<std::uint32_t>(device_name.size())},
           rf);
    out.push_back(rf);
  }

  void begin_download(const Sdo& sdo) {
    download_index_ = sdo.index;
    download_sub_ = sdo.subindex;
    download_announced_ = sdo.value;
    download_.clear();
    download_toggle_ = false;
  }

  // An expedited download: `r` is the download response, or the abort.
  void download(const Sdo& sdo, Sdo& r) {
    if (sdo.index == abort_index) {
      r.kind = SdoKind::kAbortByServer;
      r.value = abort_code;
    } else if (sdo.index == od::kPreDefinedErrorField && has_error_history) {
      if (sdo.subindex != 0 || sdo.value != 0) {
        r.kind = SdoKind::kAbortByServer;
        r.value = kSdoAbortInvalidValue;
      } else {
        error_history.clear();
        if (!error_persists) error_register = 0;
      }
    } else if (sdo.index == od::kInterpolationTimePeriod && enabled()) {
      r.kind = SdoKind::kAbortByServer;
      r.value = kSdoAbortDeviceState;
    } else {
      od_[{sdo.index, sdo.subindex}] = sdo.value;
      if (sdo.index == od::kControlword && sdo.subindex == 0 && !ignore_sdo_controlword) {
        apply(static_cast<std::uint16_t>(sdo.value));
      }
    }
  }

  // An expedited upload: `r` becomes the upload response, or the abort.
  void upload(const Sdo& sdo, Sdo& r) {
    r.kind = SdoKind::kUploadResponse;
    r.size = 4;
    if (sdo.index == od::kModesOfOperationDisplay) {
      r.size = 1;
      r.value = mode_display_override != 0 ? static_cast<std::uint8_t>(mode_display_override)
                                           : od_value(od::kModesOfOperation, 0) & 0xFF;
    } else if (sdo.index == od::kStatusword && sdo.subindex == 0) {
      if (power_ == c402::PowerState::kQuickStopActive && !quick_stop_holds) {
        power_ = c402::PowerState::kSwitchOnDisabled;
      }
      r.size = 2;
      r.value = c402::statusword_bits(power_) | c402::kSwVoltageEnabled | c402::kSwRemote;
    } else if (identity_object(sdo.index, sdo.subindex, r.value)) {
      // answered from the knobs
    } else if (sdo.index == od::kPreDefinedErrorField && has_error_history) {
      r.kind = SdoKind::kAbortByServer;  // past the count
      r.value = kSdoAbortNoData;
    } else if (auto it = od_.find({sdo.index, sdo.subindex}); it != od_.end()) {
      r.value = it->second;
    } else {
      r.kind = SdoKind::kAbortByServer;
      r.value = kSdoAbortNoObject;
    }
  }

  bool on_rpdo1(const can_frame& f) {
    if (f.can_id != kCobRpdo1Base + node_ || nmt_ != NmtState::kOperational) return false;
    // By the mapping written to 0x1600 (CiA 301: entries index << 16 | sub << 8 | bits), or
    // the default controlword + target.
    // (No allocation here: the master's allocation test counts the simulated bus too.)
    const std::uint32_t n = od_value(od::kRpdo1Mapping, 0);
    std::array<std::uint32_t, 8> entries{0x60400010U, 0x607A0020U};
    std::size_t count = 2;
    if (n != 0xDEADBEEF) {
      count = std::min<std::size_t>(n, entries.size());
      for (std::size_t e = 0; e < count; ++e) entries[e] = od_value(od::kRpdo1Mapping, static_cast<std::uint8_t>(e + 1));
    }
    unsigned at = 0;
    for (std::size_t e = 0; e < count; ++e) at += (entries[e] & 0xFFU) / 8U;
    if (f.len != at) {
      ++rpdo_length_errors;
      return true;
    }
    at = 0;
    for (std::size_t k = 0; k < count; ++k) {
      const std::uint32_t e = entries[k];
      std::uint32_t v = 0;
      for (unsigned b = 0; b < (e & 0xFFU) / 8U; ++b) v |= static_cast<std::uint32_t>(f.data[at + b]) << (8 * b);
      at += (e & 0xFFU) / 8U;
      if ((e >> 16) == od::kControlword) pending_cw_ = static_cast<std::uint16_t>(v);
      if ((e >> 16) == od::kTargetPosition) pending_target_ = static_cast<std::int32_t>(v);
      if ((e >> 16) != od::kControlword && (e >> 16) != od::kTargetPosition) last_rpdo_other_ = v;
    }
    have_pending_ = true;
    return true;
  }

  void on_sync(std::vector<can_frame>& out) {
    ++syncs_;
    if (have_pending_) {
      apply(pending_cw_);
      if (log) {
        controlwords_.push_back(pending_cw_);
        targets_.push_back(pending_target_);
      }
      if (power_ == c402::PowerState::kOperationEnabled && !ignore_target) position_ = pending_target_;
      have_pending_ = false;
    }
    if (silent_pdo) return;
    std::uint16_t sw = c402::statusword_bits(power_) | c402::kSwVoltageEnabled | c402::kSwRemote;
    if (power_ == c402::PowerState::kOperationEnabled && !ignore_target) sw |= c402::kSwFollowingTarget;
    sw |= extra_status_bits;
    can_frame f{};
    pack(od::kTpdo1Mapping, kCobTpdo1Base, sw, f);
    out.push_back(f);
    const std::uint32_t every = od_value(od::kTpdo2Communication, 2);
    if (every != 0xDEADBEEF && every != 0 && syncs_ % every == 0) {
      pack(od::kTpdo2Mapping, kCobTpdo2Base, sw, f);
      out.push_back(f);
    }
  }

  // A TPDO by the mapping written to the OD (the default one if none was written).
  void pack(std::uint16_t mapping, std::uint32_t base, std::uint16_t sw, can_frame& f) const {
    f = can_frame{};
    f.can_id = base + node_;
    std::uint32_t count = od_value(mapping, 0);
    std::array<std::uint32_t, 8> entries{};
    if (count == 0xDEADBEEF) {
      count = 2;
      entries = mapping == od::kTpdo1Mapping ? std::array<std::uint32_t, 8>{0x60410010, 0x60640020}
                                             : std::array<std::uint32_t, 8>{0x606C0020, 0x60F40020};
    } else {
      for (std::uint32_t i = 0; i < count && i < 8; ++i) entries[i] = od_value(mapping, static_cast<std::uint8_t>(i + 1));
    }
    unsigned at = 0;
    for (std::uint32_t i = 0; i < count && i < 8; ++i) {
      const std::uint16_t index = static_cast<std::uint16_t>(entries[i] >> 16);
      const unsigned bytes = (entries[i] & 0xFF) / 8;
      std::uint32_t v = 0;
      switch (index) {
        case 0x6041: v = sw; break;
        case 0x6064: v = static_cast<std::uint32_t>(position_); break;
        case 0x606C: v = static_cast<std::uint32_t>(velocity_); break;
        case 0x60F4: v = static_cast<std::uint32_t>(-56); break;
        case 0x6077: v = static_cast<std::uint32_t>(-321); break;
        case 0x6061: v = od_value(od::kModesOfOperation, 0); break;
        case 0x603F: v = 0x2310; break;
        default: break;
      }
      for (unsigned b = 0; b < bytes && at < 8; ++b) f.data[at++] = static_cast<std::uint8_t>(v >> (8 * b));
    }
    f.len = static_cast<std::uint8_t>(at);
  }

 public:
  std::int32_t velocity_ = 1234;

 private:

  [[nodiscard]] bool enabled() const {
    return power_ == c402::PowerState::kOperationEnabled || power_ == c402::PowerState::kQuickStopActive;
  }

  void apply(std::uint16_t cw) {
    using c402::Command;
    using P = c402::PowerState;
    if (c402::fault_reset_edge(prev_cw_, cw) && power_ == P::kFault) power_ = P::kSwitchOnDisabled;
    prev_cw_ = cw;
    if (power_ == P::kFault) return;
    switch (c402::decode_command(cw)) {
      case Command::kDisableVoltage: power_ = P::kSwitchOnDisabled; break;
      case Command::kQuickStop:
        power_ = (power_ == P::kOperationEnabled || power_ == P::kQuickStopActive) ? P::kQuickStopActive
                                                                                  : P::kSwitchOnDisabled;
        break;
      case Command::kShutdown:
        if (power_ == P::kSwitchOnDisabled || power_ == P::kSwitchedOn || power_ == P::kOperationEnabled ||
            power_ == P::kReadyToSwitchOn) {
          power_ = P::kReadyToSwitchOn;
        }
        break;
      case Command::kSwitchOn:
        if (power_ == P::kReadyToSwitchOn || power_ == P::kOperationEnabled) power_ = P::kSwitchedOn;
        break;
      case Command::kEnableOperation:
        if (power_ == P::kSwitchedOn) power_ = P::kOperationEnabled;
        break;
    }
  }

  std::uint8_t node_;
  std::int32_t position_;
  NmtState nmt_ = NmtState::kPreOperational;
  c402::PowerState power_ = c402::PowerState::kSwitchOnDisabled;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> od_;
  std::size_t segment_offset_ = 0;  ///< next byte of device_name to upload
  std::int64_t next_heartbeat_ns_ = 0;
  bool have_pending_ = false;
  bool download_toggle_ = false;
  std::uint8_t download_sub_ = 0;
  std::uint16_t download_index_ = 0;  ///< != 0: a segmented download in progress
  std::uint32_t download_announced_ = 0;
  std::string download_;
  std::uint32_t last_rpdo_other_ = 0xFFFFFFFFU;  ///< the last value of a mapped offset object
  std::uint16_t pending_cw_ = 0;
  std::int32_t pending_target_ = 0;
  std::uint16_t prev_cw_ = 0;
  std::uint64_t syncs_ = 0;
  std::uint64_t nmt_starts_ = 0;
  std::vector<std::uint16_t> controlwords_;
  std::vector<std::int32_t> targets_;
};

/// A Channel that connects the master to SimDrives in-process.
class SimBus final : public Channel {
 public:
  std::vector<SimDrive> drives;
  std::vector<can_frame> sent;     ///< everything the master sent, in order
  bool record = true;
  bool drop_tx = false;            ///< simulate a full TX queue
  std::size_t capacity_hint = 0;

  SimBus() { rx_.reserve(4096); }

  can::TxStatus send(const can_frame& frame) noexcept override {
    if (drop_tx) {
      ++stats_.tx_dropped;
      ++stats_.tx_consecutive_drops;
      return can::TxStatus::kDropped;
    }
    ++stats_.tx_frames;
    stats_.tx_consecutive_drops = 0;
    if (record) sent.push_back(frame);
    for (SimDrive& d : drives) d.on_frame(frame, rx_);
    return can::TxStatus::kSent;
  }
  can::RxStatus receive(can::RxFrame& out) noexcept override {
    if (head_ >= rx_.size()) {
      rx_.clear();
      head_ = 0;
      return can::RxStatus::kNone;
    }
    out.frame = rx_[head_++];
    out.timestamp_ns = 0;
    if ((out.frame.can_id & CAN_ERR_FLAG) == 0) return can::RxStatus::kData;
    // Like can::Endpoint: the channel follows the controller state.
    can::ErrorFrame e{};
    if (can::decode_error_frame(out.frame, e)) state_ = can::next_state(state_, e);
    return can::RxStatus::kError;
  }
  bool wait_readable(int) noexcept override { return head_ < rx_.size(); }
  const can::EndpointStats& stats() const noexcept override { return stats_; }
  can::ControllerState controller_state() const noexcept override { return state_; }

  /// Advance the drives' timers (heartbeats).
  void tick(std::int64_t now_ns) {
    for (SimDrive& d : drives) d.tick(now_ns, rx_);
  }
  /// Put a frame on the "bus" towards the master (foreign, malformed, error frames).
  void inject(const can_frame& f) { rx_.push_back(f); }
  std::vector<can_frame>& rx() { return rx_; }

 private:
  std::vector<can_frame> rx_;
  std::size_t head_ = 0;
  can::EndpointStats stats_{};
  can::ControllerState state_ = can::ControllerState::kErrorActive;
};

}  // namespace tau::test
