#include "tau/canopen/master.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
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

constexpr std::int64_t kMs = 1'000'000;

std::string hex(std::uint32_t v, int digits) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*X", digits, v);
  return b;
}

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("master config: " + what); }

}  // namespace

std::size_t describe_faults(std::uint32_t faults, char* buffer, std::size_t size) noexcept {
  static constexpr struct {
    std::uint32_t bit;
    const char* name;
  } kNames[] = {
      {kFaultDrive, "drive fault"},           {kFaultEmcy, "EMCY"},
      {kFaultHeartbeat, "heartbeat lost"},     {kFaultSilent, "TPDO silent"},
      {kFaultFollowingError, "following error"}, {kFaultNmtState, "not operational"},
      {kFaultRemoteReset, "drive reset"},      {kFaultConfig, "configuration failed"},
      {kFaultBus, "bus"},                      {kFaultNotFollowing, "target ignored"},
  };
  if (size == 0) return 0;
  buffer[0] = '\0';
  std::size_t used = 0;
  for (const auto& n : kNames) {
    if ((faults & n.bit) == 0) continue;
    const int w = std::snprintf(buffer + used, size - used, "%s%s", used == 0 ? "" : ", ", n.name);
    if (w < 0) break;
    used += static_cast<std::size_t>(w);
    if (used >= size) {
      used = size - 1;
      break;
    }
  }
  return used;
}

