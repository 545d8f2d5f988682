#include "tau/fake/drive.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "tau/canopen/objects.hpp"

namespace tau::fake {

namespace co = tau::canopen;
namespace od = tau::canopen::od;
using cia402::Command;

namespace {

constexpr std::int64_t kNsPerMs = 1'000'000;
constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();
constexpr std::uint32_t kFollowingErrorOff = 0xFFFFFFFFU;
constexpr std::uint32_t kPdoInvalid = 0x80000000U;
constexpr std::uint16_t kEmcyNmtStop = co::kEmcyCommunication;
constexpr std::uint8_t kErrorRegisterCommunication = 0x11;  // generic + communication

// Objects of this drive that the master's object list (tau/canopen/objects.hpp) does not name.
constexpr std::uint16_t kErrorHistory = 0x1003;               // pre-defined error field, U32 array
constexpr std::uint16_t kMaxTorque = 0x6072;                  // U16, per mille of rated torque
constexpr std::uint16_t kMaxCurrent = 0x6073;                 // U16, per mille of rated current
constexpr std::uint16_t kSoftwarePositionLimit = 0x607D;      // sub1 min, sub2 max, I32 counts
constexpr std::uint16_t kProfileVelocity = 0x6081;            // U32, counts/s
constexpr std::uint16_t kProfileAcceleration = 0x6083;        // U32, counts/s^2
constexpr std::uint16_t kPositionEncoderResolution = 0x608F;  // sub1 increments, sub2 motor revs
constexpr std::uint16_t kGearRatio = 0x6091;                  // sub1 motor revs, sub2 shaft revs

constexpr std::uint8_t kMapEntries = 8;  // sub-indices 1..8 of every mapping object
constexpr std::uint32_t kMaxPdoBits = 64;
constexpr std::uint32_t kSdoAbortNotMappable = 0x06040041;
constexpr std::uint32_t kSdoAbortMappingLength = 0x06040042;

// Default mappings (object << 16 | subindex << 8 | bits).
constexpr std::uint32_t kMapControlword = 0x60400010;
constexpr std::uint32_t kMapTarget = 0x607A0020;
constexpr std::uint32_t kMapStatusword = 0x60410010;
constexpr std::uint32_t kMapPosition = 0x60640020;
constexpr std::uint32_t kMapVelocity = 0x606C0020;
constexpr std::uint32_t kMapFollowingError = 0x60F40020;

/// CiA 301 error register bits for an emergency error code.
std::uint8_t error_register_for(std::uint16_t code) noexcept {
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

bool is_pdo_mapping(std::uint16_t index) noexcept {
  return index == od::kRpdo1Mapping || index == od::kTpdo1Mapping || index == od::kTpdo2Mapping;
}
std::uint16_t communication_of(std::uint16_t mapping) noexcept {
  return mapping == od::kRpdo1Mapping   ? od::kRpdo1Communication
         : mapping == od::kTpdo1Mapping ? od::kTpdo1Communication
                                        : od::kTpdo2Communication;
}
bool valid_mode(std::int8_t mode) noexcept {
  return mode == 0 || mode == tau::cia402::kModeCyclicSyncPosition;
}
bool is_pdo_communication(std::uint16_t index) noexcept {
  return index == od::kRpdo1Communication || index == od::kTpdo1Communication ||
         index == od::kTpdo2Communication;
}

}  // namespace

void validate(const DriveSpec& c) {
  if (!co::valid_node_id(c.node_id)) {
    throw std::invalid_argument("node ID " + std::to_string(c.node_id) + " is outside 1..127");
  }
  validate(c.motor);
  if (c.tpdo2_every_n_syncs < 1 || c.tpdo2_every_n_syncs > 240) {
    throw std::invalid_argument("TPDO2 rate 'every " + std::to_string(c.tpdo2_every_n_syncs) +
                                " SYNCs' is outside 1..240");
  }
  switch (c.abort_connection_option) {
    case 0:
    case 1:
    case 2:
    case 3:
      break;
    default:
      throw std::invalid_argument(
          "abort connection option (0x6007) " + std::to_string(c.abort_connection_option) +
          " is not one of 0 (none), 1 (fault), 2 (disable voltage), 3 (quick stop)");
  }
  switch (c.quick_stop_option) {
    case 0:
    case 1:
    case 2:
    case 5:
    case 6:
      break;
    default:
      throw std::invalid_argument("quick stop option (0x605A) " +
                                  std::to_string(c.quick_stop_option) +
                                  " is not one of 0, 1, 2, 5, 6");
  }
  if (c.boot_delay_ns < 0) throw std::invalid_argument("boot delay must not be negative");
  for (const auto* text :
       {&c.identity.device_name, &c.identity.hardware_version, &c.identity.software_version}) {
    if (std::memchr(text->data(), '\0', text->size()) == nullptr) {
      throw std::invalid_argument("device name and versions must be at most 63 characters");
    }
  }
}

Drive::Drive(const DriveSpec& config) : config_(config), motor_(config.motor) {
  validate(config_);
  if (config_.identity.serial_number == 0) config_.identity.serial_number = 1000U + config_.node_id;
  build_od();
  motor_.set_position(static_cast<double>(config_.initial_position_counts));
}

void Drive::build_od() {
  const std::uint8_t n = config_.node_id;
  const auto ro = Access::kReadOnly;
  const auto rw = Access::kReadWrite;
  // CiA 301 communication profile
  od_.add(od::kDeviceType, 0, 4, false, ro, od::kDeviceTypeCia402Servo);
  od_.add(od::kErrorRegister, 0, 1, false, ro, 0, true);
  od_.add(kErrorHistory, 0, 1, false, rw, 0);  // number of errors; writing 0 clears the history
  for (std::uint8_t s = 1; s <= kErrorHistoryDepth; ++s) od_.add(kErrorHistory, s, 4, false, ro, 0);
  od_.add(od::kSyncCobId, 0, 4, false, rw, co::kCobSync);
  od_.add(od::kCommunicationCyclePeriod, 0, 4, false, rw, 0);
  od_.add(od::kSyncWindowLength, 0, 4, false, rw, 0);
  od_.add(od::kEmcyCobId, 0, 4, false, ro, co::kCobEmcyBase + n);
  od_.add(od::kConsumerHeartbeatTime, 0, 1, false, ro,
          static_cast<std::uint32_t>(consumers_.size()));
  for (std::size_t s = 1; s <= consumers_.size(); ++s) {
    od_.add(od::kConsumerHeartbeatTime, static_cast<std::uint8_t>(s), 4, false, rw, 0);
  }
  od_.add(od::kProducerHeartbeatTime, 0, 2, false, rw, config_.heartbeat_period_ms);
  od_.add(od::kIdentity, 0, 1, false, ro, 4);
  od_.add(od::kIdentity, 1, 4, false, ro, config_.identity.vendor_id);
  od_.add(od::kIdentity, 2, 4, false, ro, config_.identity.product_code);
  od_.add(od::kIdentity, 3, 4, false, ro, config_.identity.revision);
  od_.add(od::kIdentity, 4, 4, false, ro, config_.identity.serial_number);
  od_.add(od::kSyncCounterOverflow, 0, 1, false, rw, 0);
  od_.add(od::kErrorBehaviour, 0, 1, false, ro, 1);
  od_.add(od::kErrorBehaviour, 1, 1, false, rw, 0);  // communication error -> Pre-operational
  // PDO communication and mapping (default set, synchronous)
  od_.add(od::kRpdo1Communication, 0, 1, false, ro, 2);
  od_.add(od::kRpdo1Communication, 1, 4, false, rw, co::kCobRpdo1Base + n);
  od_.add(od::kRpdo1Communication, 2, 1, false, rw, 1);
  const auto add_mapping = [&](std::uint16_t index, std::uint32_t first, std::uint32_t second) {
    od_.add(index, 0, 1, false, rw, 2);
    od_.add(index, 1, 4, false, rw, first);
    od_.add(index, 2, 4, false, rw, second);
    for (std::uint8_t s = 3; s <= kMapEntries; ++s) od_.add(index, s, 4, false, rw, 0);
  };
  add_mapping(od::kRpdo1Mapping, kMapControlword, kMapTarget);
  od_.add(od::kTpdo1Communication, 0, 1, false, ro, 2);
  od_.add(od::kTpdo1Communication, 1, 4, false, rw, co::kCobTpdo1Base + n);
  od_.add(od::kTpdo1Communication, 2, 1, false, rw, 1);
  od_.add(od::kTpdo2Communication, 0, 1, false, ro, 2);
  od_.add(od::kTpdo2Communication, 1, 4, false, rw, co::kCobTpdo2Base + n);
  od_.add(od::kTpdo2Communication, 2, 1, false, rw, config_.tpdo2_every_n_syncs);
  add_mapping(od::kTpdo1Mapping, kMapStatusword, kMapPosition);
  add_mapping(od::kTpdo2Mapping, kMapVelocity, kMapFollowingError);
  // CiA 402 drive profile
  od_.add(od::kAbortConnectionOption, 0, 2, true, rw,
          static_cast<std::uint16_t>(config_.abort_connection_option));
  od_.add(od::kErrorCode, 0, 2, false, ro, 0, true);
  od_.add(od::kControlword, 0, 2, false, rw, 0, true);
  od_.add(od::kStatusword, 0, 2, false, ro, 0, true);
  od_.add(od::kQuickStopOption, 0, 2, true, rw,
          static_cast<std::uint16_t>(config_.quick_stop_option));
  od_.add(od::kFaultReactionOption, 0, 2, true, rw, 2);
  od_.add(od::kModesOfOperation, 0, 1, true, rw, 0, true);
  od_.add(od::kModesOfOperationDisplay, 0, 1, true, ro, 0, true);
  od_.add(od::kPositionActual, 0, 4, true, ro, 0, true);
  od_.add(od::kFollowingErrorWindow, 0, 4, false, rw, config_.following_error_window_counts);
  od_.add(od::kFollowingErrorTimeout, 0, 2, false, rw, config_.following_error_timeout_ms);
  od_.add(od::kVelocityActual, 0, 4, true, ro, 0, true);
  od_.add(kMaxTorque, 0, 2, false, rw, 1000, true);
  od_.add(kMaxCurrent, 0, 2, false, rw, 1000, true);
  od_.add(od::kTargetPosition, 0, 4, true, rw, 0, true);
  od_.add(kSoftwarePositionLimit, 0, 1, false, ro, 2);
  od_.add(kSoftwarePositionLimit, 1, 4, true, rw, static_cast<std::uint32_t>(INT32_MIN));
  od_.add(kSoftwarePositionLimit, 2, 4, true, rw, static_cast<std::uint32_t>(INT32_MAX));
  od_.add(kProfileVelocity, 0, 4, false, rw, 0, true);
  od_.add(kProfileAcceleration, 0, 4, false, rw, 0, true);
  od_.add(kPositionEncoderResolution, 0, 1, false, ro, 2);
  od_.add(kPositionEncoderResolution, 1, 4, false, rw, 1U << 20);  // increments
  od_.add(kPositionEncoderResolution, 2, 4, false, rw, 1);         // per motor revolution
  od_.add(kGearRatio, 0, 1, false, ro, 2);
  od_.add(kGearRatio, 1, 4, false, rw, 1);  // motor revolutions
  od_.add(kGearRatio, 2, 4, false, rw, 1);  // per shaft revolution
  od_.add(od::kInterpolationTimePeriod, 0, 1, false, ro, 2);
  od_.add(od::kInterpolationTimePeriod, 1, 1, false, rw, 1);
  od_.add(od::kInterpolationTimePeriod, 2, 1, true, rw, static_cast<std::uint8_t>(-3));
  od_.add(od::kFollowingErrorActual, 0, 4, true, ro, 0, true);
  od_.add(od::kSupportedDriveModes, 0, 4, false, ro, 1U << 7);  // bit 7 = CSP
}

// ---- NMT life cycle -------------------------------------------------------------------------

void Drive::power_on(std::int64_t now_ns) noexcept {
  label_ = {};  // 0x2100 is not stored across power cycles
  download_active_ = false;
  online_ = true;
  booted_ = false;
  nmt_ = NmtState::kBootUp;
  power_ = PowerState::kNotReadyToSwitchOn;
  od_.reset_all();
  load_consumers();
  tx_count_ = 0;
  boot_at_ns_ = now_ns + config_.boot_delay_ns;
  motor_time_ns_ = now_ns;
  latched_cw_ = 0;
  following_error_ = false;
  fe_since_ns_ = -1;
  fault_register_ = 0;
  internal_limit_ = false;
  stored_errors_present_ = false;
  for (const std::uint16_t code : config_.stored_errors) {
    stored_errors_present_ = stored_errors_present_ || code != 0;
  }
  hold_here(now_ns);
  latched_target_ = position_actual_counts();
  if (config_.boot_delay_ns == 0) on_tick(now_ns);
}

void Drive::boot_up(std::int64_t now_ns) noexcept {
  booted_ = true;
  if (power_ == PowerState::kNotReadyToSwitchOn) set_power(PowerState::kSwitchOnDisabled, now_ns);
  sync_count_ = 0;
  last_sync_ns_ = -1;
  sync_timed_out_ = false;
  pending_.valid = false;
  comm_errors_ = 0;  // supervision restarts (consumers reloaded, no SYNC seen yet)
  tpdo1_countdown_ = 1;
  tpdo2_countdown_ = 1;
  compile_maps();
  clear_error_history();
  stored_register_ = 0;
  if (stored_errors_present_) {
    for (const std::uint16_t code : config_.stored_errors) {
      stored_register_ = static_cast<std::uint8_t>(stored_register_ | error_register_for(code));
    }
  }
  update_error_register();
  can_frame f{};
  co::encode(co::Heartbeat{config_.node_id, NmtState::kBootUp}, f);
  send(f, now_ns);
  ++counters_.boot_ups;
  nmt_ = NmtState::kPreOperational;
  if (stored_errors_present_) {  // one EMCY per stored error, oldest first: 0x1003 sub1 = newest
    for (const std::uint16_t code : config_.stored_errors) {
      if (code != 0) send_emcy(code, now_ns);
    }
  }
  const std::uint16_t period_ms =
      static_cast<std::uint16_t>(od_.u32(od::kProducerHeartbeatTime, 0));
  next_heartbeat_ns_ = now_ns + period_ms * kNsPerMs;
}

void Drive::reset_communication(std::int64_t now_ns) noexcept {
  if (power_ == PowerState::kOperationEnabled) connection_lost(co::kEmcyCommunication, now_ns);
  od_.reset_communication();
  load_consumers();
  boot_up(now_ns);
}

void Drive::reset_node(std::int64_t now_ns) noexcept {
  advance_motor(now_ns);
  od_.reset_all();
  load_consumers();
  latched_cw_ = 0;
  following_error_ = false;
  fault_latched_ = false;
  fe_since_ns_ = -1;
  fault_register_ = 0;
  internal_limit_ = false;
  power_ = PowerState::kNotReadyToSwitchOn;
  hold_here(now_ns);
  latched_target_ = position_actual_counts();
  boot_up(now_ns);
}

void Drive::set_nmt(NmtState state, std::int64_t now_ns) noexcept {
  if (state == nmt_) return;
  if (state == NmtState::kStopped && power_ == PowerState::kOperationEnabled) {
    connection_lost(kEmcyNmtStop, now_ns);
  }
  nmt_ = state;
  if (state != NmtState::kOperational) pending_.valid = false;
}

// ---- frame input ----------------------------------------------------------------------------

void Drive::on_frame(const can_frame& frame, std::int64_t now_ns) noexcept {
  if (!online_ || !booted_) return;
  ++counters_.frames_received;
  const co::CobId id = co::classify(frame.can_id);
  switch (id.function) {
    case co::Function::kNmt:
      handle_nmt(frame, now_ns);
      break;
    case co::Function::kSync:
      if (nmt_ == NmtState::kStopped) {
        ++counters_.frames_ignored;
      } else {
        handle_sync(frame, now_ns);
      }
      break;
    case co::Function::kRpdo1:
      if (id.node == config_.node_id) {
        handle_rpdo1(frame, now_ns);
      } else {
        ++counters_.frames_ignored;
      }
      break;
    case co::Function::kSdoRequest:
      if (id.node == config_.node_id && nmt_ != NmtState::kStopped) {
        handle_sdo(frame, now_ns);
      } else {
        ++counters_.frames_ignored;
      }
      break;
    case co::Function::kHeartbeat:
      handle_heartbeat(frame, now_ns);
      break;
    default:
      ++counters_.frames_ignored;
      break;
  }
  on_tick(now_ns);
}

void Drive::handle_nmt(const can_frame& frame, std::int64_t now_ns) noexcept {
  co::Nmt nmt{};
  if (!co::decode(frame, nmt)) {
    ++counters_.malformed_received;
    return;
  }
  if (nmt.node != 0 && nmt.node != config_.node_id) {
    ++counters_.frames_ignored;
    return;
  }
  switch (nmt.command) {
    case co::NmtCommand::kStart:
      if (stored_errors_present_) {  // as real devices do: no Operational with a stored error
        ++counters_.nmt_start_refused;
        break;
      }
      set_nmt(NmtState::kOperational, now_ns);
      break;
    case co::NmtCommand::kStop:
      set_nmt(NmtState::kStopped, now_ns);
      break;
    case co::NmtCommand::kEnterPreOperational:
      set_nmt(NmtState::kPreOperational, now_ns);
      break;
    case co::NmtCommand::kResetNode:
      reset_node(now_ns);
      break;
    case co::NmtCommand::kResetCommunication:
      reset_communication(now_ns);
      break;
  }
}

void Drive::handle_heartbeat(const can_frame& frame, std::int64_t now_ns) noexcept {
  co::Heartbeat hb{};
  if (!co::decode(frame, hb)) {
    ++counters_.malformed_received;
    return;
  }
  bool watched = false;
  for (Consumer& c : consumers_) {
    if (c.node == 0 || c.timeout_ms == 0 || c.node != hb.node) continue;
    watched = true;
    if (hb.state == NmtState::kBootUp) {
      c.active = false;  // remote reset: monitoring restarts with the next heartbeat
      continue;
    }
    const bool was_lost = c.timed_out;
    c.active = true;
    c.timed_out = false;
    c.last_ns = now_ns;
    if (was_lost && std::none_of(consumers_.begin(), consumers_.end(),
                                 [](const Consumer& k) { return k.timed_out; })) {
      clear_error(kErrHeartbeat, now_ns);
    }
  }
  if (!watched) ++counters_.frames_ignored;
}

void Drive::handle_sync(const can_frame& frame, std::int64_t now_ns) noexcept {
  co::Sync sync{};
  const bool want_counter = od_.u32(od::kSyncCounterOverflow, 0) != 0;
  if (!co::decode(frame, sync) || sync.has_counter != want_counter) {
    ++counters_.malformed_received;
    raise_error(kErrSyncLength, co::kEmcySyncLength, true, now_ns);  // once per occurrence
    return;
  }
  clear_error(kErrSyncLength, now_ns);
  advance_motor(now_ns);
  ++sync_count_;
  ++counters_.syncs;
  last_sync_ns_ = now_ns;
  if (sync_timed_out_) {
    sync_timed_out_ = false;
    clear_error(kErrSyncTimeout, now_ns);  // stays set in Fault: one EMCY per occurrence
  }
  check_following_error(now_ns);

  if (pending_.valid) {
    pending_.valid = false;
    pending_.record.sync_count = sync_count_;
    pending_.record.sync_counter = sync.has_counter ? static_cast<std::int16_t>(sync.counter) : -1;
    pending_.record.actual_counts = position_actual_counts();
    record_target(pending_.record);
    apply_rpdo(pending_, now_ns);
  }
  if (nmt_ == NmtState::kOperational && !inj_silence_) send_tpdos(now_ns);
}

void Drive::handle_rpdo1(const can_frame& frame, std::int64_t now_ns) noexcept {
  const PdoMap& map = maps_[kRpdo1];
  if (nmt_ != NmtState::kOperational || inj_silence_ ||
      (od_.u32(od::kRpdo1Communication, 1) & kPdoInvalid) != 0 || map.count == 0) {
    ++counters_.frames_ignored;
    return;
  }
  if ((frame.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0) {
    ++counters_.malformed_received;
    return;
  }
  if (frame.len < map.length) {  // CiA 301: not processed, EMCY 0x8210
    ++counters_.malformed_received;
    raise_error(kErrRpdoShort, co::kEmcyPdoLength, true, now_ns);
    return;
  }
  if (frame.len > map.length) {  // CiA 301 allows using the first bytes: EMCY 0x8220
    ++counters_.malformed_received;
    raise_error(kErrRpdoLong, co::kEmcyPdoLengthExceeded, true, now_ns);
  } else {
    clear_error(kErrRpdoShort, now_ns);
    clear_error(kErrRpdoLong, now_ns);
  }
  const std::uint32_t type = od_.u32(od::kRpdo1Communication, 2);
  const std::int64_t window_ns = sync_window_ns();
  if (type <= 240 && window_ns > 0 && last_sync_ns_ >= 0 && now_ns - last_sync_ns_ > window_ns) {
    ++counters_.rpdos_outside_window;  // CiA 301 0x1007: discarded until the next SYNC
    return;
  }
  ++counters_.rpdos;
  PendingRpdo p{};
  p.valid = true;
  std::size_t at = 0;
  for (std::uint8_t i = 0; i < map.count; ++i) {
    std::uint32_t v = 0;
    for (std::uint8_t b = 0; b < map.bytes[i]; ++b) {
      v |= static_cast<std::uint32_t>(frame.data[at + b]) << (8U * b);
    }
    at += map.bytes[i];
    const OdEntry& e = od_.at(map.slot[i]);
    if (e.index == od::kControlword) {
      p.has_cw = true;
      p.cw = static_cast<std::uint16_t>(v);
    } else if (e.index == od::kTargetPosition) {
      p.has_target = true;
      p.target = static_cast<std::int32_t>(v);
    } else {
      p.other_slot[p.n_other] = map.slot[i];
      p.other_value[p.n_other] = v;
      ++p.n_other;
    }
  }
  p.record = TargetRecord{config_.node_id,
                          sync_count_ + 1,
                          -1,
                          now_ns,
                          p.has_cw ? p.cw : latched_cw_,
                          p.has_target ? p.target : latched_target_,
                          false};
  if (type >= 254) {  // event-driven: applies at once
    p.record.sync_count = sync_count_;
    advance_motor(now_ns);
    p.record.actual_counts = position_actual_counts();
    record_target(p.record);
    apply_rpdo(p, now_ns);
    return;
  }
  if (pending_.valid) {  // the earlier one never takes effect
    pending_.record.superseded = true;
    record_target(pending_.record);
    if (!p.has_target && pending_.has_target) {  // but a target written by SDO still does
      p.has_target = true;
      p.target = pending_.target;
      p.record.target_counts = p.target;
    }
  }
  pending_ = p;
}

void Drive::apply_rpdo(const PendingRpdo& p, std::int64_t now_ns) noexcept {
  for (std::uint8_t i = 0; i < p.n_other; ++i) {
    OdEntry& e = od_.at(p.other_slot[i]);
    if (e.index == od::kModesOfOperation) {
      const auto mode = static_cast<std::int8_t>(p.other_value[i] & 0xFF);
      if (valid_mode(mode)) {
        set_mode(mode, now_ns);  // an invalid mode is ignored (no abort in a PDO)
      }
    } else {
      e.value = mask_to_size(p.other_value[i], e.size_bytes);
    }
  }
  if (p.has_cw) apply_controlword(p.cw, now_ns);
  if (p.has_target) latch_target(p.target, now_ns);
}

void Drive::compile_maps() noexcept {
  constexpr std::array<std::uint16_t, 3> kMappings{od::kRpdo1Mapping, od::kTpdo1Mapping,
                                                   od::kTpdo2Mapping};
  for (std::size_t k = 0; k < kMappings.size(); ++k) {
    PdoMap m{};
    const auto n = std::min<std::uint32_t>(od_.u32(kMappings[k], 0), kMapEntries);
    for (std::uint32_t s = 1; s <= n; ++s) {
      const std::uint32_t raw = od_.u32(kMappings[k], static_cast<std::uint8_t>(s));
      const std::size_t slot = od_.slot(static_cast<std::uint16_t>(raw >> 16),
                                        static_cast<std::uint8_t>((raw >> 8) & 0xFF));
      if (slot == ObjectDictionary::kNoSlot) {  // cannot happen: writes are checked
        m = PdoMap{};
        break;
      }
      m.slot[m.count] = static_cast<std::uint8_t>(slot);
      m.bytes[m.count] = od_.at(slot).size_bytes;
      m.length = static_cast<std::uint8_t>(m.length + od_.at(slot).size_bytes);
      ++m.count;
    }
    maps_[k] = m;
  }
}

std::uint32_t Drive::check_map_entry(std::uint32_t raw, bool rpdo) const noexcept {
  const auto index = static_cast<std::uint16_t>(raw >> 16);
  const auto sub = static_cast<std::uint8_t>((raw >> 8) & 0xFF);
  const std::uint32_t bits = raw & 0xFF;
  if (string_object(index, sub) != nullptr) return kSdoAbortNotMappable;
  const OdEntry* e = od_.find(index, sub);
  if (e == nullptr) return co::kSdoAbortNoObject;
  if (!e->pdo_mappable || (rpdo && e->access != Access::kReadWrite)) return kSdoAbortNotMappable;
  if (bits != 8U * e->size_bytes) return kSdoAbortNotMappable;  // whole objects only
  return 0;
}

std::uint32_t Drive::check_mapping_count(std::uint16_t mapping, std::uint32_t n) const noexcept {
  if (n > kMapEntries) return kSdoAbortMappingLength;
  std::uint32_t bits = 0;
  for (std::uint32_t s = 1; s <= n; ++s) {
    const std::uint32_t raw = od_.u32(mapping, static_cast<std::uint8_t>(s));
    if (const std::uint32_t abort = check_map_entry(raw, mapping == od::kRpdo1Mapping);
        abort != 0) {
      return abort;
    }
    bits += raw & 0xFF;
  }
  return bits <= kMaxPdoBits ? 0 : kSdoAbortMappingLength;
}

std::int64_t Drive::sync_window_ns() const noexcept {
  return static_cast<std::int64_t>(od_.u32(od::kSyncWindowLength, 0)) * 1000;
}

void Drive::set_mode(std::int8_t mode, std::int64_t now_ns) noexcept {
  advance_motor(now_ns);
  const auto raw = static_cast<std::uint8_t>(mode);
  od_.set(od::kModesOfOperation, 0, raw);
  if (od_.i32(od::kModesOfOperationDisplay, 0) == mode) return;
  // CiA 402 allows the change in any state, also Operation enabled (0x6061 shows the mode in
  // force): the demand stays where it is now, so the switch itself moves nothing.
  const double demand = demand_at(now_ns);
  od_.set(od::kModesOfOperationDisplay, 0, raw);
  ramp_from_ = ramp_to_ = demand;
  ramp_start_ns_ = now_ns;
  ramp_len_ns_ = 0;
  fe_since_ns_ = -1;
}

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
      return label_.data();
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
    send_sdo_abort(upload_text_ != nullptr ? upload_index_ : 0, 0, co::kSdoAbortCommand, now_ns);
    upload_text_ = nullptr;
    return;
  }
  if (upload_text_ == nullptr) {
    send_sdo_abort(0, 0, co::kSdoAbortCommand, now_ns);  // no segmented transfer in progress
    return;
  }
  if (req.toggle != upload_toggle_) {
    send_sdo_abort(upload_index_, 0, co::kSdoAbortToggle, now_ns);
    upload_text_ = nullptr;
    return;
  }
  co::SdoSegment r{config_.node_id, upload_toggle_};
  r.length = static_cast<std::uint8_t>(std::min<std::size_t>(7, upload_length_ - upload_offset_));
  for (std::uint8_t i = 0; i < r.length; ++i) {
    r.data[i] = static_cast<std::uint8_t>(upload_text_[upload_offset_ + i]);
  }
  upload_offset_ += r.length;
  r.last = upload_offset_ >= upload_length_;
  if (r.last) upload_text_ = nullptr;
  upload_toggle_ = !upload_toggle_;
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
  if (!download_active_) {
    send_sdo_abort(0, 0, co::kSdoAbortCommand, now_ns);  // no segmented download in progress
    return;
  }
  if (seg.toggle != download_toggle_) {
    download_active_ = false;
    send_sdo_abort(kLabelObject, 0, co::kSdoAbortToggle, now_ns);
    return;
  }
  if (download_length_ + seg.length > download_announced_) {
    download_active_ = false;
    send_sdo_abort(kLabelObject, 0, co::kSdoAbortLengthTooHigh, now_ns);
    return;
  }
  for (std::uint8_t i = 0; i < seg.length; ++i) {
    download_[download_length_++] = static_cast<char>(seg.data[i]);
  }
  if (seg.last) {
    download_active_ = false;
    if (download_length_ != download_announced_) {
      send_sdo_abort(kLabelObject, 0, co::kSdoAbortLengthTooLow, now_ns);
      return;
    }
    download_[download_length_] = '\0';
    label_ = download_;
  }
  can_frame f{};
  co::encode_download_segment_response(co::SdoSegment{config_.node_id, seg.toggle}, f);
  download_toggle_ = !download_toggle_;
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
    upload_text_ = nullptr;
    download_active_ = false;
  }
  switch (req.kind) {
    case co::SdoKind::kDownloadSegmented: {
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
      download_active_ = true;
      download_toggle_ = false;
      download_length_ = 0;
      download_announced_ = req.value;
      can_frame f{};
      co::encode(co::Sdo{config_.node_id, co::SdoKind::kDownloadResponse, req.index, 0, 0, 0}, f);
      send(f, now_ns);
      return;
    }
    case co::SdoKind::kUploadRequest: {
      if (const char* text = string_object(req.index, req.subindex)) {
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
          upload_text_ = text;
          upload_index_ = req.index;
          upload_offset_ = 0;
          upload_length_ = length;
          upload_toggle_ = false;
          co::encode(co::Sdo{config_.node_id, co::SdoKind::kUploadSegmented, req.index, 0, 0,
                             static_cast<std::uint32_t>(length)},
                     f);
        }
        send(f, now_ns);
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
      return;
    }
    case co::SdoKind::kDownloadRequest: {
      if (req.index == kLabelObject && req.subindex == 0) {  // a label of up to 4 bytes
        for (std::size_t i = 0; i < 4; ++i) label_[i] = static_cast<char>(req.value >> (8 * i));
        label_[req.size] = '\0';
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
          co::Sdo{config_.node_id, co::SdoKind::kDownloadResponse, req.index, req.subindex, 0, 0},
          f);
      send(f, now_ns);
      after_write(req.index, req.subindex, now_ns);  // side effects after the confirmation
      return;
    }
    case co::SdoKind::kAbortByClient:
      upload_text_ = nullptr;  // ends a segmented transfer; nothing else is in progress
      download_active_ = false;
      return;
    default:
      send_sdo_abort(req.index, req.subindex, co::kSdoAbortCommand, now_ns);
      return;
  }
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
    if (nmt_ == NmtState::kOperational || nmt_ == NmtState::kPreOperational) {
      if (!pending_.valid) {
        pending_ = PendingRpdo{};
        pending_.valid = true;
        pending_.record =
            TargetRecord{config_.node_id, sync_count_ + 1, -1, now_ns, latched_cw_, 0, false};
      }
      pending_.has_target = true;  // merged with an RPDO waiting for the same SYNC
      pending_.target = static_cast<std::int32_t>(value);
      pending_.record.target_counts = pending_.target;
    }
  }
  e->value = value;
  return 0;
}

