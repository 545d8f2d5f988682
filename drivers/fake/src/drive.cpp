#include "tau/fake/drive.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>

#include "drive_internal.hpp"
#include "tau/canopen/objects.hpp"

namespace tau::fake {

namespace co = tau::canopen;
namespace od = tau::canopen::od;

using namespace internal;  // this drive's own constants (drive_internal.hpp)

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
  build_od();
  motor_.set_position(static_cast<double>(config_.initial_position_counts));
}

namespace {
// Shorthands of the object dictionary's definition below.
constexpr auto kRo = Access::kReadOnly;
constexpr auto kRw = Access::kReadWrite;
constexpr auto kU8 = DataType::kUnsigned8;
constexpr auto kU16 = DataType::kUnsigned16;
constexpr auto kU32 = DataType::kUnsigned32;
constexpr auto kI8 = DataType::kInteger8;
constexpr auto kI16 = DataType::kInteger16;
constexpr auto kI32 = DataType::kInteger32;
constexpr auto kArray = ObjectKind::kArray;
constexpr auto kRecord = ObjectKind::kRecord;
constexpr const char* kHighestSub = "Highest sub-index supported";
}  // namespace

// The object dictionary, with the names and kinds the EDS (eds_writer.cpp) gives them: this is
// the one definition of the drive's objects (its EDS is generated from it at build time).
void Drive::build_od() {
  build_communication_od();
  build_pdo_od();
  build_profile_od();
}

// CiA 301 communication profile
void Drive::build_communication_od() {
  const std::uint8_t n = config_.node_id;
  const bool serial_from_node = config_.identity.serial_number == 0;
  if (serial_from_node) config_.identity.serial_number = 1000U + n;
  od_.add(od::kDeviceType, 0, kU32, kRo, od::kDeviceTypeCia402Servo, "Device type");
  od_.add(od::kErrorRegister, 0, kU8, kRo, 0, "Error register", kPdoMappable);
  od_.add_object(kErrorHistory, "Pre-defined error field", kArray);
  od_.add(kErrorHistory, 0, kU8, kRw, 0, "Number of errors");  // writing 0 clears the history
  static constexpr std::array<const char*, kErrorHistoryDepth> kErrorFields{
      "Standard error field 1", "Standard error field 2", "Standard error field 3",
      "Standard error field 4", "Standard error field 5", "Standard error field 6",
      "Standard error field 7", "Standard error field 8"};
  for (std::uint8_t s = 1; s <= kErrorHistoryDepth; ++s) {
    od_.add(kErrorHistory, s, kU32, kRo, 0, kErrorFields[s - 1]);
  }
  od_.add(od::kSyncCobId, 0, kU32, kRw, co::kCobSync, "COB-ID SYNC");
  od_.add(od::kCommunicationCyclePeriod, 0, kU32, kRw, 0, "Communication cycle period");
  od_.add(od::kSyncWindowLength, 0, kU32, kRw, 0, "Synchronous window length");
  od_.add_string(od::kDeviceName, "Manufacturer device name", kRo);
  od_.add_string(od::kHardwareVersion, "Manufacturer hardware version", kRo);
  od_.add_string(od::kSoftwareVersion, "Manufacturer software version", kRo);
  od_.add(od::kEmcyCobId, 0, kU32, kRo, co::kCobEmcyBase + n, "COB-ID EMCY", kNodeRelative);
  static constexpr std::array<const char*, 4> kConsumerNames{
      "Consumer heartbeat time 1", "Consumer heartbeat time 2", "Consumer heartbeat time 3",
      "Consumer heartbeat time 4"};
  static_assert(kConsumerNames.size() == std::tuple_size_v<decltype(consumers_)>);
  od_.add_object(od::kConsumerHeartbeatTime, "Consumer heartbeat time", kArray);
  od_.add(od::kConsumerHeartbeatTime, 0, kU8, kRo, static_cast<std::uint32_t>(consumers_.size()),
          kHighestSub);
  for (std::size_t s = 1; s <= consumers_.size(); ++s) {
    od_.add(od::kConsumerHeartbeatTime, static_cast<std::uint8_t>(s), kU32, kRw, 0,
            kConsumerNames[s - 1]);
  }
  od_.add(od::kProducerHeartbeatTime, 0, kU16, kRw, config_.heartbeat_period_ms,
          "Producer heartbeat time");
  od_.add_object(od::kIdentity, "Identity object", kRecord);
  od_.add(od::kIdentity, 0, kU8, kRo, 4, kHighestSub);
  od_.add(od::kIdentity, 1, kU32, kRo, config_.identity.vendor_id, "Vendor-ID");
  od_.add(od::kIdentity, 2, kU32, kRo, config_.identity.product_code, "Product code");
  od_.add(od::kIdentity, 3, kU32, kRo, config_.identity.revision, "Revision number");
  od_.add(od::kIdentity, 4, kU32, kRo, config_.identity.serial_number, "Serial number",
          static_cast<std::uint8_t>(serial_from_node ? kNodeRelative : 0));
  od_.add(od::kSyncCounterOverflow, 0, kU8, kRw, 0, "Synchronous counter overflow value");
  od_.add_object(od::kErrorBehaviour, "Error behavior", kArray);
  od_.add(od::kErrorBehaviour, 0, kU8, kRo, 1, kHighestSub);
  // communication error -> Pre-operational
  od_.add(od::kErrorBehaviour, 1, kU8, kRw, 0, "Communication error");
  od_.add_string(kLabelObject, "Axis label", kRw);
}

