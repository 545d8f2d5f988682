#include "tau/canopen/configurator.hpp"

#include "tau/canopen/frames.hpp"
#include "tau/canopen/objects.hpp"

namespace tau::canopen {
namespace {

class StepWriter {
 public:
  explicit StepWriter(SdoSteps& steps) noexcept : steps_(steps) {}
  // Past the list's room nothing is added (validate() refuses more parameters than it holds).
  void write(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) noexcept {
    if (steps_.count < SdoSteps::kMax) steps_.steps[steps_.count++] = SdoStep{false, index, sub, size, value};
  }
  void read(std::uint16_t index, std::uint8_t sub, std::uint32_t expect, std::uint8_t size,
            std::uint32_t mask = 0xFFFFFFFFU, const char* what = "") noexcept {
    if (steps_.count < SdoSteps::kMax) steps_.steps[steps_.count++] = SdoStep{true, index, sub, size, expect, mask, what};
  }
  // A read asked again until it holds, for up to `ms`; past that it fails, or (quietly) goes on.
  void poll(std::uint16_t index, std::uint8_t sub, std::uint32_t expect, std::uint8_t size,
            std::uint32_t mask, std::uint16_t ms, bool quietly, const char* what) noexcept {
    if (steps_.count < SdoSteps::kMax) {
      steps_.steps[steps_.count++] = SdoStep{true, index, sub, size, expect, mask, what, ms, quietly};
    }
  }