// ---- configuration ---------------------------------------------------------------------------
Master::Master(const MasterConfig& config, Channel& channel) : config_(config), channel_(channel) {
  const MasterConfig& c = config_;
  if (c.drives.empty() || c.drives.size() > kMaxDrives) {
    bad("drives: " + std::to_string(c.drives.size()) + " configured, give 1 to " +
        std::to_string(kMaxDrives));
  }
  if (!valid_node_id(c.master_node_id)) {
    bad("master_node_id " + std::to_string(c.master_node_id) + " is not a node-ID 1..127");
  }
  if (c.cycle_period_ns <= 0 || c.cycle_period_ns % 1000 != 0) {
    bad("cycle_period_ns " + std::to_string(c.cycle_period_ns) +
        " must be a positive whole number of microseconds (0x1006 is in us)");
  }
  // 0x60C2: period = value * 10^exponent s, value U8.
  bool represented = false;
  for (int e = -3; e >= -6 && !represented; --e) {
    std::int64_t unit_ns = 1;
    for (int i = 0; i < 9 + e; ++i) unit_ns *= 10;
    if (c.cycle_period_ns % unit_ns == 0 && c.cycle_period_ns / unit_ns <= 255) {
      interpolation_value_ = static_cast<std::uint8_t>(c.cycle_period_ns / unit_ns);
      interpolation_exponent_ = static_cast<std::int8_t>(e);
      represented = true;
    }
  }
  if (!represented) {
    bad("cycle_period_ns " + std::to_string(c.cycle_period_ns) +
        " cannot be written to 0x60C2 (value 1..255 x 10^-3..10^-6 s); use e.g. 1, 2 or 4 ms");
  }
  if (c.sync_counter_overflow == 1 || c.sync_counter_overflow > 240) {
    bad("sync_counter_overflow " + std::to_string(c.sync_counter_overflow) +
        " must be 0 (no counter) or 2..240 (CiA 301 0x1019)");
  }
  if (c.master_heartbeat_ms == 0 || c.drive_consumer_timeout_ms <= c.master_heartbeat_ms) {
    bad("drive_consumer_timeout_ms (" + std::to_string(c.drive_consumer_timeout_ms) +
        ") must exceed master_heartbeat_ms (" + std::to_string(c.master_heartbeat_ms) +
        "), e.g. 3x, and the heartbeat must be on");
  }
  if (c.sdo_timeout_ms == 0 || c.boot_timeout_ms == 0 || c.tpdo_timeout_cycles == 0 ||
      c.tx_drop_fault_threshold == 0 || c.not_following_fault_cycles == 0) {
    bad("sdo_timeout_ms, boot_timeout_ms, tpdo_timeout_cycles, not_following_fault_cycles and "
        "tx_drop_fault_threshold must be > 0");
  }
  if (c.max_target_step_counts < 0) bad("max_target_step_counts must be >= 0 (0 = no limit)");
  if (!(c.tcp_radius_max_m > 0.0) || !(c.max_tcp_per_count_m > 0.0)) {
    bad("tcp_radius_max_m and max_tcp_per_count_m must be > 0");
  }
  count_ = c.drives.size();
  unsigned tpdo2_every = 0;
  std::uint32_t fastest_heartbeat_ms = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    const DriveConfig& d = c.drives[i];
    const std::string name = "drives[" + std::to_string(i) + "]";
    if (!valid_node_id(d.node_id)) bad(name + ".node_id " + std::to_string(d.node_id) + " is not 1..127");
    if (d.node_id == c.master_node_id) {
      bad(name + ".node_id " + std::to_string(d.node_id) + " is the master's node-ID; change one");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (c.drives[j].node_id == d.node_id) {
        bad(name + ".node_id " + std::to_string(d.node_id) + " is used twice; give every drive its own");
      }
    }
    if (!std::isfinite(d.scale.counts_per_rad) || d.scale.counts_per_rad <= 0.0) {
      bad(name + ".counts_per_rad must be a positive number");
    }
    const double tcp_m = tcp_per_count_m(d.scale.counts_per_rad, c.tcp_radius_max_m);
    if (tcp_m > c.max_tcp_per_count_m) {
      char b[256];
      std::snprintf(b, sizeof b,
                    "%s.counts_per_rad %.6g gives %.3g um TCP motion per count at %.2f m, above "
                    "the %.3g um limit; configure at least %.6g counts/rad (encoder x gear)",
                    name.c_str(), d.scale.counts_per_rad, tcp_m * 1e6, c.tcp_radius_max_m,
                    c.max_tcp_per_count_m * 1e6, c.tcp_radius_max_m / c.max_tcp_per_count_m);
      bad(b);
    }
    const double range = std::numbers::pi * d.scale.counts_per_rad + std::fabs(double(d.scale.zero_offset_counts));
    if (range >= 2147483647.0) {
      bad(name + ".counts_per_rad and zero_offset_counts overflow int32 counts within +-pi rad");
    }
    if (d.heartbeat_producer_ms == 0 || d.heartbeat_timeout_ms <= d.heartbeat_producer_ms) {
      bad(name + ".heartbeat_timeout_ms (" + std::to_string(d.heartbeat_timeout_ms) +
          ") must exceed heartbeat_producer_ms (" + std::to_string(d.heartbeat_producer_ms) +
          "), e.g. 3x, and the producer must be on");
    }
    if (d.tpdo2_every_n_syncs > 240) bad(name + ".tpdo2_every_n_syncs must be 0..240");
    for (int k = 1; k <= 2; ++k) {
      const TpdoMapping& m = k == 1 ? d.tpdo1 : d.tpdo2;
      const std::string what = name + ".tpdo" + std::to_string(k);
      if (m.count == 0 || m.count > m.entries.size()) bad(what + ": give 1 to 8 mapped objects");
      unsigned bits = 0;
      bool statusword = false;
      bool position = false;
      for (std::uint8_t e = 0; e < m.count; ++e) {
        const PdoEntry& pe = m.entries[e];
        unsigned want = 0;
        switch (pe.index) {
          case 0x6041: want = 16; statusword = true; break;
          case 0x6064: want = 32; position = true; break;
          case 0x606C: case 0x60F4: want = 32; break;
          case 0x6077: case 0x603F: want = 16; break;
          case 0x6061: want = 8; break;
          default: break;
        }
        if (want == 0 || pe.subindex != 0 || pe.bits != want) {
          bad(what + " entry " + std::to_string(e) + " " + hex(pe.index, 4) + ":" + std::to_string(pe.subindex) +
              "/" + std::to_string(pe.bits) +
              " bits is not an object the master decodes (0x6041/16, 0x6064/32, 0x606C/32, 0x60F4/32, "
              "0x6077/16, 0x6061/8, 0x603F/16, subindex 0)");
        }
        bits += want;
      }
      if (bits > 64) bad(what + ": " + std::to_string(bits) + " bits mapped, a classic CAN PDO holds 64");
      if (k == 1 && (!statusword || !position)) {
        bad(what + " must carry 0x6041 (statusword) and 0x6064 (position actual): the cycle needs both");
      }
    }
    if (d.abort_connection_option > 3) {
      bad(name + ".abort_connection_option must be 0..3 (or negative, manufacturer-specific)");
    }
    if (d.tpdo2_every_n_syncs > 0 && (tpdo2_every == 0 || d.tpdo2_every_n_syncs < tpdo2_every)) {
      tpdo2_every = d.tpdo2_every_n_syncs;
    }
    if (fastest_heartbeat_ms == 0 || d.heartbeat_producer_ms < fastest_heartbeat_ms) {
      fastest_heartbeat_ms = d.heartbeat_producer_ms;
    }
    axes_[i].config = d;
    build_steps(axes_[i]);
  }
  budget_input_.drives = static_cast<unsigned>(count_);
  budget_input_.cycle_hz = 1e9 / static_cast<double>(c.cycle_period_ns);
  budget_input_.bitrate = c.bitrate;
  budget_input_.sync_counter = c.sync_counter_overflow != 0;
  budget_input_.tpdo2_every_n_syncs = tpdo2_every;
  budget_input_.tpdo1_bytes = 0;
  budget_input_.tpdo2_bytes = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    budget_input_.tpdo1_bytes = std::max(budget_input_.tpdo1_bytes, c.drives[i].tpdo1.bytes());
    if (c.drives[i].tpdo2_every_n_syncs > 0) {
      budget_input_.tpdo2_bytes = std::max(budget_input_.tpdo2_bytes, c.drives[i].tpdo2.bytes());
    }
  }
  budget_input_.drive_heartbeat_ms = fastest_heartbeat_ms;
  budget_input_.master_heartbeat_ms = c.master_heartbeat_ms;
  budget_ = check_bus_budget(budget_input_);  // throws with the figure
}

