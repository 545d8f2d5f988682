#include "tau/canopen/master.hpp"

#include <time.h>

#include <cstdio>
#include <stdexcept>

#include "tau/canopen/objects.hpp"

namespace tau::canopen {
namespace {

using cia402::PowerState;

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

bool in_fault(const DriveState& d) noexcept {
  return d.power == PowerState::kFault || d.power == PowerState::kFaultReactionActive;
}

/// An abort by either side (the server's, or ours for a protocol error).
bool aborted(const SdoError& e) noexcept {
  return e.kind == SdoError::Kind::kAbort || e.kind == SdoError::Kind::kProtocol;
}
bool aborted_with(const SdoError& e, std::uint32_t code) noexcept { return aborted(e) && e.abort_code == code; }

}  // namespace

// ---- configuration ---------------------------------------------------------------------------
Master::Master(const MasterConfig& config, Channel& channel) : config_(config), channel_(channel) {
  validate(config_);
  count_ = config_.drives.size();
  for (std::size_t i = 0; i < count_; ++i) {
    Axis& a = axes_[i];
    a.config = config_.drives[i];
    a.state.node_id = a.config.node_id;
    a.sdo = SdoClient(a.config.node_id, config_.sdo_timeout_ms, config_.sdo_retries);
    a.configurator = Configurator(a.config.node_id, build_steps(a.config, config_));
    refresh_feedback(a.state, a.config.scale, a.config.sto_statusword_bit);
  }
  budget_input_ = canopen::budget_input(config_);
  budget_ = check_bus_budget(budget_input_);
}

can::EndpointConfig Master::endpoint_config(const MasterConfig& config, const std::string& interface) {
  can::EndpointConfig e;
  e.interface = interface;
  e.loopback = true;
  e.receive_buffer_bytes = 1 << 18;
  if (config.kernel_filter) {
    for (const DriveConfig& d : config.drives) {
      for (std::uint32_t base : {kCobEmcyBase, kCobTpdo1Base, kCobTpdo2Base, kCobSdoResponseBase,
                                 kCobHeartbeatBase}) {
        e.filters.push_back(can::exact_sff(base + d.node_id));
      }
    }
  }
  return e;
}

// ---- start-up (off the RT path) ------------------------------------------------------------------
void Master::wait_and_pump(int timeout_ms) {
  channel_.wait_readable(timeout_ms);
  const std::int64_t now = monotonic_ns();
  receive(now);
  for (std::size_t i = 0; i < count_; ++i) pump_sdo(axes_[i], now);
}

void Master::start() {
  if (started_) throw std::logic_error("Master::start() called twice");
  // Boot: reset communication of every drive, so drives that are already booted (and sent
  // their boot-up long ago) announce themselves again (ros2_canopen #204/#329).
  for (std::size_t i = 0; i < count_; ++i) {
    Axis& a = axes_[i];
    a.booted = false;
    can_frame f{};
    encode(Nmt{NmtCommand::kResetCommunication, a.config.node_id}, f);
    transmit(f);
  }
  wait_for_boot_up();
  for (std::size_t i = 0; i < count_; ++i) {
    // The boot-up above is expected, not a fault.
    axes_[i].state.faults = 0;
    axes_[i].state.active_faults = 0;
    begin_sequence(axes_[i]);
  }
  configure_all();
  check_stored_errors();
  read_device_info();
  started_ = true;
  first_cycle_ = true;
}

void Master::read_device_info() {
  const auto text = [&](std::size_t i, std::uint16_t index) -> std::string {
    try {
      std::string s = sdo_read_bytes(i, index, 0);
      while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
      return s;
    } catch (const SdoFailure& e) {
      if (aborted_with(e.error(), kSdoAbortNoObject)) return "";
      return std::string("? (") + e.what() + ")";
    } catch (const std::exception& e) {
      return std::string("? (") + e.what() + ")";
    }
  };
  for (std::size_t i = 0; i < count_; ++i) {
    info_[i].name = text(i, od::kDeviceName);
    info_[i].hardware = text(i, od::kHardwareVersion);
    info_[i].software = text(i, od::kSoftwareVersion);
  }
}

// Errors a drive has at start-up (an EMCY right after its boot-up, 0x1001 set): CiA 301 keeps
// them in 0x1003 (sub0 the count, sub1 the newest). They are reported; a drive whose error
// register is still set would refuse NMT start, so it is cleared (0x1003:0 = 0) when the
// configuration allows and checked again, or refused naming the errors.
void Master::check_stored_errors() {
  constexpr std::size_t kMaxHistory = 16;
  const auto hex = [](std::uint32_t v, int digits) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%0*X", digits, static_cast<unsigned>(v));
    return std::string(b);
  };
  for (std::size_t i = 0; i < count_; ++i) {
    Axis& a = axes_[i];
    DeviceInfo& info = info_[i];
    info.error_register = static_cast<std::uint8_t>(sdo_read(i, od::kErrorRegister, 0) & 0xFFU);
    info.stored_errors.clear();
    std::uint32_t count = 0;
    try {
      count = sdo_read(i, od::kPreDefinedErrorField, 0) & 0xFFU;
    } catch (const SdoFailure& e) {
      if (!aborted_with(e.error(), kSdoAbortNoObject)) throw;
      a.sdo.acknowledge();  // 0x1003 is optional: no history kept
    }
    for (std::uint32_t k = 1; k <= count && k <= kMaxHistory; ++k) {
      try {
        info.stored_errors.push_back(
            sdo_read(i, od::kPreDefinedErrorField, static_cast<std::uint8_t>(k)));
      } catch (const SdoFailure& e) {
        // CiA 301: a sub-index past the present count has no data (0x08000024); the history
        // shrank since sub0 was read (cleared meanwhile): what was read is all there is.
        if (!aborted_with(e.error(), kSdoAbortNoData)) throw;
        a.sdo.acknowledge();
        break;
      }
    }
    if (info.error_register == 0) continue;
    // A drive in CiA 402 Fault sets 0x1001 for that present fault (e.g. the heartbeat of a
    // master that crashed, 0x1016): not a stored error. It is reported, and the loop starts in
    // fault, cleared by the operator's FAULT_RESET (a drive that refuses NMT start while in
    // Fault shows in its heartbeat state there).
    try {
      info.in_fault = (sdo_read(i, od::kStatusword, 0) & cia402::kSwFault) != 0;
    } catch (const SdoFailure& e) {
      if (!aborted(e.error())) throw;
      a.sdo.acknowledge();  // no statusword by SDO: judged by the register alone
    }
    if (info.in_fault) continue;
    std::string errors;
    for (std::uint32_t e : info.stored_errors) {
      errors += (errors.empty() ? "" : ", ") + hex(e & 0xFFFFU, 4);
      if ((e >> 16) != 0) errors += " (info " + hex(e >> 16, 4) + ")";
    }
    const std::string what = node_name(a.config.node_id) + " has error register 0x1001 = " +
                             hex(info.error_register, 2) + " at start-up (stored errors, newest first: " +
                             (errors.empty() ? std::string("none in 0x1003") : errors) + ")";
    if (!config_.clear_stored_errors) {
      throw std::runtime_error("CANopen start-up: " + what +
                               "; it would refuse NMT start. Find the cause, then clear the errors "
                               "with the drive's tool, or set [drives] clear_stored_errors = true");
    }
    if (count == 0) {
      throw std::runtime_error("CANopen start-up: " + what + "; it has no error history (0x1003) to clear");
    }
    sdo_write(i, od::kPreDefinedErrorField, 0, 0, 1);
    info.errors_cleared = true;
    const auto after = static_cast<std::uint8_t>(sdo_read(i, od::kErrorRegister, 0) & 0xFFU);
    if (after != 0) {
      throw std::runtime_error("CANopen start-up: " + what + "; after clearing 0x1003 the error register is still " +
                               hex(after, 2) + ": the error is present, not only stored");
    }
  }
  // The EMCYs those errors sent at boot-up were reported here: they are not faults of this run.
  wait_and_pump(2);
  for (std::size_t i = 0; i < count_; ++i) {
    axes_[i].state.faults &= ~kFaultEmcy;
    axes_[i].state.active_faults &= ~kFaultEmcy;
  }
}