std::uint32_t Drive::check_write(const OdEntry& e, std::uint32_t value) const noexcept {
  const bool enabled =
      power_ == PowerState::kOperationEnabled || power_ == PowerState::kQuickStopActive;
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
    if (nmt_ == NmtState::kOperational) return co::kSdoAbortDeviceState;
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
        next_heartbeat_ns_ = now_ns + period_ms * kNsPerMs;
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
      if (stored_errors_present_) {
        stored_errors_present_ = false;
        stored_register_ = 0;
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
      if (sub == 2) tpdo1_countdown_ = 1;
      if (sub == 1) compile_maps();
      break;
    case od::kTpdo2Communication:
      if (sub == 2) tpdo2_countdown_ = 1;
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

// ---- timers ---------------------------------------------------------------------------------

void Drive::on_tick(std::int64_t now_ns) noexcept {
  if (!online_) {
    if (dropped_out_ && dropout_until_ns_ != 0 && now_ns >= dropout_until_ns_) {
      dropped_out_ = false;
      power_on(now_ns);
    }
    return;
  }
  if (!booted_) {
    if (now_ns < boot_at_ns_) return;
    boot_up(now_ns);
  }
  advance_motor(now_ns);
  check_following_error(now_ns);

  const auto period_ms = static_cast<std::int64_t>(od_.u32(od::kProducerHeartbeatTime, 0));
  if (period_ms > 0 && now_ns >= next_heartbeat_ns_) {
    if (!inj_no_heartbeat_) send_heartbeat(now_ns);
    next_heartbeat_ns_ += period_ms * kNsPerMs;
    if (next_heartbeat_ns_ <= now_ns) {
      next_heartbeat_ns_ = now_ns + period_ms * kNsPerMs;  // re-phase
    }
  }

  for (Consumer& c : consumers_) {
    if (!c.active || c.timed_out) continue;
    if (now_ns - c.last_ns > static_cast<std::int64_t>(c.timeout_ms) * kNsPerMs) {
      c.timed_out = true;
      c.active = false;  // restarts with the next heartbeat
      communication_error(kErrHeartbeat, co::kEmcyHeartbeat, now_ns);
      switch (od_.u32(od::kErrorBehaviour, 1)) {
        case 0:
          if (nmt_ == NmtState::kOperational) set_nmt(NmtState::kPreOperational, now_ns);
          break;
        case 2:
          set_nmt(NmtState::kStopped, now_ns);
          break;
        default:
          break;
      }
    }
  }

  const auto cycle_us = static_cast<std::int64_t>(od_.u32(od::kCommunicationCyclePeriod, 0));
  if (cycle_us > 0 && last_sync_ns_ >= 0 && !sync_timed_out_ && nmt_ == NmtState::kOperational &&
      (now_ns - last_sync_ns_) * 2 > cycle_us * 1000 * 3) {
    sync_timed_out_ = true;
    communication_error(kErrSyncTimeout, co::kEmcyCommunication, now_ns);
  }
}

std::int64_t Drive::next_deadline_ns() const noexcept {
  std::int64_t t = kNever;
  if (tx_count_ > 0) t = std::min(t, tx_[tx_head_].due_ns);
  if (!online_) {
    if (dropped_out_ && dropout_until_ns_ != 0) t = std::min(t, dropout_until_ns_);
    return t;
  }
  if (!booted_) return std::min(t, boot_at_ns_);
  if (od_.u32(od::kProducerHeartbeatTime, 0) > 0) t = std::min(t, next_heartbeat_ns_);
  for (const Consumer& c : consumers_) {
    if (c.active && !c.timed_out) {
      t = std::min(t, c.last_ns + static_cast<std::int64_t>(c.timeout_ms) * kNsPerMs + 1);
    }
  }
  const auto cycle_us = static_cast<std::int64_t>(od_.u32(od::kCommunicationCyclePeriod, 0));
  if (cycle_us > 0 && last_sync_ns_ >= 0 && !sync_timed_out_ && nmt_ == NmtState::kOperational) {
    t = std::min(t, last_sync_ns_ + cycle_us * 1500 + 1);
  }
  if (fe_since_ns_ >= 0) {
    t = std::min(t,
                 fe_since_ns_ +
                     static_cast<std::int64_t>(od_.u32(od::kFollowingErrorTimeout, 0)) * kNsPerMs);
  }
  // Motor still moving or a ramp in progress: keep the model (and FE supervision) ticking.
  if (!motor_.at_rest() || power_ == PowerState::kFaultReactionActive ||
      power_ == PowerState::kQuickStopActive ||
      (ramp_len_ns_ > 0 && motor_time_ns_ < ramp_start_ns_ + ramp_len_ns_)) {
    t = std::min(t, motor_time_ns_ + kNsPerMs);
  }
  return t;
}

// ---- injection ------------------------------------------------------------------------------

void Drive::inject(const Injection& injection, std::int64_t now_ns) noexcept {
  if (const auto* f = std::get_if<InjectFault>(&injection)) {
    if (!online_ || !booted_) return;
    advance_motor(now_ns);
    fault_latched_ = f->latched;
    enter_fault(f->emcy_code, now_ns);
  } else if (std::holds_alternative<StopHeartbeat>(injection)) {
    inj_no_heartbeat_ = true;
  } else if (std::holds_alternative<Silence>(injection)) {
    inj_silence_ = true;
    pending_.valid = false;
  } else if (std::holds_alternative<IgnoreTarget>(injection)) {
    advance_motor(now_ns);
    ramp_to_ = ramp_from_ = demand_at(now_ns);
    ramp_len_ns_ = 0;
    inj_ignore_target_ = true;
  } else if (const auto* d = std::get_if<DelayResponses>(&injection)) {
    inj_delay_ns_ = static_cast<std::int64_t>(d->delay_ms) * kNsPerMs;
  } else if (std::holds_alternative<SendMalformed>(injection)) {
    inj_malformed_ = true;
  } else if (const auto* o = std::get_if<DropOut>(&injection)) {
    if (!online_) return;
    advance_motor(now_ns);
    motor_.set_position(motor_.position_counts());  // power loss: the axis stops
    online_ = false;
    booted_ = false;
    dropped_out_ = true;
    dropout_until_ns_ =
        o->off_ms == 0 ? 0 : now_ns + static_cast<std::int64_t>(o->off_ms) * kNsPerMs;
    tx_count_ = 0;
    pending_.valid = false;
  } else if (std::holds_alternative<ClearInjections>(injection)) {
    inj_no_heartbeat_ = inj_silence_ = inj_ignore_target_ = inj_malformed_ = false;
    inj_delay_ns_ = 0;
    fault_latched_ = false;
    if (dropped_out_) {
      dropped_out_ = false;
      power_on(now_ns);
    }
  }
}

// ---- output ---------------------------------------------------------------------------------

void Drive::send(const can_frame& frame, std::int64_t now_ns, std::int64_t expires_ns) noexcept {
  if (!online_) return;
  if (tx_count_ == kTxCapacity) {
    ++counters_.tx_dropped;
    return;
  }
  tx_[(tx_head_ + tx_count_) % kTxCapacity] = TxSlot{frame, now_ns + inj_delay_ns_, expires_ns};
  ++tx_count_;
}

bool Drive::pop_tx(std::int64_t now_ns, can_frame& out) noexcept {
  while (tx_count_ > 0 && tx_[tx_head_].due_ns <= now_ns) {
    const TxSlot& slot = tx_[tx_head_];
    tx_head_ = (tx_head_ + 1) % kTxCapacity;
    --tx_count_;
    if (now_ns > slot.expires_ns) {  // a synchronous TPDO past the window: not sent this cycle
      ++counters_.tpdos_outside_window;
      continue;
    }
    out = slot.frame;
    return true;
  }
  return false;
}

void Drive::send_heartbeat(std::int64_t now_ns) noexcept {
  can_frame f{};
  co::encode(co::Heartbeat{config_.node_id, nmt_}, f);
  if (inj_malformed_) f.len = 2;
  send(f, now_ns);
  ++counters_.heartbeats_sent;
}

void Drive::send_emcy(std::uint16_t code, std::int64_t now_ns) noexcept {
  can_frame f{};
  co::Emcy emcy{};
  emcy.node = config_.node_id;
  emcy.error_code = code;
  emcy.error_register = static_cast<std::uint8_t>(od_.u32(od::kErrorRegister, 0));
  co::encode(emcy, f);
  if (code != co::kEmcyNoError) push_error_history(code);
  send(f, now_ns);
  ++counters_.emcys_sent;
}

void Drive::send_sdo_abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code,
                           std::int64_t now_ns) noexcept {
  can_frame f{};
  co::encode(co::Sdo{config_.node_id, co::SdoKind::kAbortByServer, index, sub, 0, code}, f);
  send(f, now_ns);
  ++counters_.sdo_aborts;
}

void Drive::send_tpdos(std::int64_t now_ns) noexcept {
  refresh_process_objects();
  if ((od_.u32(od::kTpdo1Communication, 1) & kPdoInvalid) == 0 && maps_[kTpdo1].count != 0 &&
      --tpdo1_countdown_ == 0) {
    tpdo1_countdown_ = od_.u32(od::kTpdo1Communication, 2);
    send_tpdo(kTpdo1, od::kTpdo1Communication, now_ns);
  }
  if ((od_.u32(od::kTpdo2Communication, 1) & kPdoInvalid) == 0 && maps_[kTpdo2].count != 0 &&
      --tpdo2_countdown_ == 0) {
    tpdo2_countdown_ = od_.u32(od::kTpdo2Communication, 2);
    send_tpdo(kTpdo2, od::kTpdo2Communication, now_ns);
  }
  if (inj_malformed_) {
    can_frame f{};
    f.can_id = (co::kCobTpdo1Base + config_.node_id) | CAN_EFF_FLAG;
    f.len = 6;
    send(f, now_ns);
    f = can_frame{};
    f.can_id = (co::kCobTpdo1Base + config_.node_id) | CAN_RTR_FLAG;
    f.len = 0;
    send(f, now_ns);
  }
}

// One synchronous TPDO packed by its mapping in force (values sampled at this SYNC); with a
// sync window (0x1007) it expires at its end.
void Drive::send_tpdo(PdoIndex pdo, std::uint16_t communication, std::int64_t now_ns) noexcept {
  const PdoMap& map = maps_[pdo];
  can_frame f{};
  f.can_id = od_.u32(communication, 1) & CAN_SFF_MASK;
  std::size_t at = 0;
  for (std::uint8_t i = 0; i < map.count; ++i) {
    const std::uint32_t v = od_.at(map.slot[i]).value;
    for (std::uint8_t b = 0; b < map.bytes[i]; ++b) {
      f.data[at + b] = static_cast<std::uint8_t>(v >> (8U * b));
    }
    at += map.bytes[i];
  }
  f.len = map.length;
  if (inj_malformed_ && f.len > 0) --f.len;
  const std::int64_t window_ns = sync_window_ns();
  send(f, now_ns, window_ns > 0 ? last_sync_ns_ + window_ns : INT64_MAX);
  ++counters_.tpdos_sent;
}

void Drive::record_target(const TargetRecord& record) noexcept {
  if (log_count_ == kTargetLogCapacity) {
    ++counters_.target_log_dropped;
    return;
  }
  target_log_[(log_head_ + log_count_) % kTargetLogCapacity] = record;
  ++log_count_;
}

bool Drive::pop_target_record(TargetRecord& out) noexcept {
  if (log_count_ == 0) return false;
  out = target_log_[log_head_];
  log_head_ = (log_head_ + 1) % kTargetLogCapacity;
  --log_count_;
  return true;
}

// ---- observers ------------------------------------------------------------------------------

std::uint16_t Drive::statusword() const noexcept {
  std::uint16_t sw = cia402::statusword_bits(power_);
  switch (power_) {
    case PowerState::kReadyToSwitchOn:
    case PowerState::kSwitchedOn:
    case PowerState::kOperationEnabled:
    case PowerState::kQuickStopActive:
    case PowerState::kFaultReactionActive:
      sw |= cia402::kSwVoltageEnabled;
      break;
    default:
      break;
  }
  sw |= cia402::kSwRemote;
  // Warning: a reported error (e.g. lost heartbeat with 0x6007 = 0) that did not fault the drive.
  if (od_.u32(od::kErrorRegister, 0) != 0 && power_ != PowerState::kFault &&
      power_ != PowerState::kFaultReactionActive) {
    sw |= cia402::kSwWarning;
  }
  if (internal_limit_ && power_ == PowerState::kOperationEnabled) sw |= cia402::kSwInternalLimit;
  if (follows_target()) sw |= cia402::kSwFollowingTarget;
  if (following_error_) sw |= cia402::kSwFollowingError;
  return sw;
}

std::int32_t Drive::position_actual_counts() const noexcept {
  return static_cast<std::int32_t>(std::llround(motor_.position_counts()));
}

std::int32_t Drive::velocity_actual_counts_per_s() const noexcept {
  return static_cast<std::int32_t>(std::llround(motor_.velocity_counts_per_s()));
}

std::int32_t Drive::following_error_counts() const noexcept {
  if (power_ != PowerState::kOperationEnabled) return 0;
  return static_cast<std::int32_t>(
      std::llround(demand_at(motor_time_ns_) - motor_.position_counts()));
}

std::uint16_t Drive::error_code() const noexcept {
  return static_cast<std::uint16_t>(od_.u32(od::kErrorCode, 0));
}

}  // namespace tau::fake