// PDO communication and mapping (default set, synchronous)
void Drive::build_pdo_od() {
  const std::uint8_t n = config_.node_id;
  const auto add_communication = [&](std::uint16_t index, const char* name, const char* cob_name,
                                     std::uint32_t cob_id, std::uint32_t transmission) {
    od_.add_object(index, name, kRecord);
    od_.add(index, 0, kU8, kRo, 2, kHighestSub);
    od_.add(index, 1, kU32, kRw, cob_id, cob_name, kNodeRelative);
    od_.add(index, 2, kU8, kRw, transmission, "Transmission type");
  };
  static constexpr std::array<const char*, kMapEntries> kMapNames{
      "Application object 1", "Application object 2", "Application object 3",
      "Application object 4", "Application object 5", "Application object 6",
      "Application object 7", "Application object 8"};
  const auto add_mapping = [&](std::uint16_t index, const char* name, std::uint32_t first,
                               std::uint32_t second) {
    od_.add_object(index, name, kRecord);
    od_.add(index, 0, kU8, kRw, 2, "Number of mapped application objects in PDO");
    od_.add(index, 1, kU32, kRw, first, kMapNames[0]);
    od_.add(index, 2, kU32, kRw, second, kMapNames[1]);
    for (std::uint8_t s = 3; s <= kMapEntries; ++s) {
      od_.add(index, s, kU32, kRw, 0, kMapNames[s - 1]);
    }
  };
  add_communication(od::kRpdo1Communication, "RPDO communication parameter 1",
                    "COB-ID used by RPDO", co::kCobRpdo1Base + n, 1);
  add_mapping(od::kRpdo1Mapping, "RPDO mapping parameter 1", kMapControlword, kMapTarget);
  add_communication(od::kTpdo1Communication, "TPDO communication parameter 1",
                    "COB-ID used by TPDO", co::kCobTpdo1Base + n, 1);
  add_communication(od::kTpdo2Communication, "TPDO communication parameter 2",
                    "COB-ID used by TPDO", co::kCobTpdo2Base + n, config_.tpdo2_every_n_syncs);
  add_mapping(od::kTpdo1Mapping, "TPDO mapping parameter 1", kMapStatusword, kMapPosition);
  add_mapping(od::kTpdo2Mapping, "TPDO mapping parameter 2", kMapVelocity, kMapFollowingError);
}