void Master::wait_for_boot_up() {
  const std::int64_t boot_deadline = monotonic_ns() + config_.boot_timeout_ms * kNsPerMs;
  for (;;) {
    bool all = true;
    for (std::size_t i = 0; i < count_; ++i) all = all && axes_[i].booted;
    if (all) return;
    if (monotonic_ns() > boot_deadline) {
      std::string missing;
      for (std::size_t i = 0; i < count_; ++i) {
        if (!axes_[i].booted) missing += (missing.empty() ? "" : ", ") + std::to_string(axes_[i].config.node_id);
      }
      throw std::runtime_error("CANopen start-up: no boot-up from drive node(s) " + missing + " within " +
                               std::to_string(config_.boot_timeout_ms) +
                               " ms after NMT reset communication (check power, node-ID and bitrate)");
    }
    wait_and_pump(5);
  }
}

// SDO configuration, all drives in parallel, one request outstanding per drive.
void Master::configure_all() {
  for (;;) {
    const std::int64_t now = monotonic_ns();
    bool busy = false;
    for (std::size_t i = 0; i < count_; ++i) {
      Axis& a = axes_[i];
      step_sequence(a, now);
      if (a.configurator.running()) busy = true;
      if (!a.configurator.running() && (a.state.faults & kFaultConfig) != 0) {
        throw SdoFailure(a.sdo.error(), "CANopen start-up: " + a.sdo.error_text("(configuration refused)"));
      }
    }
    if (!busy) return;
    wait_and_pump(2);
  }
}