void Master::build_steps(Axis& axis) const {
  const DriveConfig& d = axis.config;
  std::size_t n = 0;
  auto write = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) {
    axis.steps[n++] = SdoStep{false, index, sub, size, value};
  };
  auto read = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t expect, std::uint8_t size) {
    axis.steps[n++] = SdoStep{true, index, sub, size, expect};
  };
  const auto period_us = static_cast<std::uint32_t>(config_.cycle_period_ns / 1000);
  if (config_.sync_counter_overflow != 0) {
    write(od::kCommunicationCyclePeriod, 0, 0, 4);  // 0x1019 may only change while 0x1006 = 0
    write(od::kSyncCounterOverflow, 0, config_.sync_counter_overflow, 1);
  }
  write(od::kModesOfOperation, 0, static_cast<std::uint8_t>(cia402::kModeCyclicSyncPosition), 1);
  read(od::kModesOfOperationDisplay, 0, static_cast<std::uint8_t>(cia402::kModeCyclicSyncPosition), 1);
  write(od::kInterpolationTimePeriod, 1, interpolation_value_, 1);
  write(od::kInterpolationTimePeriod, 2, static_cast<std::uint8_t>(interpolation_exponent_), 1);
  write(od::kCommunicationCyclePeriod, 0, config_.drive_sync_supervision ? period_us : 0U, 4);
  write(od::kFollowingErrorWindow, 0, d.following_error_window_counts, 4);
  write(od::kFollowingErrorTimeout, 0, d.following_error_timeout_ms, 2);
  write(od::kAbortConnectionOption, 0, static_cast<std::uint16_t>(d.abort_connection_option), 2);
  write(od::kConsumerHeartbeatTime, 1,
        (static_cast<std::uint32_t>(config_.master_node_id) << 16) | config_.drive_consumer_timeout_ms, 4);
  // PDOs (CiA 301 procedure): disable (COB-ID bit 31), transmission type, mapping count 0,
  // entries, count, enable. Synchronous: RPDO1 type 1 (latched at the next SYNC), TPDO1 every
  // SYNC, TPDO2 every n-th SYNC.
  constexpr std::uint32_t kInvalid = 0x80000000U;
  struct Pdo {
    std::uint16_t communication = 0;
    std::uint16_t mapping = 0;
    std::uint32_t cob = 0;
    std::uint8_t type = 0;
    TpdoMapping map{};
  };
  TpdoMapping rpdo1;  // fixed: the master sends exactly controlword + target
  rpdo1.entries[0] = {0x6040, 0, 16};
  rpdo1.entries[1] = {0x607A, 0, 32};
  rpdo1.count = 2;
  const Pdo pdos[] = {
      {od::kRpdo1Communication, od::kRpdo1Mapping, kCobRpdo1Base + d.node_id, 1, rpdo1},
      {od::kTpdo1Communication, od::kTpdo1Mapping, kCobTpdo1Base + d.node_id, 1, d.tpdo1},
      {od::kTpdo2Communication, od::kTpdo2Mapping, kCobTpdo2Base + d.node_id, d.tpdo2_every_n_syncs, d.tpdo2},
  };
  for (const Pdo& p : pdos) {
    if (p.type == 0) {  // TPDO2 off
      write(p.communication, 1, kInvalid | p.cob, 4);
      continue;
    }
    if (!config_.write_pdo_mapping) {
      if (p.communication == od::kTpdo2Communication) write(p.communication, 2, p.type, 1);
      continue;
    }
    write(p.communication, 1, kInvalid | p.cob, 4);
    write(p.communication, 2, p.type, 1);
    write(p.mapping, 0, 0, 1);
    for (std::uint8_t e = 0; e < p.map.count; ++e) {
      const PdoEntry& pe = p.map.entries[e];
      write(p.mapping, static_cast<std::uint8_t>(e + 1),
            (static_cast<std::uint32_t>(pe.index) << 16) | (static_cast<std::uint32_t>(pe.subindex) << 8) | pe.bits, 4);
    }
    write(p.mapping, 0, p.map.count, 1);
    write(p.communication, 1, p.cob, 4);
  }
  write(od::kProducerHeartbeatTime, 0, d.heartbeat_producer_ms, 2);
  axis.step_count = n;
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

std::string Master::node_name(const Axis& axis) const {
  return "drive node " + std::to_string(axis.config.node_id);
}

std::string Master::transfer_error(const Axis& a, const char* what) const {
  const SdoTransfer& t = a.sdo;
  std::string s = node_name(a) + ": SDO " + (t.read ? "read " : "write ") + hex(t.index, 4) + ":" +
                  hex(t.subindex, 2).substr(2);
  if (!t.read) s += " = " + std::to_string(t.value);
  switch (t.result) {
    case SdoResult::kAborted:
      s += " aborted with " + hex(t.abort_code, 8) + " (" + std::string(sdo_abort_text(t.abort_code)) + ")";
      break;
    case SdoResult::kTimedOut:
      s += ": no response within " + std::to_string(config_.sdo_timeout_ms) + " ms (" +
           std::to_string(config_.sdo_retries + 1) + " tries)";
      break;
    case SdoResult::kMismatch: s += ": read back " + std::to_string(t.value) + ", expected another value"; break;
    default: s += ": failed"; break;
  }
  return s + (what != nullptr ? std::string(" ") + what : std::string());
}