// CiA 402 drive profile
void Drive::build_profile_od() {
  const auto add_pair = [&](std::uint16_t index, const char* name, ObjectKind kind, DataType type,
                            const char* first, std::uint32_t first_value, const char* second,
                            std::uint32_t second_value) {
    od_.add_object(index, name, kind);
    od_.add(index, 0, kU8, kRo, 2, kHighestSub);
    od_.add(index, 1, type, kRw, first_value, first);
    od_.add(index, 2, type, kRw, second_value, second);
  };
  od_.add(od::kAbortConnectionOption, 0, kI16, kRw,
          static_cast<std::uint16_t>(config_.abort_connection_option),
          "Abort connection option code");
  od_.add(od::kErrorCode, 0, kU16, kRo, 0, "Error code", kPdoMappable);
  od_.add(od::kControlword, 0, kU16, kRw, 0, "Controlword", kPdoMappable);
  od_.add(od::kStatusword, 0, kU16, kRo, 0, "Statusword", kPdoMappable);
  od_.add(od::kQuickStopOption, 0, kI16, kRw, static_cast<std::uint16_t>(config_.quick_stop_option),
          "Quick stop option code");
  od_.add(od::kFaultReactionOption, 0, kI16, kRw, 2, "Fault reaction option code");
  od_.add(od::kModesOfOperation, 0, kI8, kRw, 0, "Modes of operation", kPdoMappable);
  od_.add(od::kModesOfOperationDisplay, 0, kI8, kRo, 0, "Modes of operation display", kPdoMappable);
  od_.add(od::kPositionActual, 0, kI32, kRo, 0, "Position actual value", kPdoMappable);
  od_.add(od::kFollowingErrorWindow, 0, kU32, kRw, config_.following_error_window_counts,
          "Following error window");
  od_.add(od::kFollowingErrorTimeout, 0, kU16, kRw, config_.following_error_timeout_ms,
          "Following error time out");
  od_.add(od::kVelocityActual, 0, kI32, kRo, 0, "Velocity actual value", kPdoMappable);
  od_.add(kMaxTorque, 0, kU16, kRw, 1000, "Max torque", kPdoMappable);
  od_.add(kMaxCurrent, 0, kU16, kRw, 1000, "Max current", kPdoMappable);
  od_.add(od::kTargetPosition, 0, kI32, kRw, 0, "Target position", kPdoMappable);
  add_pair(kSoftwarePositionLimit, "Software position limit", kArray, kI32, "Min position limit",
           static_cast<std::uint32_t>(INT32_MIN), "Max position limit",
           static_cast<std::uint32_t>(INT32_MAX));
  od_.add(kProfileVelocity, 0, kU32, kRw, 0, "Profile velocity", kPdoMappable);
  od_.add(kProfileAcceleration, 0, kU32, kRw, 0, "Profile acceleration", kPdoMappable);
  add_pair(kPositionEncoderResolution, "Position encoder resolution", kArray, kU32,
           "Encoder increments", 1U << 20, "Motor revolutions", 1);
  add_pair(kGearRatio, "Gear ratio", kArray, kU32, "Motor revolutions", 1, "Shaft revolutions", 1);
  od_.add_object(od::kInterpolationTimePeriod, "Interpolation time period", kRecord);
  od_.add(od::kInterpolationTimePeriod, 0, kU8, kRo, 2, kHighestSub);
  od_.add(od::kInterpolationTimePeriod, 1, kU8, kRw, 1, "Interpolation time period value");
  od_.add(od::kInterpolationTimePeriod, 2, kI8, kRw, static_cast<std::uint8_t>(-3),
          "Interpolation time index");
  od_.add(od::kFollowingErrorActual, 0, kI32, kRo, 0, "Following error actual value", kPdoMappable);
  od_.add(od::kSupportedDriveModes, 0, kU32, kRo, 1U << 7, "Supported drive modes");  // bit 7 = CSP
}

// ---- NMT life cycle -------------------------------------------------------------------------