void Master::release() {
  can_frame f{};
  encode(Heartbeat{config_.master_node_id, NmtState::kOperational}, f);
  transmit(f);  // a fresh heartbeat: the consumers' time starts again before the SDOs
  for (std::size_t i = 0; i < count_; ++i) {
    Axis& a = axes_[i];
    a.watch.expect_operational = false;
    a.nmt_start_pending = false;
    encode(Nmt{NmtCommand::kEnterPreOperational, a.config.node_id}, f);
    transmit(f);
  }
  std::string failed;
  for (std::size_t i = 0; i < count_; ++i) {
    try {
      // Disable voltage by SDO (PDOs no longer reach it): a drive the cycle could not disable
      // is not left powered with nobody commanding it. A no-op for a disabled one.
      sdo_write(i, od::kControlword, 0, cia402::kCmdDisableVoltage, 2);
      sdo_write(i, od::kConsumerHeartbeatTime, 1, 0, 4);
      sdo_write(i, od::kCommunicationCyclePeriod, 0, 0, 4);
    } catch (const std::exception& e) {
      failed += (failed.empty() ? "" : "; ") + std::string(e.what());
    }
  }
  if (!failed.empty()) throw std::runtime_error("CANopen release: " + failed);
}

// ---- SDO (off the RT path) ---------------------------------------------------------------------
void Master::pump_sdo(Axis& a, std::int64_t now_ns) noexcept {
  can_frame f{};
  if (a.sdo.pump(now_ns, f)) transmit(f);
}

void Master::run_transfer(Axis& a) {
  pump_sdo(a, monotonic_ns());
  while (a.sdo.pending()) wait_and_pump(2);
  if (a.sdo.result() != SdoResult::kDone) throw SdoFailure(a.sdo.error(), a.sdo.error_text(nullptr));
  a.sdo.acknowledge();
}

std::uint32_t Master::sdo_read(std::size_t drive, std::uint16_t index, std::uint8_t subindex) {
  if (drive >= count_) throw std::out_of_range("sdo_read: no drive " + std::to_string(drive));
  Axis& a = axes_[drive];
  if (a.configurator.running()) throw std::logic_error(node_name(a.config.node_id) + ": SDO busy with the configuration");
  a.sdo.begin(true, index, subindex, 0, 0);
  run_transfer(a);
  return a.sdo.transfer().value;
}

std::string Master::sdo_read_bytes(std::size_t drive, std::uint16_t index, std::uint8_t subindex) {
  (void)sdo_read(drive, index, subindex);
  return std::string(axes_[drive].sdo.data());
}

void Master::sdo_write_bytes(std::size_t drive, std::uint16_t index, std::uint8_t subindex,
                             std::string_view bytes) {
  if (drive >= count_) throw std::out_of_range("sdo_write_bytes: no drive " + std::to_string(drive));
  Axis& a = axes_[drive];
  if (a.configurator.running()) throw std::logic_error(node_name(a.config.node_id) + ": SDO busy with the configuration");
  if (!a.sdo.begin_bytes(index, subindex, bytes)) {
    throw std::invalid_argument("sdo_write_bytes: 1 .. 256 bytes, not " + std::to_string(bytes.size()));
  }
  run_transfer(a);
}