// ---- start-up (off the RT path) ------------------------------------------------------------------
void Master::wait_and_pump(int timeout_ms) {
  channel_.wait_readable(timeout_ms);
  const std::int64_t now = monotonic_ns();
  receive(now);
  for (std::size_t i = 0; i < count_; ++i) pump_transfer(axes_[i], now);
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
  const std::int64_t boot_deadline = monotonic_ns() + config_.boot_timeout_ms * kMs;
  for (;;) {
    bool all = true;
    for (std::size_t i = 0; i < count_; ++i) all = all && axes_[i].booted;
    if (all) break;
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
  for (std::size_t i = 0; i < count_; ++i) {
    // The boot-up above is expected, not a fault.
    axes_[i].faults = 0;
    axes_[i].active = 0;
    begin_sequence(axes_[i]);
  }
  // SDO configuration, all drives in parallel, one request outstanding per drive.
  for (;;) {
    const std::int64_t now = monotonic_ns();
    bool busy = false;
    for (std::size_t i = 0; i < count_; ++i) {
      Axis& a = axes_[i];
      step_sequence(a, now);
      if (a.sequencing) busy = true;
      if (!a.sequencing && (a.faults & kFaultConfig) != 0) {
        throw std::runtime_error("CANopen start-up: " + transfer_error(a, "(configuration refused)"));
      }
    }
    if (!busy) break;
    wait_and_pump(2);
  }
  started_ = true;
  first_cycle_ = true;
}

// ---- SDO client ---------------------------------------------------------------------------
void Master::begin_transfer(Axis& a, bool read, std::uint16_t index, std::uint8_t subindex,
                            std::uint32_t value, std::uint8_t size) noexcept {
  a.sdo = SdoTransfer{};
  a.sdo.result = SdoResult::kPending;
  a.sdo.read = read;
  a.sdo.index = index;
  a.sdo.subindex = subindex;
  a.sdo.value = value;
  a.sdo.size = size;
  a.sdo.retries_left = config_.sdo_retries;
}

void Master::pump_transfer(Axis& a, std::int64_t now_ns) noexcept {
  SdoTransfer& t = a.sdo;
  if (t.result != SdoResult::kPending) return;
  if (t.sent && now_ns < t.deadline_ns) return;
  if (t.sent) {  // timed out
    if (t.retries_left == 0) {
      t.result = SdoResult::kTimedOut;
      t.abort_code = kSdoAbortTimeout;
      can_frame f{};
      encode(Sdo{a.config.node_id, SdoKind::kAbortByClient, t.index, t.subindex, 0, kSdoAbortTimeout}, f);
      transmit(f);
      return;
    }
    --t.retries_left;
  }
  can_frame f{};
  if (t.read) {
    encode(Sdo{a.config.node_id, SdoKind::kUploadRequest, t.index, t.subindex, 0, 0}, f);
  } else {
    encode(Sdo{a.config.node_id, SdoKind::kDownloadRequest, t.index, t.subindex, t.size, t.value}, f);
  }
  transmit(f);
  t.sent = true;
  t.deadline_ns = now_ns + static_cast<std::int64_t>(config_.sdo_timeout_ms) * kMs;
}

void Master::on_sdo(Axis& a, const Sdo& sdo) noexcept {
  SdoTransfer& t = a.sdo;
  if (t.result != SdoResult::kPending || !t.sent) return;  // stale or unsolicited
  if (sdo.index != t.index || sdo.subindex != t.subindex) return;
  switch (sdo.kind) {
    case SdoKind::kAbortByServer:
      t.result = SdoResult::kAborted;
      t.abort_code = sdo.value;
      break;
    case SdoKind::kDownloadResponse:
      if (!t.read) t.result = SdoResult::kDone;
      break;
    case SdoKind::kUploadResponse:
      if (t.read) {
        t.value = sdo.value;
        t.result = SdoResult::kDone;
      }
      break;
    case SdoKind::kUploadSegmented: {
      // Only expedited transfers are supported: abort the segmented one.
      t.result = SdoResult::kAborted;
      t.abort_code = kSdoAbortCommand;
      can_frame f{};
      encode(Sdo{a.config.node_id, SdoKind::kAbortByClient, t.index, t.subindex, 0, kSdoAbortCommand}, f);
      transmit(f);
      break;
    }
    default: break;
  }
}

std::uint32_t Master::sdo_read(std::size_t drive, std::uint16_t index, std::uint8_t subindex) {
  if (drive >= count_) throw std::out_of_range("sdo_read: no drive " + std::to_string(drive));
  Axis& a = axes_[drive];
  if (a.sequencing) throw std::logic_error(node_name(a) + ": SDO busy with the configuration");
  begin_transfer(a, true, index, subindex, 0, 0);
  pump_transfer(a, monotonic_ns());
  while (a.sdo.result == SdoResult::kPending) wait_and_pump(2);
  if (a.sdo.result != SdoResult::kDone) throw std::runtime_error(transfer_error(a, nullptr));
  a.sdo.result = SdoResult::kIdle;
  return a.sdo.value;
}

void Master::sdo_write(std::size_t drive, std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
                       std::uint8_t size) {
  if (drive >= count_) throw std::out_of_range("sdo_write: no drive " + std::to_string(drive));
  if (size < 1 || size > 4) throw std::invalid_argument("sdo_write: size must be 1..4 bytes");
  Axis& a = axes_[drive];
  if (a.sequencing) throw std::logic_error(node_name(a) + ": SDO busy with the configuration");
  begin_transfer(a, false, index, subindex, value, size);
  pump_transfer(a, monotonic_ns());
  while (a.sdo.result == SdoResult::kPending) wait_and_pump(2);
  if (a.sdo.result != SdoResult::kDone) throw std::runtime_error(transfer_error(a, nullptr));
  a.sdo.result = SdoResult::kIdle;
}

// ---- configuration sequencer (start-up and, from the cycle, reconfiguration) -----------------
void Master::begin_sequence(Axis& a) noexcept {
  a.sequencing = true;
  a.preop_pending = true;  // SDO needs Pre-operational (a Stopped drive does not answer)
  a.next_step = 0;
  a.sdo = SdoTransfer{};
  a.configured = false;
  a.expect_operational = false;
  a.nmt_start_pending = false;
}

void Master::step_sequence(Axis& a, std::int64_t now_ns) noexcept {
  if (!a.sequencing) return;
  if (a.preop_pending) {
    can_frame f{};
    encode(Nmt{NmtCommand::kEnterPreOperational, a.config.node_id}, f);
    transmit(f);
    a.preop_pending = false;
  }
  SdoTransfer& t = a.sdo;
  if (t.result == SdoResult::kPending) {
    pump_transfer(a, now_ns);
    if (t.result == SdoResult::kPending) return;
  }
  if (t.result == SdoResult::kDone && t.read && t.value != a.steps[a.next_step].value) {
    t.result = SdoResult::kMismatch;
  }
  if (t.result == SdoResult::kAborted || t.result == SdoResult::kTimedOut || t.result == SdoResult::kMismatch) {
    a.sequencing = false;
    a.last_sdo_abort = t.abort_code;
    a.last_sdo_index = t.index;
    a.last_sdo_subindex = t.subindex;
    latch(a, kFaultConfig);
    return;
  }
  if (t.result == SdoResult::kDone) {
    ++a.next_step;
    t.result = SdoResult::kIdle;
  }
  if (a.next_step >= a.step_count) {
    a.sequencing = false;
    a.nmt_start_pending = true;
    return;
  }
  const SdoStep& s = a.steps[a.next_step];
  begin_transfer(a, s.read, s.index, s.subindex, s.read ? 0 : s.value, s.size);
  pump_transfer(a, now_ns);
}

// ---- receive path ------------------------------------------------------------------------
int Master::find(std::uint8_t node) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (axes_[i].config.node_id == node) return static_cast<int>(i);
  }
  return -1;
}