void Drive::power_on(std::int64_t now_ns) noexcept {
  sdo_.label = {};  // 0x2100 is not stored across power cycles
  sdo_.download.active = false;
  nmt_.online = true;
  nmt_.booted = false;
  nmt_.state = NmtState::kBootUp;
  cia402_.power = PowerState::kNotReadyToSwitchOn;
  od_.reset_all();
  load_consumers();
  tx_.clear();
  nmt_.boot_at_ns = now_ns + config_.boot_delay_ns;
  demand_.motor_time_ns = now_ns;
  cia402_.latched_cw = 0;
  cia402_.following_error = false;
  cia402_.fe_since_ns = -1;
  errors_.fault_register = 0;
  cia402_.internal_limit = false;
  errors_.stored_present = false;
  for (const std::uint16_t code : config_.stored_errors) {
    errors_.stored_present = errors_.stored_present || code != 0;
  }
  hold_here(now_ns);
  cia402_.latched_target = position_actual_counts();
  if (config_.boot_delay_ns == 0) on_tick(now_ns);
}

void Drive::boot_up(std::int64_t now_ns) noexcept {
  nmt_.booted = true;
  if (cia402_.power == PowerState::kNotReadyToSwitchOn) {
    set_power(PowerState::kSwitchOnDisabled, now_ns);
  }
  sync_.count = 0;
  sync_.last_ns = -1;
  sync_.timed_out = false;
  pdo_.pending.valid = false;
  errors_.comm = 0;  // supervision restarts (consumers reloaded, no SYNC seen yet)
  pdo_.tpdo1_countdown = 1;
  pdo_.tpdo2_countdown = 1;
  compile_maps();
  clear_error_history();
  errors_.stored_register = 0;
  if (errors_.stored_present) {
    for (const std::uint16_t code : config_.stored_errors) {
      errors_.stored_register =
          static_cast<std::uint8_t>(errors_.stored_register | error_register_for(code));
    }
  }
  update_error_register();
  can_frame f{};
  co::encode(co::Heartbeat{config_.node_id, NmtState::kBootUp}, f);
  send(f, now_ns);
  ++counters_.boot_ups;
  nmt_.state = NmtState::kPreOperational;
  if (errors_.stored_present) {  // one EMCY per stored error, oldest first: 0x1003 sub1 = newest
    for (const std::uint16_t code : config_.stored_errors) {
      if (code != 0) send_emcy(code, now_ns);
    }
  }
  const std::uint16_t period_ms =
      static_cast<std::uint16_t>(od_.u32(od::kProducerHeartbeatTime, 0));
  nmt_.next_heartbeat_ns = now_ns + period_ms * kNsPerMs;
}

void Drive::reset_communication(std::int64_t now_ns) noexcept {
  if (cia402_.power == PowerState::kOperationEnabled) {
    connection_lost(co::kEmcyCommunication, now_ns);
  }
  od_.reset_communication();
  load_consumers();
  boot_up(now_ns);
}

void Drive::reset_node(std::int64_t now_ns) noexcept {
  advance_motor(now_ns);
  od_.reset_all();
  load_consumers();
  cia402_.latched_cw = 0;
  cia402_.following_error = false;
  cia402_.fault_latched = false;
  cia402_.fe_since_ns = -1;
  errors_.fault_register = 0;
  cia402_.internal_limit = false;
  cia402_.power = PowerState::kNotReadyToSwitchOn;
  hold_here(now_ns);
  cia402_.latched_target = position_actual_counts();
  boot_up(now_ns);
}

void Drive::set_nmt(NmtState state, std::int64_t now_ns) noexcept {
  if (state == nmt_.state) return;
  if (state == NmtState::kStopped && cia402_.power == PowerState::kOperationEnabled) {
    connection_lost(kEmcyNmtStop, now_ns);
  }
  nmt_.state = state;
  if (state != NmtState::kOperational) pdo_.pending.valid = false;
}

// ---- frame input ----------------------------------------------------------------------------