void Master::sdo_write(std::size_t drive, std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
                       std::uint8_t size) {
  if (drive >= count_) throw std::out_of_range("sdo_write: no drive " + std::to_string(drive));
  if (size < 1 || size > 4) throw std::invalid_argument("sdo_write: size must be 1..4 bytes");
  Axis& a = axes_[drive];
  if (a.configurator.running()) throw std::logic_error(node_name(a.config.node_id) + ": SDO busy with the configuration");
  a.sdo.begin(false, index, subindex, value, size);
  run_transfer(a);
}

// ---- configuration sequencer (start-up and, from the cycle, reconfiguration) -----------------
void Master::begin_sequence(Axis& a) noexcept {
  a.configurator.begin(a.sdo);
  a.nmt_start_pending = false;
  a.watch.expect_operational = false;
  a.state.configured = false;
  a.state.reconfiguring = true;
}

void Master::step_sequence(Axis& a, std::int64_t now_ns) noexcept {
  switch (a.configurator.step(a.sdo, now_ns, *this)) {
    case Configurator::Progress::kFailed: {
      const SdoTransfer& t = a.sdo.transfer();
      a.state.last_sdo_abort = t.abort_code;
      a.state.last_sdo_index = t.index;
      a.state.last_sdo_subindex = t.subindex;
      latch(a, kFaultConfig);
      break;
    }
    case Configurator::Progress::kDone: a.nmt_start_pending = true; break;
    default: break;
  }
  a.state.reconfiguring = a.configurator.running() || a.nmt_start_pending;
}

void Master::send_nmt_start(Axis& a, std::int64_t now_ns) noexcept {
  can_frame f{};
  encode(Nmt{NmtCommand::kStart, a.config.node_id}, f);
  transmit(f);
  a.nmt_start_pending = false;
  a.state.configured = true;
  a.state.reconfiguring = a.configurator.running();
  arm(a.state, a.watch, now_ns);
}

// ---- receive path ------------------------------------------------------------------------
int Master::find(std::uint8_t node) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (axes_[i].config.node_id == node) return static_cast<int>(i);
  }
  return -1;
}

void Master::latch(Axis& a, std::uint32_t bits) noexcept {
  if (bits == 0 || !latch_causes(a.state, bits) || !started_ || !config_.stop_all_on_fault) return;
  if (packing_rpdos_) {
    stop_after_rpdos_ = true;  // not half of the drives now: all of them once the RPDOs are out
    return;
  }
  stop_all();
}

void Master::stop_all() noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (stop_on_fault(axes_[i].state)) axes_[i].fault_stop = true;
  }
}

void Master::latch_all(std::uint32_t bits) noexcept {
  for (std::size_t i = 0; i < count_; ++i) latch(axes_[i], bits);
}

bool Master::any_latched() const noexcept {
  if (bus_.fault) return true;
  for (std::size_t i = 0; i < count_; ++i) {
    if (axes_[i].state.faults != 0) return true;
  }
  return false;
}

void Master::on_boot_up(Axis& a) noexcept {
  ++a.state.boot_ups;
  if (!started_) {
    // During start(): expected. A second boot-up (the power-on one crossed our reset
    // communication) wipes what was configured so far, so the configuration starts over.
    a.booted = true;
    if (a.configurator.running()) begin_sequence(a);
    return;
  }
  // Unexpected: the drive reset or came back after dropping out. Its configuration is gone.
  DriveState& d = a.state;
  d.heartbeat_seen = false;
  d.nmt = NmtState::kPreOperational;
  d.configured = false;
  d.position_valid = false;
  d.tpdo2_valid = false;
  a.watch.expect_operational = false;
  a.cia402.was_enabled = false;
  a.cia402.reset_phase = ResetPhase::kNone;
  latch(a, kFaultRemoteReset);
  if (config_.auto_reconfigure) begin_sequence(a);
}

void Master::on_sdo(Axis& a, const Sdo& sdo) noexcept {
  can_frame f{};
  if (a.sdo.on_response(sdo, f)) transmit(f);
}

void Master::process_error_frame(const can_frame& f) noexcept {
  // The channel follows the controller state from the same frame (Channel::controller_state()).
  ++bus_.error_frames;
  can::ErrorFrame e{};
  if (!can::decode_error_frame(f, e)) return;
  bus_.last_error_classes = static_cast<std::uint16_t>(e.classes & 0xFFFF);
  if (e.restarted) bus_.restarted = true;
  if (e.bus_off) {
    bus_.fault = true;
    latch_all(kFaultBus);
  }
}