void Master::latch(Axis& a, std::uint32_t bits) noexcept {
  a.active |= bits;
  const std::uint32_t fresh = bits & ~a.faults;
  a.faults |= bits;
  if (fresh != 0 && started_ && config_.stop_all_on_fault) {
    for (std::size_t i = 0; i < count_; ++i) {
      if (axes_[i].request == Request::kEnable) axes_[i].request = Request::kQuickStop;
    }
  }
}

void Master::latch_all(std::uint32_t bits) noexcept {
  for (std::size_t i = 0; i < count_; ++i) latch(axes_[i], bits);
}

void Master::on_heartbeat(Axis& a, const Heartbeat& hb, std::int64_t now_ns) noexcept {
  if (hb.state == NmtState::kBootUp) {
    ++a.boot_ups;
    if (!started_) {
      // During start(): expected. A second boot-up (the power-on one crossed our reset
      // communication) wipes what was configured so far, so the configuration starts over.
      a.booted = true;
      if (a.sequencing) begin_sequence(a);
      return;
    }
    // Unexpected: the drive reset or came back after dropping out. Its configuration is gone.
    a.heartbeat_seen = false;
    a.nmt = NmtState::kPreOperational;
    a.configured = false;
    a.expect_operational = false;
    a.position_valid = false;
    a.tpdo2_valid = false;
    a.was_enabled = false;
    a.reset_phase = ResetPhase::kNone;
    latch(a, kFaultRemoteReset);
    if (config_.auto_reconfigure && started_) begin_sequence(a);
    return;
  }
  a.heartbeat_seen = true;
  a.nmt = hb.state;
  a.last_heartbeat_ns = now_ns;
  a.active &= ~kFaultHeartbeat;
  if (hb.state == NmtState::kOperational) {
    a.operational_seen = true;
    a.active &= ~kFaultNmtState;
  } else if (a.expect_operational &&
             (a.operational_seen || now_ns > a.nmt_start_ns + static_cast<std::int64_t>(a.config.heartbeat_timeout_ms) * kMs)) {
    // A heartbeat sent before the drive processed our NMT start is not a fault; one after
    // Operational was seen (or long after the start) is.
    latch(a, kFaultNmtState);
  }
}