 private:
  SdoSteps& steps_;
};

constexpr std::uint32_t kNoRtr = 1U << 30;  ///< PDO COB-ID bit 30: no RTR allowed

struct Pdo {
  std::uint16_t communication = 0;
  std::uint16_t mapping = 0;
  std::uint32_t cob = 0;
  std::uint8_t type = 0;  ///< transmission type; 0 = this PDO is off
  TpdoMapping map{};
};

// PDOs (CiA 301 procedure): disable (COB-ID bit 31), transmission type, mapping count 0,
// entries, count, enable. Synchronous: RPDO1 type 1 (latched at the next SYNC), TPDO1 every
// SYNC, TPDO2 every n-th SYNC.
// A TPDO's COB-ID keeps bit 30 set (no RTR: we never poll a TPDO, and a device without RTR
// support refuses it cleared); an RPDO's bit 30 is reserved (0).
void write_pdo(StepWriter& w, const Pdo& p, bool write_mapping) noexcept {
  constexpr std::uint32_t kInvalid = 0x80000000U;
  if (p.type == 0) {  // TPDO2 off
    w.write(p.communication, 1, kInvalid | p.cob, 4);
    return;
  }
  if (!write_mapping) {
    if (p.communication == od::kTpdo2Communication) w.write(p.communication, 2, p.type, 1);
    return;
  }
  w.write(p.communication, 1, kInvalid | p.cob, 4);
  w.write(p.communication, 2, p.type, 1);
  w.write(p.mapping, 0, 0, 1);
  for (std::uint8_t e = 0; e < p.map.count; ++e) {
    const PdoEntry& pe = p.map.entries[e];
    w.write(p.mapping, static_cast<std::uint8_t>(e + 1),
            (static_cast<std::uint32_t>(pe.index) << 16) | (static_cast<std::uint32_t>(pe.subindex) << 8) | pe.bits, 4);
  }
  w.write(p.mapping, 0, p.map.count, 1);
  w.write(p.communication, 1, p.cob, 4);
}

}  // namespace

SdoSteps build_steps(const DriveConfig& d, const MasterConfig& c) {
  SdoSteps steps;
  StepWriter w(steps);
  InterpolationPeriod ip;
  (void)interpolation_period(c.cycle_period_ns, ip);  // representable: validate() checked it
  const auto period_us = static_cast<std::uint32_t>(c.cycle_period_ns / 1000);
  // What the node is, before anything is written to it (CiA 302-2 boot-up checks).
  w.read(od::kDeviceType, 0, od::kDeviceTypeCia402Servo & 0xFFFFU, 4, 0xFFFFU,
         "device type: the low 16 bits must be 402, a CiA 402 drive");
  if (d.vendor_id != 0) w.read(od::kIdentity, 1, d.vendor_id, 4, 0xFFFFFFFFU, "vendor-ID");
  if (d.product_code != 0) w.read(od::kIdentity, 2, d.product_code, 4, 0xFFFFFFFFU, "product code");
  if (d.revision != 0) w.read(od::kIdentity, 3, d.revision, 4, 0xFFFFFFFFU, "revision number");
  w.read(od::kSupportedDriveModes, 0, 1U << 7, 4, 1U << 7,
         "supported drive modes: bit 7, cyclic synchronous position");
  // Its power stage down, by SDO (the drive is in Pre-operational: PDOs do not reach it): a
  // drive still enabled (its master lost, its PDOs gone while the bus was down) would refuse
  // parameters (0x60C2, mappings) and hold its last target with nobody watching. Quick stop
  // first: a drive still moving brakes on its quick-stop ramp (0x605A 1..3 end in Switch on
  // disabled by themselves); then disable voltage, which also ends a Quick stop active that
  // holds (0x605A 5..7). In any other state both are no-ops (Fault stays Fault).
  w.write(od::kControlword, 0, cia402::kCmdQuickStop, 2);
  w.poll(od::kStatusword, 0, 0, 2, cia402::kSwOperationEnabled, c.quick_stop_wait_ms, true,
         "statusword bit 2 (operation enabled) after quick stop");
  w.write(od::kControlword, 0, cia402::kCmdDisableVoltage, 2);
  w.poll(od::kStatusword, 0, 0, 2, cia402::kSwOperationEnabled, c.quick_stop_wait_ms, false,
         "statusword bit 2 (operation enabled): the drive stays enabled after quick stop and "
         "disable voltage (controlword 0x0002, 0x0000 by SDO)");
  // The drive's own parameters (its DCF, [drives.N.sdo]), in their order, before the master's
  // objects: a factor or limit they set is in force when the mode and the window are written.
  for (const ParameterWrite& p : d.parameters) w.write(p.index, p.subindex, p.value, p.size);
  // The drive's own stop at the arm's limits (and a DCF's 0x607D is overridden): read back,
  // so a drive that clamps or ignores them is refused before it moves.
  if (d.position_limit_min_counts != 0 || d.position_limit_max_counts != 0) {
    const auto lo = static_cast<std::uint32_t>(d.position_limit_min_counts);
    const auto hi = static_cast<std::uint32_t>(d.position_limit_max_counts);
    w.write(od::kSoftwarePositionLimit, 1, lo, 4);
    w.write(od::kSoftwarePositionLimit, 2, hi, 4);
    w.read(od::kSoftwarePositionLimit, 1, lo, 4, 0xFFFFFFFFU,
           "software position limit min (0x607D:1) as written");
    w.read(od::kSoftwarePositionLimit, 2, hi, 4, 0xFFFFFFFFU,
           "software position limit max (0x607D:2) as written");
  }
  if (c.sync_counter_overflow != 0) {
    w.write(od::kCommunicationCyclePeriod, 0, 0, 4);  // 0x1019 may only change while 0x1006 = 0
    w.write(od::kSyncCounterOverflow, 0, c.sync_counter_overflow, 1);
  }
  w.write(od::kModesOfOperation, 0, static_cast<std::uint8_t>(cia402::kModeCyclicSyncPosition), 1);
  w.read(od::kModesOfOperationDisplay, 0, static_cast<std::uint8_t>(cia402::kModeCyclicSyncPosition), 1);
  w.write(od::kInterpolationTimePeriod, 1, ip.value, 1);
  w.write(od::kInterpolationTimePeriod, 2, static_cast<std::uint8_t>(ip.exponent), 1);
  w.write(od::kCommunicationCyclePeriod, 0, c.drive_sync_supervision ? period_us : 0U, 4);
  w.write(od::kFollowingErrorWindow, 0, d.following_error_window_counts, 4);
  w.write(od::kFollowingErrorTimeout, 0, d.following_error_timeout_ms, 2);
  w.write(od::kAbortConnectionOption, 0, static_cast<std::uint16_t>(d.abort_connection_option), 2);
  w.write(od::kConsumerHeartbeatTime, 1,
          (static_cast<std::uint32_t>(c.master_node_id) << 16) | c.drive_consumer_timeout_ms, 4);
  const Pdo pdos[] = {
      {od::kRpdo1Communication, od::kRpdo1Mapping, kCobRpdo1Base + d.node_id, 1, d.rpdo1},
      {od::kTpdo1Communication, od::kTpdo1Mapping, kNoRtr | (kCobTpdo1Base + d.node_id), 1, d.tpdo1},
      {od::kTpdo2Communication, od::kTpdo2Mapping, kNoRtr | (kCobTpdo2Base + d.node_id),
       d.tpdo2_every_n_syncs, d.tpdo2},
  };
  for (const Pdo& p : pdos) write_pdo(w, p, c.write_pdo_mapping);
  w.write(od::kProducerHeartbeatTime, 0, d.heartbeat_producer_ms, 2);
  return steps;
}

void Configurator::begin(SdoClient& sdo) noexcept {
  running_ = true;
  preop_pending_ = true;
  next_ = 0;
  step_begun_ = false;
  poll_at_ns_ = 0;
  sdo.reset();
}

Configurator::Progress Configurator::step(SdoClient& sdo, std::int64_t now_ns, FrameSink& sink) noexcept {
  if (!running_) return Progress::kIdle;
  can_frame f{};
  if (preop_pending_) {
    encode(Nmt{NmtCommand::kEnterPreOperational, node_id_}, f);
    sink.transmit(f);
    preop_pending_ = false;
  }
  if (sdo.pending()) {
    if (sdo.pump(now_ns, f)) sink.transmit(f);
    if (sdo.pending()) return Progress::kBusy;
  }
  const SdoTransfer& t = sdo.transfer();
  if (t.result == SdoResult::kDone && t.read) {
    // A server may answer an expedited upload without the size (CiA 301): the object's own
    // size says which bytes count.
    const SdoStep& s = steps_.steps[next_];
    const std::uint32_t bytes = s.size >= 4 ? 0xFFFFFFFFU : (1U << (8U * s.size)) - 1U;
    if ((t.value & bytes & s.mask) != (s.value & s.mask)) {
      const bool waiting = s.poll_ms > 0 && now_ns - step_began_ns_ < s.poll_ms * kNsPerMs;
      if (waiting) {
        sdo.acknowledge();  // asked again after the poll period
        poll_at_ns_ = now_ns + kPollPeriodNs;
        return Progress::kBusy;
      }
      if (!s.give_up_quietly) sdo.mark_mismatch(s.value, s.mask, s.what);
    }
  }
  if (sdo.failed()) {
    running_ = false;
    return Progress::kFailed;
  }
  if (t.result == SdoResult::kDone) {
    ++next_;
    step_begun_ = false;
    sdo.acknowledge();
  }
  if (next_ >= steps_.count) {
    running_ = false;
    return Progress::kDone;
  }
  if (now_ns < poll_at_ns_) return Progress::kBusy;
  if (!step_begun_) {
    step_begun_ = true;
    step_began_ns_ = now_ns;
  }
  const SdoStep& s = steps_.steps[next_];
  sdo.begin(s.read, s.index, s.subindex, s.read ? 0 : s.value, s.size);
  if (sdo.pump(now_ns, f)) sink.transmit(f);
  return Progress::kBusy;
}

}  // namespace tau::canopen