void Master::process(const can::RxFrame& rx, std::int64_t now_ns) noexcept {
  const can_frame& f = rx.frame;
  if ((f.can_id & CAN_ERR_FLAG) != 0) return process_error_frame(f);
  ++bus_.frames_received;
  const CobId id = classify(f.can_id);
  const int index = id.node != 0 ? find(id.node) : -1;
  if (index < 0) {
    ++bus_.foreign_frames;
    return;
  }
  Axis& a = axes_[static_cast<std::size_t>(index)];
  DriveState& d = a.state;
  auto malformed = [&] {
    ++d.malformed_frames;
    ++bus_.malformed_frames;
  };
  switch (id.function) {
    case Function::kTpdo1: {
      if (!unpack(f, a.config.tpdo1, d)) return malformed();
      d.position_valid = true;
      d.tpdo1_fresh = true;
      d.tpdo1_timestamp_ns = rx.timestamp_ns;
      a.watch.tpdo1_since_sync = true;
      return;
    }
    case Function::kTpdo2: {
      if (!unpack(f, a.config.tpdo2, d)) return malformed();
      d.tpdo2_valid = true;
      return;
    }
    case Function::kHeartbeat: {
      Heartbeat hb{};
      if (!decode(f, hb)) return malformed();
      if (hb.state == NmtState::kBootUp) return on_boot_up(a);
      latch(a, on_heartbeat(d, a.watch, a.config, hb.state, now_ns));
      return;
    }
    case Function::kEmcy: {
      Emcy e{};
      if (!decode(f, e)) return malformed();
      latch(a, on_emcy(d, e));
      return;
    }
    case Function::kSdoResponse: {
      SdoSegment seg{};
      if (decode_segment_response(f, seg)) {
        can_frame reply{};
        if (a.sdo.on_segment(seg, now_ns, reply)) transmit(reply);
        return;
      }
      if (decode_download_segment_response(f, seg)) {
        can_frame reply{};
        if (a.sdo.on_download_segment_response(seg, now_ns, reply)) transmit(reply);
        return;
      }
      Sdo s{};
      if (!decode(f, s)) return malformed();
      on_sdo(a, s);
      return;
    }
    default:
      ++bus_.foreign_frames;  // RPDO/SDO request/... of our node from someone else
      return;
  }
}