void Drive::on_frame(const can_frame& frame, std::int64_t now_ns) noexcept {
  if (!nmt_.online || !nmt_.booted) return;
  ++counters_.frames_received;
  const co::CobId id = co::classify(frame.can_id);
  switch (id.function) {
    case co::Function::kNmt:
      handle_nmt(frame, now_ns);
      break;
    case co::Function::kSync:
      if (nmt_.state == NmtState::kStopped) {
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
      if (id.node == config_.node_id && nmt_.state != NmtState::kStopped) {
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
      if (errors_.stored_present) {  // as real devices do: no Operational with a stored error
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
  ++sync_.count;
  ++counters_.syncs;
  sync_.last_ns = now_ns;
  if (sync_.timed_out) {
    sync_.timed_out = false;
    clear_error(kErrSyncTimeout, now_ns);  // stays set in Fault: one EMCY per occurrence
  }
  check_following_error(now_ns);

  if (pdo_.pending.valid) {
    pdo_.pending.valid = false;
    pdo_.pending.record.sync_count = sync_.count;
    pdo_.pending.record.sync_counter =
        sync.has_counter ? static_cast<std::int16_t>(sync.counter) : -1;
    pdo_.pending.record.actual_counts = position_actual_counts();
    record_target(pdo_.pending.record);
    apply_rpdo(pdo_.pending, now_ns);
  }
  if (nmt_.state == NmtState::kOperational && !injected_.silence) send_tpdos(now_ns);
}

void Drive::handle_rpdo1(const can_frame& frame, std::int64_t now_ns) noexcept {
  const PdoMap& map = pdo_.maps[kRpdo1];
  if (nmt_.state != NmtState::kOperational || injected_.silence ||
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
  if (type <= 240 && window_ns > 0 && sync_.last_ns >= 0 && now_ns - sync_.last_ns > window_ns) {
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
                          sync_.count + 1,
                          -1,
                          now_ns,
                          p.has_cw ? p.cw : cia402_.latched_cw,
                          p.has_target ? p.target : cia402_.latched_target,
                          false};
  if (type >= 254) {  // event-driven: applies at once
    p.record.sync_count = sync_.count;
    advance_motor(now_ns);
    p.record.actual_counts = position_actual_counts();
    record_target(p.record);
    apply_rpdo(p, now_ns);
    return;
  }
  if (pdo_.pending.valid) {  // the earlier one never takes effect
    pdo_.pending.record.superseded = true;
    record_target(pdo_.pending.record);
    if (!p.has_target && pdo_.pending.has_target) {  // but a target written by SDO still does
      p.has_target = true;
      p.target = pdo_.pending.target;
      p.record.target_counts = p.target;
    }
  }
  pdo_.pending = p;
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
    pdo_.maps[k] = m;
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
  const double demand = demand_.at(now_ns);
  od_.set(od::kModesOfOperationDisplay, 0, raw);
  demand_.from = demand_.to = demand;
  demand_.start_ns = now_ns;
  demand_.len_ns = 0;
  cia402_.fe_since_ns = -1;
}

// ---- timers ---------------------------------------------------------------------------------

void Drive::on_tick(std::int64_t now_ns) noexcept {
  if (!nmt_.online) {
    if (injected_.dropped_out && injected_.dropout_until_ns != 0 &&
        now_ns >= injected_.dropout_until_ns) {
      injected_.dropped_out = false;
      power_on(now_ns);
    }
    return;
  }
  if (!nmt_.booted) {
    if (now_ns < nmt_.boot_at_ns) return;
    boot_up(now_ns);
  }
  advance_motor(now_ns);
  check_following_error(now_ns);

  const auto period_ms = static_cast<std::int64_t>(od_.u32(od::kProducerHeartbeatTime, 0));
  if (period_ms > 0 && now_ns >= nmt_.next_heartbeat_ns) {
    if (!injected_.no_heartbeat) send_heartbeat(now_ns);
    nmt_.next_heartbeat_ns += period_ms * kNsPerMs;
    if (nmt_.next_heartbeat_ns <= now_ns) {
      nmt_.next_heartbeat_ns = now_ns + period_ms * kNsPerMs;  // re-phase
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
          if (nmt_.state == NmtState::kOperational) set_nmt(NmtState::kPreOperational, now_ns);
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
  if (cycle_us > 0 && sync_.last_ns >= 0 && !sync_.timed_out &&
      nmt_.state == NmtState::kOperational && (now_ns - sync_.last_ns) * 2 > cycle_us * 1000 * 3) {
    sync_.timed_out = true;
    communication_error(kErrSyncTimeout, co::kEmcyCommunication, now_ns);
  }
}

std::int64_t Drive::next_deadline_ns() const noexcept {
  std::int64_t t = kNever;
  if (!tx_.empty()) t = std::min(t, tx_.front().due_ns);
  if (!nmt_.online) {
    if (injected_.dropped_out && injected_.dropout_until_ns != 0) {
      t = std::min(t, injected_.dropout_until_ns);
    }
    return t;
  }
  if (!nmt_.booted) return std::min(t, nmt_.boot_at_ns);
  if (od_.u32(od::kProducerHeartbeatTime, 0) > 0) t = std::min(t, nmt_.next_heartbeat_ns);
  for (const Consumer& c : consumers_) {
    if (c.active && !c.timed_out) {
      t = std::min(t, c.last_ns + static_cast<std::int64_t>(c.timeout_ms) * kNsPerMs + 1);
    }
  }
  const auto cycle_us = static_cast<std::int64_t>(od_.u32(od::kCommunicationCyclePeriod, 0));
  if (cycle_us > 0 && sync_.last_ns >= 0 && !sync_.timed_out &&
      nmt_.state == NmtState::kOperational) {
    t = std::min(t, sync_.last_ns + cycle_us * 1500 + 1);
  }
  if (cia402_.fe_since_ns >= 0) {
    t = std::min(t,
                 cia402_.fe_since_ns +
                     static_cast<std::int64_t>(od_.u32(od::kFollowingErrorTimeout, 0)) * kNsPerMs);
  }
  // Motor still moving or a ramp in progress: keep the model (and FE supervision) ticking.
  if (!motor_.at_rest() || cia402_.power == PowerState::kFaultReactionActive ||
      cia402_.power == PowerState::kQuickStopActive || demand_.ramping()) {
    t = std::min(t, demand_.motor_time_ns + kNsPerMs);
  }
  return t;
}

// ---- injection ------------------------------------------------------------------------------

void Drive::inject(const Injection& injection, std::int64_t now_ns) noexcept {
  if (const auto* f = std::get_if<InjectFault>(&injection)) {
    if (!nmt_.online || !nmt_.booted) return;
    advance_motor(now_ns);
    cia402_.fault_latched = f->latched;
    enter_fault(f->emcy_code, now_ns);
  } else if (std::holds_alternative<StopHeartbeat>(injection)) {
    injected_.no_heartbeat = true;
  } else if (std::holds_alternative<Silence>(injection)) {
    injected_.silence = true;
    pdo_.pending.valid = false;
  } else if (std::holds_alternative<IgnoreTarget>(injection)) {
    advance_motor(now_ns);
    demand_.to = demand_.from = demand_.at(now_ns);
    demand_.len_ns = 0;
    injected_.ignore_target = true;
  } else if (const auto* d = std::get_if<DelayResponses>(&injection)) {
    injected_.delay_ns = static_cast<std::int64_t>(d->delay_ms) * kNsPerMs;
  } else if (std::holds_alternative<SendMalformed>(injection)) {
    injected_.malformed = true;
  } else if (const auto* o = std::get_if<DropOut>(&injection)) {
    if (!nmt_.online) return;
    advance_motor(now_ns);
    motor_.set_position(motor_.position_counts());  // power loss: the axis stops
    nmt_.online = false;
    nmt_.booted = false;
    injected_.dropped_out = true;
    injected_.dropout_until_ns =
        o->off_ms == 0 ? 0 : now_ns + static_cast<std::int64_t>(o->off_ms) * kNsPerMs;
    tx_.clear();
    pdo_.pending.valid = false;
  } else if (const auto* sto = std::get_if<SafeTorqueOff>(&injection)) {
    set_sto(sto->active, now_ns);
  } else if (std::holds_alternative<ClearInjections>(injection)) {
    injected_.no_heartbeat = injected_.silence = injected_.ignore_target = injected_.malformed =
        false;
    injected_.delay_ns = 0;
    cia402_.fault_latched = false;
    set_sto(false, now_ns);
    if (injected_.dropped_out) {
      injected_.dropped_out = false;
      power_on(now_ns);
    }
  }
}

// ---- output ---------------------------------------------------------------------------------

void Drive::send(const can_frame& frame, std::int64_t now_ns, std::int64_t expires_ns) noexcept {
  if (!nmt_.online) return;
  if (!tx_.push(TxSlot{frame, now_ns + injected_.delay_ns, expires_ns})) ++counters_.tx_dropped;
}

bool Drive::pop_tx(std::int64_t now_ns, can_frame& out) noexcept {
  while (!tx_.empty() && tx_.front().due_ns <= now_ns) {
    const TxSlot& slot = tx_.front();  // intact until the next push
    tx_.pop();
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
  co::encode(co::Heartbeat{config_.node_id, nmt_.state}, f);
  if (injected_.malformed) f.len = 2;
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
  if ((od_.u32(od::kTpdo1Communication, 1) & kPdoInvalid) == 0 && pdo_.maps[kTpdo1].count != 0 &&
      --pdo_.tpdo1_countdown == 0) {
    pdo_.tpdo1_countdown = od_.u32(od::kTpdo1Communication, 2);
    send_tpdo(kTpdo1, od::kTpdo1Communication, now_ns);
  }
  if ((od_.u32(od::kTpdo2Communication, 1) & kPdoInvalid) == 0 && pdo_.maps[kTpdo2].count != 0 &&
      --pdo_.tpdo2_countdown == 0) {
    pdo_.tpdo2_countdown = od_.u32(od::kTpdo2Communication, 2);
    send_tpdo(kTpdo2, od::kTpdo2Communication, now_ns);
  }
  if (injected_.malformed) {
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
  const PdoMap& map = pdo_.maps[pdo];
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
  if (injected_.malformed && f.len > 0) --f.len;
  const std::int64_t window_ns = sync_window_ns();
  send(f, now_ns, window_ns > 0 ? sync_.last_ns + window_ns : INT64_MAX);
  ++counters_.tpdos_sent;
}

void Drive::record_target(const TargetRecord& record) noexcept {
  if (!target_log_.push(record)) ++counters_.target_log_dropped;
}

bool Drive::pop_target_record(TargetRecord& out) noexcept {
  if (target_log_.empty()) return false;
  out = target_log_.front();
  target_log_.pop();
  return true;
}

// ---- observers ------------------------------------------------------------------------------

std::uint16_t Drive::statusword() const noexcept {
  std::uint16_t sw = cia402::statusword_bits(cia402_.power);
  switch (cia402_.power) {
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
  if (injected_.sto) {  // no power stage: voltage enabled low, the vendor's STO bit high
    sw = static_cast<std::uint16_t>((sw & ~cia402::kSwVoltageEnabled) | (1U << kStatuswordStoBit));
  }
  sw |= cia402::kSwRemote;
  // Warning: a reported error (e.g. lost heartbeat with 0x6007 = 0) that did not fault the drive.
  if (od_.u32(od::kErrorRegister, 0) != 0 && cia402_.power != PowerState::kFault &&
      cia402_.power != PowerState::kFaultReactionActive) {
    sw |= cia402::kSwWarning;
  }
  if (cia402_.internal_limit && cia402_.power == PowerState::kOperationEnabled) {
    sw |= cia402::kSwInternalLimit;
  }
  if (follows_target()) sw |= cia402::kSwFollowingTarget;
  if (cia402_.following_error) sw |= cia402::kSwFollowingError;
  return sw;
}

std::int32_t Drive::position_actual_counts() const noexcept {
  return static_cast<std::int32_t>(std::llround(motor_.position_counts()));
}

std::int32_t Drive::velocity_actual_counts_per_s() const noexcept {
  return static_cast<std::int32_t>(std::llround(motor_.velocity_counts_per_s()));
}

std::int32_t Drive::following_error_counts() const noexcept {
  if (cia402_.power != PowerState::kOperationEnabled) return 0;
  return static_cast<std::int32_t>(
      std::llround(demand_.at(demand_.motor_time_ns) - motor_.position_counts()));
}

std::uint16_t Drive::error_code() const noexcept {
  return static_cast<std::uint16_t>(od_.u32(od::kErrorCode, 0));
}

}  // namespace tau::fake