void Master::process(const can::RxFrame& rx, std::int64_t now_ns) noexcept {
  const can_frame& f = rx.frame;
  if ((f.can_id & CAN_ERR_FLAG) != 0) {
    ++bus_.error_frames;
    can::ErrorFrame e{};
    if (!can::decode_error_frame(f, e)) return;
    bus_.last_error_classes = static_cast<std::uint16_t>(e.classes & 0xFFFF);
    bus_.controller = can::next_state(bus_.controller, e);
    if (e.restarted) bus_.restarted = true;
    if (e.bus_off) {
      bus_.fault = true;
      latch_all(kFaultBus);
    }
    return;
  }
  ++bus_.frames_received;
  const CobId id = classify(f.can_id);
  const int index = id.node != 0 ? find(id.node) : -1;
  if (index < 0) {
    ++bus_.foreign_frames;
    return;
  }
  Axis& a = axes_[static_cast<std::size_t>(index)];
  auto malformed = [&] {
    ++a.malformed;
    ++bus_.malformed_frames;
  };
  switch (id.function) {
    case Function::kTpdo1: {
      if (!unpack(f, a.config.tpdo1, a)) return malformed();
      a.position_valid = true;
      a.tpdo1_since_sync = true;
      a.tpdo1_fresh = true;
      a.tpdo1_timestamp_ns = rx.timestamp_ns;
      return;
    }
    case Function::kTpdo2: {
      if (!unpack(f, a.config.tpdo2, a)) return malformed();
      a.tpdo2_valid = true;
      return;
    }
    case Function::kHeartbeat: {
      Heartbeat hb{};
      if (!decode(f, hb)) return malformed();
      on_heartbeat(a, hb, now_ns);
      return;
    }
    case Function::kEmcy: {
      Emcy e{};
      if (!decode(f, e)) return malformed();
      ++a.emcy_count;
      a.last_emcy_code = e.error_code;
      a.last_emcy_register = e.error_register;
      if (e.error_code != kEmcyNoError) {
        latch(a, kFaultEmcy);
      } else {
        a.active &= ~kFaultEmcy;  // "error reset / no error"
      }
      return;
    }
    case Function::kSdoResponse: {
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

bool Master::unpack(const can_frame& f, const TpdoMapping& m, Axis& a) noexcept {
  if ((f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0 || f.len != m.bytes()) return false;
  unsigned at = 0;
  for (std::uint8_t e = 0; e < m.count; ++e) {
    const PdoEntry& pe = m.entries[e];
    const unsigned n = pe.bits / 8U;
    std::uint32_t v = 0;
    for (unsigned b = 0; b < n; ++b) v |= static_cast<std::uint32_t>(f.data[at + b]) << (8 * b);
    at += n;
    switch (pe.index) {
      case 0x6041: a.statusword = static_cast<std::uint16_t>(v); break;
      case 0x6064: a.position = static_cast<std::int32_t>(v); break;
      case 0x606C: a.velocity = static_cast<std::int32_t>(v); break;
      case 0x60F4: a.following_error = static_cast<std::int32_t>(v); break;
      case 0x6077: a.torque = static_cast<std::int16_t>(v); break;
      case 0x6061: a.mode_display = static_cast<std::int8_t>(v); break;
      case 0x603F: a.error_code = static_cast<std::uint16_t>(v); break;
      default: break;
    }
  }
  return true;
}

void Master::receive(std::int64_t now_ns) noexcept {
  for (std::size_t i = 0; i < count_; ++i) axes_[i].tpdo1_fresh = false;  // "since the last receive()"
  can::RxFrame rx{};
  // Bounded: a flooding bus cannot keep the cycle here forever.
  for (int n = 0; n < 256; ++n) {
    const can::RxStatus s = channel_.receive(rx);
    if (s == can::RxStatus::kNone) break;
    if (s == can::RxStatus::kFailed) continue;
    process(rx, now_ns);
  }
  bus_.rx_kernel_drops = channel_.rx_kernel_drops();
  if (started_) supervise(now_ns);
}

void Master::supervise(std::int64_t now_ns) noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    Axis& a = axes_[i];
    if (!a.expect_operational) continue;
    const std::int64_t timeout = static_cast<std::int64_t>(a.config.heartbeat_timeout_ms) * kMs;
    if (now_ns - a.last_heartbeat_ns > timeout) latch(a, kFaultHeartbeat);
    if (!a.position_valid) continue;
    const PowerState p = cia402::decode_power_state(a.statusword);
    if (p == PowerState::kFault || p == PowerState::kFaultReactionActive) {
      latch(a, kFaultDrive);
    } else {
      a.active &= ~kFaultDrive;
    }
    if (p == PowerState::kOperationEnabled && (a.statusword & cia402::kSwFollowingError) != 0) {
      latch(a, kFaultFollowingError);
    } else {
      a.active &= ~kFaultFollowingError;
    }
    if (p == PowerState::kOperationEnabled && (a.statusword & cia402::kSwFollowingTarget) == 0) {
      if (++a.not_following >= config_.not_following_fault_cycles) latch(a, kFaultNotFollowing);
    } else {
      a.not_following = 0;
      a.active &= ~kFaultNotFollowing;
    }
  }
}

// ---- send path -------------------------------------------------------------------------------
void Master::transmit(const can_frame& frame) noexcept {
  const can::TxStatus s = channel_.send(frame);
  if (s == can::TxStatus::kSent) {
    ++bus_.tx_frames;
    bus_.tx_consecutive_drops = 0;
    return;
  }
  if (s == can::TxStatus::kDropped) {
    ++bus_.tx_dropped;
  } else {
    ++bus_.tx_failures;
  }
  if (++bus_.tx_consecutive_drops >= config_.tx_drop_fault_threshold && started_) {
    bus_.fault = true;
    latch_all(kFaultBus);
  }
}

void Master::step_cia402(Axis& a, std::int32_t caller_target) noexcept {
  using namespace cia402;
  const PowerState p = decode_power_state(a.statusword);
  const bool in_fault = p == PowerState::kFault || p == PowerState::kFaultReactionActive;
  std::uint16_t cw = kCmdDisableVoltage;
  std::int32_t target = a.position;  // seed: hold the actual position (no jump)
  a.target_limited = false;

  if (a.reset_phase == ResetPhase::kLow) {
    cw = kCmdDisableVoltage;  // bit 7 low for one cycle, so the next one is a rising edge
    a.reset_phase = ResetPhase::kHigh;
    a.reset_cycles = 0;
  } else if (a.reset_phase == ResetPhase::kHigh) {
    if (in_fault && ++a.reset_cycles < 200) {
      cw = kCmdFaultReset;
    } else {
      a.reset_phase = ResetPhase::kNone;  // left Fault (or gave up): bit 7 drops again below
    }
  }
  if (a.reset_phase == ResetPhase::kNone) {
    switch (a.request) {
      case Request::kEnable:
        switch (p) {
          case PowerState::kSwitchOnDisabled: cw = kCmdShutdown; break;
          case PowerState::kReadyToSwitchOn: cw = kCmdSwitchOn; break;
          case PowerState::kSwitchedOn: cw = kCmdEnableOperation; break;
          case PowerState::kOperationEnabled:
            cw = kCmdEnableOperation;
            if (a.was_enabled) {
              target = caller_target;
              const std::int32_t step = config_.max_target_step_counts;
              if (step > 0) {
                const std::int64_t d = static_cast<std::int64_t>(target) - a.target;
                if (d > step) {
                  target = static_cast<std::int32_t>(a.target + static_cast<std::int64_t>(step));
                  a.target_limited = true;
                } else if (d < -step) {
                  target = static_cast<std::int32_t>(a.target - static_cast<std::int64_t>(step));
                  a.target_limited = true;
                }
              }
            } else {
              // First cycle seen enabled: the drive still holds the seed; start from there.
              target = a.target;
            }
            break;
          default: cw = kCmdDisableVoltage; break;  // Not ready, Quick stop active, Fault, unknown
        }
        break;
      case Request::kDisable:
        switch (p) {
          case PowerState::kOperationEnabled: cw = kCmdDisableOperation; break;
          case PowerState::kSwitchOnDisabled:
          case PowerState::kReadyToSwitchOn:
          case PowerState::kSwitchedOn: cw = kCmdShutdown; break;
          default: cw = kCmdDisableVoltage; break;
        }
        break;
      case Request::kQuickStop: cw = in_fault ? kCmdDisableVoltage : kCmdQuickStop; break;
    }
  }
  a.was_enabled = p == PowerState::kOperationEnabled;
  a.controlword = cw;
  a.target = target;
}

void Master::send(const std::array<std::int32_t, kMaxDrives>& target_counts, std::int64_t now_ns) noexcept {
  if (!started_) return;
  ++cycle_;
  if (first_cycle_) {
    first_cycle_ = false;
    next_master_heartbeat_ns_ = now_ns;
  }
  can_frame f{};
  for (std::size_t i = 0; i < count_; ++i) {
    Axis& a = axes_[i];
    if (a.sequencing) step_sequence(a, now_ns);
    if (a.nmt_start_pending) {
      encode(Nmt{NmtCommand::kStart, a.config.node_id}, f);
      transmit(f);
      a.nmt_start_pending = false;
      a.configured = true;
      a.expect_operational = true;
      a.last_heartbeat_ns = now_ns;  // heartbeat supervision starts now
      a.nmt_start_ns = now_ns;
      a.operational_seen = false;
      a.tpdo1_missed = 0;
      a.tpdo1_since_sync = true;     // nothing can have answered a SYNC yet
      // Supervision starts afresh: the causes below are re-detected if they persist.
      a.active &= ~(kFaultRemoteReset | kFaultNmtState | kFaultConfig | kFaultSilent | kFaultHeartbeat);
    }
    if (a.clearing) {
      a.faults &= a.active;
      if (a.reset_phase == ResetPhase::kNone && !a.sequencing && !a.nmt_start_pending) a.clearing = false;
    }
    if (!a.expect_operational) continue;
    // TPDO1 freshness for the SYNC of the previous cycle.
    if (a.tpdo1_since_sync) {
      a.tpdo1_missed = 0;
      a.active &= ~kFaultSilent;
    } else if (++a.tpdo1_missed >= config_.tpdo_timeout_cycles) {
      latch(a, kFaultSilent);
    }
    a.tpdo1_since_sync = false;
    // No setpoint before the actual position is known: the target would be a guess.
    if (!a.position_valid) continue;
    step_cia402(a, target_counts[i]);
    encode(Rpdo1{a.config.node_id, a.controlword, a.target}, f);
    transmit(f);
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
    next_master_heartbeat_ns_ = now_ns + static_cast<std::int64_t>(config_.master_heartbeat_ms) * kMs;
  }
}

void Master::snapshot(DriveStates& out) const noexcept {
  out.count = count_;
  out.cycle = cycle_;
  out.sync_counter = sync_counter_;
  out.bus = bus_;
  out.any_fault = bus_.fault;
  out.all_enabled = count_ > 0;
  for (std::size_t i = 0; i < count_; ++i) {
    const Axis& a = axes_[i];
    DriveState& d = out.drives[i];
    d.node_id = a.config.node_id;
    d.power = a.position_valid ? cia402::decode_power_state(a.statusword) : cia402::PowerState::kUnknown;
    d.nmt = a.nmt;
    d.heartbeat_seen = a.heartbeat_seen;
    d.configured = a.configured;
    d.reconfiguring = a.sequencing || a.nmt_start_pending;
    d.request = a.request;
    d.operation_enabled = d.power == cia402::PowerState::kOperationEnabled;
    d.following_target = (a.statusword & cia402::kSwFollowingTarget) != 0;
    d.following_error = (a.statusword & cia402::kSwFollowingError) != 0;
    d.statusword = a.statusword;
    d.position_actual_counts = a.position;
    d.position_rad = to_rad(a.position, a.config.scale);
    d.position_valid = a.position_valid;
    d.tpdo1_fresh = a.tpdo1_fresh;
    d.tpdo1_missed_cycles = a.tpdo1_missed;
    d.tpdo1_timestamp_ns = a.tpdo1_timestamp_ns;
    d.tpdo2_valid = a.tpdo2_valid;
    d.velocity_actual_counts_per_s = a.velocity;
    d.following_error_actual_counts = a.following_error;
    d.torque_actual_permille = a.torque;
    d.mode_display = a.mode_display;
    d.error_code = a.error_code;
    d.controlword_sent = a.controlword;
    d.target_sent_counts = a.target;
    d.target_limited = a.target_limited;
    d.faults = a.faults;
    d.active_faults = a.active;
    d.last_emcy_code = a.last_emcy_code;
    d.last_emcy_register = a.last_emcy_register;
    d.emcy_count = a.emcy_count;
    d.last_sdo_abort = a.last_sdo_abort;
    d.last_sdo_index = a.last_sdo_index;
    d.last_sdo_subindex = a.last_sdo_subindex;
    d.malformed_frames = a.malformed;
    d.boot_ups = a.boot_ups;
    if (a.faults != 0) out.any_fault = true;
    if (!(d.operation_enabled && d.following_target && a.configured)) out.all_enabled = false;
  }
}

void Master::cycle(const std::array<std::int32_t, kMaxDrives>& target_counts, std::int64_t now_ns,
                   DriveStates& out) noexcept {
  receive(now_ns);
  send(target_counts, now_ns);
  snapshot(out);
}

void Master::cycle(const std::array<std::int32_t, kMaxDrives>& target_counts, DriveStates& out) noexcept {
  cycle(target_counts, monotonic_ns(), out);
}

// ---- requests ----------------------------------------------------------------------------
void Master::request(std::size_t drive, Request r) noexcept {
  if (drive < count_) axes_[drive].request = r;
}

void Master::request_all(Request r) noexcept {
  for (std::size_t i = 0; i < count_; ++i) axes_[i].request = r;
}

void Master::fault_reset(std::size_t drive) noexcept {
  if (drive >= count_) return;
  Axis& a = axes_[drive];
  // The bus condition is global: present while bus-off or while TX keeps failing.
  const bool bus_active = bus_.controller == can::ControllerState::kBusOff ||
                          bus_.tx_consecutive_drops >= config_.tx_drop_fault_threshold;
  if (!bus_active) {
    a.active &= ~kFaultBus;
    bus_.fault = false;
    bus_.restarted = false;
  }
  a.active &= ~kFaultEmcy;  // an EMCY is acknowledged by the reset
  a.faults = a.active;      // keep only the causes still present ...
  a.clearing = true;        // ... and drop those that go away while the reset runs
  // A drive that reset, left Operational or failed its configuration is configured again.
  if (!a.sequencing && !a.nmt_start_pending &&
      (!a.configured || (a.faults & (kFaultNmtState | kFaultConfig)) != 0)) {
    begin_sequence(a);
    a.faults &= ~kFaultConfig;
    a.active &= ~kFaultConfig;
  }
  const PowerState p = cia402::decode_power_state(a.statusword);
  if (a.position_valid && (p == PowerState::kFault || p == PowerState::kFaultReactionActive)) {
    a.reset_phase = ResetPhase::kLow;
  }
}

void Master::fault_reset_all() noexcept {
  for (std::size_t i = 0; i < count_; ++i) fault_reset(i);
}

}  // namespace tau::canopen