bool Master::unpack(const can_frame& f, const TpdoMapping& m, DriveState& d) noexcept {
  if ((f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0 || f.len != m.bytes()) return false;
  unsigned at = 0;
  for (std::uint8_t e = 0; e < m.count; ++e) {
    const PdoEntry& pe = m.entries[e];
    const unsigned n = pe.bits / 8U;
    std::uint32_t v = 0;
    for (unsigned b = 0; b < n; ++b) v |= static_cast<std::uint32_t>(f.data[at + b]) << (8 * b);
    at += n;
    switch (pe.index) {
      case od::kStatusword: d.statusword = static_cast<std::uint16_t>(v); break;
      case od::kPositionActual: d.position_actual_counts = static_cast<std::int32_t>(v); break;
      case od::kVelocityActual: d.velocity_actual_counts_per_s = static_cast<std::int32_t>(v); break;
      case od::kFollowingErrorActual: d.following_error_actual_counts = static_cast<std::int32_t>(v); break;
      case od::kTorqueActual: d.torque_actual_permille = static_cast<std::int16_t>(v); break;
      case od::kModesOfOperationDisplay: d.mode_display = static_cast<std::int8_t>(v); break;
      case od::kErrorCode: d.error_code = static_cast<std::uint16_t>(v); break;
      default: break;
    }
  }
  return true;
}

void Master::pack_rpdo1(const Axis& a, can_frame& f) noexcept {
  f = can_frame{};
  f.can_id = kCobRpdo1Base + a.config.node_id;
  const PdoMapping& m = a.config.rpdo1;
  unsigned at = 0;
  for (std::uint8_t e = 0; e < m.count; ++e) {
    const PdoEntry& pe = m.entries[e];
    std::uint32_t v = 0;
    if (pe.index == od::kControlword) v = a.state.controlword_sent;
    if (pe.index == od::kTargetPosition) v = static_cast<std::uint32_t>(a.state.target_sent_counts);
    const unsigned n = pe.bits / 8U;  // validate(): whole bytes, 8 at most in all
    for (unsigned b = 0; b < n; ++b) f.data[at + b] = static_cast<std::uint8_t>(v >> (8 * b));
    at += n;
  }
  f.len = static_cast<std::uint8_t>(at);
}

void Master::receive(std::int64_t now_ns) noexcept {
  for (std::size_t i = 0; i < count_; ++i) axes_[i].state.tpdo1_fresh = false;  // "since the last receive()"
  can::RxFrame rx{};
  // Bounded: a flooding bus cannot keep the cycle here forever.
  for (int n = 0; n < 256; ++n) {
    const can::RxStatus s = channel_.receive(rx);
    if (s == can::RxStatus::kNone) break;
    if (s == can::RxStatus::kFailed) continue;
    process(rx, now_ns);
  }
  for (std::size_t i = 0; i < count_; ++i) {
    Axis& a = axes_[i];
    // Once per drive after the frames rather than per TPDO: the divisions of the drives then
    // overlap instead of each stalling its frame.
    refresh_feedback(a.state, a.config.scale, a.config.sto_statusword_bit);
    if (started_) latch(a, check_drive(a.state, a.watch, a.config, config_.not_following_fault_cycles, now_ns));
  }
}

// ---- send path -------------------------------------------------------------------------------
void Master::transmit(const can_frame& frame) noexcept {
  if (channel_.send(frame) == can::TxStatus::kSent) return;
  // The channel counts the drop; repeated ones become the bus fault.
  if (channel_.stats().tx_consecutive_drops >= config_.tx_drop_fault_threshold && started_) {
    bus_.fault = true;
    latch_all(kFaultBus);
  }
}

void Master::step_drive(Axis& a, std::int32_t target_counts) noexcept {
  DriveState& d = a.state;
  const Cia402Input in{d.power,
                       d.request,
                       d.position_actual_counts,
                       d.target_sent_counts,
                       target_counts,
                       config_.max_target_step_counts};
  const Cia402Output out = cia402_step(in, a.cia402);
  a.cia402 = out.memory;
  d.controlword_sent = out.controlword;
  d.target_sent_counts = out.target_counts;
  d.target_limited = out.target_limited;
}

void Master::send(const std::array<double, kMaxDrives>& target_rad, std::int64_t now_ns) noexcept {
  if (!started_) return;
  ++cycle_;
  if (first_cycle_) {
    first_cycle_ = false;
    next_master_heartbeat_ns_ = now_ns;
  }
  // All conversions first: they do not depend on the drives' state, so they overlap.
  std::array<std::int32_t, kMaxDrives> target_counts{};
  for (std::size_t i = 0; i < count_; ++i) target_counts[i] = to_counts(target_rad[i], axes_[i].config.scale);
  can_frame f{};
  packing_rpdos_ = true;
  for (std::size_t i = 0; i < count_; ++i) {
    Axis& a = axes_[i];
    if (a.configurator.running()) step_sequence(a, now_ns);
    if (a.nmt_start_pending) send_nmt_start(a, now_ns);
    const bool watched = a.watch.expect_operational;
    if (watched) {
      latch(a, check_tpdo1(a.state, a.watch, config_.tpdo_timeout_cycles));  // for the last SYNC
      count_reset_sync(a.watch);
    }
    // A reset settles once the drive's own reset and configuration are done and, for a drive
    // whose PDOs are watched, enough SYNCs after it have been checked (reset_saw_enough_syncs):
    // a cause removed just before the reset (a silent drive answering again) is unlatched, not
    // kept because the reset ended before the drive's first answer arrived. Bounded: the CiA 402
    // reset and the SDO sequence end by themselves, the SYNC count with tpdo_timeout_cycles.
    settle_reset(a.state, a.watch,
                 a.cia402.reset_phase == ResetPhase::kNone && !a.configurator.running() && !a.nmt_start_pending &&
                     (!watched || reset_saw_enough_syncs(a.state, a.watch, config_.tpdo_timeout_cycles)));
    a.state.resetting = a.watch.clearing;
    if (!watched) continue;
    // No setpoint before the actual position is known: the target would be a guess.
    if (!a.state.position_valid) continue;
    step_drive(a, target_counts[i]);
    pack_rpdo1(a, f);
    transmit(f);
  }
  packing_rpdos_ = false;
  if (stop_after_rpdos_) {
    stop_after_rpdos_ = false;
    stop_all();
  }
  Sync sync{};
  if (config_.sync_counter_overflow != 0) {
    sync_counter_ = sync_counter_ >= config_.sync_counter_overflow ? 1 : static_cast<std::uint8_t>(sync_counter_ + 1);
    sync.has_counter = true;
    sync.counter = sync_counter_;
  }
  encode(sync, f);
  transmit(f);
  if (now_ns >= next_master_heartbeat_ns_) {
    encode(Heartbeat{config_.master_node_id, NmtState::kOperational}, f);
    transmit(f);
    next_master_heartbeat_ns_ = now_ns + static_cast<std::int64_t>(config_.master_heartbeat_ms) * kNsPerMs;
  }
}

void Master::snapshot(DriveStates& out) const noexcept {
  out.count = count_;
  out.cycle = cycle_;
  out.sync_counter = sync_counter_;
  out.bus = bus_;
  const can::EndpointStats& link = channel_.stats();
  out.bus.controller = channel_.controller_state();
  out.bus.tx_frames = link.tx_frames;
  out.bus.tx_dropped = link.tx_dropped;
  out.bus.tx_failures = link.tx_failures;
  out.bus.tx_consecutive_drops = link.tx_consecutive_drops;
  out.bus.rx_kernel_drops = link.rx_kernel_drops;
  out.any_fault = bus_.fault;
  out.all_enabled = count_ > 0;
  for (std::size_t i = 0; i < count_; ++i) {
    const DriveState& d = axes_[i].state;
    out.drives[i] = d;
    if (d.faults != 0) out.any_fault = true;
    if (!(d.operation_enabled && d.following_target && d.configured)) out.all_enabled = false;
  }
}

void Master::cycle(const std::array<double, kMaxDrives>& target_rad, std::int64_t now_ns,
                   DriveStates& out) noexcept {
  receive(now_ns);
  send(target_rad, now_ns);
  snapshot(out);
}

void Master::cycle(const std::array<double, kMaxDrives>& target_rad, DriveStates& out) noexcept {
  cycle(target_rad, monotonic_ns(), out);
}

// ---- requests ----------------------------------------------------------------------------
void Master::request(std::size_t drive, Request r) noexcept {
  if (drive >= count_) return;
  Axis& a = axes_[drive];
  // The loop may still ask for enable after a fault stopped the drives: that is no reason to
  // move again while the fault is latched.
  if (r == Request::kEnable && a.fault_stop && any_latched()) return;
  a.fault_stop = false;
  a.state.request = r;
}

void Master::request_all(Request r) noexcept {
  for (std::size_t i = 0; i < count_; ++i) request(i, r);
}

bool Master::bus_condition_present() const noexcept {
  // The bus condition is global: present while bus-off or while TX keeps failing.
  return channel_.controller_state() == can::ControllerState::kBusOff ||
         channel_.stats().tx_consecutive_drops >= config_.tx_drop_fault_threshold;
}

void Master::fault_reset(std::size_t drive) noexcept {
  if (drive >= count_) return;
  Axis& a = axes_[drive];
  DriveState& d = a.state;
  if (!bus_condition_present()) {
    d.active_faults &= ~kFaultBus;
    bus_.fault = false;
    bus_.restarted = false;
  }
  d.active_faults &= ~kFaultEmcy;  // an EMCY is acknowledged by the reset
  begin_reset(d, a.watch);
  // A drive that reset, left Operational or failed its configuration is configured again; so
  // is one whose heartbeat is lost: it may have rebooted with its boot-up lost (a full TX queue,
  // a disturbed bus) and sit in Pre-operational with its producer time back at 0, saying
  // nothing (CiA 302: an error-control event boots the slave again). The sequence starts with
  // NMT enter pre-operational, so it is safe for a drive that is still there.
  if (!a.configurator.running() && !a.nmt_start_pending &&
      (!d.configured || (d.faults & (kFaultNmtState | kFaultConfig | kFaultHeartbeat)) != 0)) {
    begin_sequence(a);
    d.faults &= ~kFaultConfig;
    d.active_faults &= ~kFaultConfig;
  }
  if (d.position_valid && in_fault(d)) a.cia402.reset_phase = ResetPhase::kLow;
}

void Master::fault_reset_all() noexcept {
  for (std::size_t i = 0; i < count_; ++i) fault_reset(i);
}

}  // namespace tau::canopen
