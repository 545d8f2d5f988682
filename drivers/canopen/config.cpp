#include "tau/canopen/config.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <string>

#include "tau/canopen/configurator.hpp"
#include "tau/canopen/frames.hpp"

#include "hex.hpp"

namespace tau::canopen {
namespace {

using detail::hex;

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("master config: " + what); }

void validate_timing(const MasterConfig& c) {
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
  InterpolationPeriod ip;
  if (!interpolation_period(c.cycle_period_ns, ip)) {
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
}

void validate_scale(const MasterConfig& c, const DriveConfig& d, const std::string& name) {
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
}

void validate_mapping(const TpdoMapping& m, int k, const std::string& name) {
  const std::string what = name + ".tpdo" + std::to_string(k);
  if (m.count == 0 || m.count > m.entries.size()) bad(what + ": give 1 to 8 mapped objects");
  unsigned bits = 0;
  bool statusword = false;
  bool position = false;
  for (std::uint8_t e = 0; e < m.count; ++e) {
    const PdoEntry& pe = m.entries[e];
    const unsigned want = pdo_object_bits(pe.index, false);
    if (want == 0 || pe.subindex != 0 || pe.bits != want) {
      bad(what + " entry " + std::to_string(e) + " " + hex(pe.index, 4) + ":" + std::to_string(pe.subindex) +
          "/" + std::to_string(pe.bits) +
          " bits is not an object the master decodes (0x6041/16, 0x6064/32, 0x606C/32, 0x60F4/32, "
          "0x6077/16, 0x6061/8, 0x603F/16, subindex 0)");
    }
    statusword = statusword || pe.index == od::kStatusword;
    position = position || pe.index == od::kPositionActual;
    bits += want;
  }
  if (bits > 64) bad(what + ": " + std::to_string(bits) + " bits mapped, a classic CAN PDO holds 64");
  if (k == 1 && (!statusword || !position)) {
    bad(what + " must carry 0x6041 (statusword) and 0x6064 (position actual): the cycle needs both");
  }
}

void validate_rpdo_mapping(const PdoMapping& m, const std::string& name) {
  const std::string what = name + ".rpdo1";
  if (m.count == 0 || m.count > m.entries.size()) bad(what + ": give 2 to 8 mapped objects");
  unsigned bits = 0;
  unsigned controlword = 0;
  unsigned target = 0;
  for (std::uint8_t e = 0; e < m.count; ++e) {
    const PdoEntry& pe = m.entries[e];
    const unsigned want = pdo_object_bits(pe.index, true);
    controlword += pe.index == od::kControlword ? 1U : 0U;
    target += pe.index == od::kTargetPosition ? 1U : 0U;
    if (want == 0 || pe.subindex != 0 || pe.bits != want) {
      bad(what + " entry " + std::to_string(e) + " " + hex(pe.index, 4) + ":" + std::to_string(pe.subindex) +
          "/" + std::to_string(pe.bits) +
          " bits is not an object the master sends (0x6040/16, 0x607A/32, 0x60B1/32, 0x60B2/16, "
          "subindex 0)");
    }
    bits += want;
  }
  if (bits > 64) bad(what + ": " + std::to_string(bits) + " bits mapped, a classic CAN PDO holds 64");
  if (controlword != 1 || target != 1) {
    bad(what + " must carry 0x6040 (controlword) and 0x607A (target position) once each");
  }
}

void validate_parameters(const MasterConfig& c, const DriveConfig& d, const std::string& name) {
  if (d.parameters.size() > kMaxParameterWrites) {
    bad(name + ": " + std::to_string(d.parameters.size()) + " parameter writes, at most " +
        std::to_string(kMaxParameterWrites));
  }
  DriveConfig own = d;  // what the master itself writes, without the parameters
  own.parameters.clear();
  const SdoSteps steps = build_steps(own, c);
  for (const ParameterWrite& p : d.parameters) {
    const std::string object = hex(p.index, 4) + ":" + std::to_string(p.subindex);
    const std::string at = p.origin.empty() ? name : p.origin;
    if (p.size < 1 || p.size > 4) bad(at + ": " + object + " must be 1..4 bytes (expedited SDO)");
    if (p.size < 4 && (p.value >> (8U * p.size)) != 0) {
      bad(at + ": " + object + " = " + std::to_string(p.value) + " does not fit in " +
          std::to_string(p.size) + " bytes");
    }
    if (p.index >= 0x1400 && p.index <= 0x1BFF) {
      bad(at + ": " + object + " is a PDO object: give the mapping as rpdo1/tpdo1/tpdo2 instead");
    }
    for (std::size_t k = 0; k < steps.count; ++k) {
      const SdoStep& s = steps.steps[k];
      if (!s.read && s.index == p.index && s.subindex == p.subindex) {
        bad(at + ": " + object + " is written by the master itself (from its own settings); "
            "remove it here");
      }
    }
  }
}

void validate_drive(const MasterConfig& c, std::size_t i) {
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
  validate_scale(c, d, name);
  if (d.heartbeat_producer_ms == 0 || d.heartbeat_timeout_ms <= d.heartbeat_producer_ms) {
    bad(name + ".heartbeat_timeout_ms (" + std::to_string(d.heartbeat_timeout_ms) +
        ") must exceed heartbeat_producer_ms (" + std::to_string(d.heartbeat_producer_ms) +
        "), e.g. 3x, and the producer must be on");
  }
  if (d.tpdo2_every_n_syncs > 240) bad(name + ".tpdo2_every_n_syncs must be 0..240");
  if ((d.position_limit_min_counts != 0 || d.position_limit_max_counts != 0) &&
      !(d.position_limit_min_counts < d.position_limit_max_counts)) {
    bad(name + ".position limits (0x607D): min " + std::to_string(d.position_limit_min_counts) +
        " must be below max " + std::to_string(d.position_limit_max_counts) + " counts");
  }
  if (d.sto_statusword_bit != -1 && d.sto_statusword_bit != 8 && d.sto_statusword_bit != 14 &&
      d.sto_statusword_bit != 15) {
    bad(name + ".sto_statusword_bit " + std::to_string(d.sto_statusword_bit) +
        " is not a manufacturer-specific statusword bit: give 8, 14 or 15 (the drive's manual), "
        "or -1 for none");
  }
  validate_rpdo_mapping(d.rpdo1, name);
  validate_mapping(d.tpdo1, 1, name);
  validate_mapping(d.tpdo2, 2, name);
  validate_parameters(c, d, name);
  if (d.abort_connection_option > 3) {
    bad(name + ".abort_connection_option must be 0..3 (or negative, manufacturer-specific)");
  }
}

}  // namespace

bool interpolation_period(std::int64_t period_ns, InterpolationPeriod& out) noexcept {
  for (int e = -3; e >= -6; --e) {
    std::int64_t unit_ns = 1;
    for (int i = 0; i < 9 + e; ++i) unit_ns *= 10;
    if (period_ns > 0 && period_ns % unit_ns == 0 && period_ns / unit_ns <= 255) {
      out.value = static_cast<std::uint8_t>(period_ns / unit_ns);
      out.exponent = static_cast<std::int8_t>(e);
      return true;
    }
  }
  return false;
}

BusBudgetInput budget_input(const MasterConfig& c) {
  BusBudgetInput in;
  in.drives = static_cast<unsigned>(c.drives.size());
  in.cycle_hz = 1e9 / static_cast<double>(c.cycle_period_ns);
  in.bitrate = c.bitrate;
  in.sync_counter = c.sync_counter_overflow != 0;
  in.tpdo2_every_n_syncs = 0;
  in.tpdo1_bytes = 0;
  in.tpdo2_bytes = 0;
  in.rpdo_bytes = 0;
  std::uint32_t fastest_heartbeat_ms = 0;
  for (const DriveConfig& d : c.drives) {
    // The fastest TPDO2 and heartbeat producer load the bus most.
    if (d.tpdo2_every_n_syncs > 0 && (in.tpdo2_every_n_syncs == 0 || d.tpdo2_every_n_syncs < in.tpdo2_every_n_syncs)) {
      in.tpdo2_every_n_syncs = d.tpdo2_every_n_syncs;
    }
    if (fastest_heartbeat_ms == 0 || d.heartbeat_producer_ms < fastest_heartbeat_ms) {
      fastest_heartbeat_ms = d.heartbeat_producer_ms;
    }
    in.rpdo_bytes = std::max(in.rpdo_bytes, d.rpdo1.bytes());
    in.tpdo1_bytes = std::max(in.tpdo1_bytes, d.tpdo1.bytes());
    if (d.tpdo2_every_n_syncs > 0) in.tpdo2_bytes = std::max(in.tpdo2_bytes, d.tpdo2.bytes());
  }
  in.drive_heartbeat_ms = fastest_heartbeat_ms;
  in.master_heartbeat_ms = c.master_heartbeat_ms;
  return in;
}

void validate(const MasterConfig& config) {
  validate_timing(config);
  for (std::size_t i = 0; i < config.drives.size(); ++i) validate_drive(config, i);
  (void)check_bus_budget(budget_input(config));  // throws with the figure
}

unsigned pdo_object_bits(std::uint16_t index, bool rpdo) noexcept {
  if (rpdo) {
    switch (index) {
      case od::kControlword:
      case od::kTorqueOffset: return 16;
      case od::kTargetPosition:
      case od::kVelocityOffset: return 32;
      default: return 0;
    }
  }
  switch (index) {
    case od::kStatusword:
    case od::kTorqueActual:
    case od::kErrorCode: return 16;
    case od::kPositionActual:
    case od::kVelocityActual:
    case od::kFollowingErrorActual: return 32;
    case od::kModesOfOperationDisplay: return 8;
    default: return 0;
  }
}

namespace od {
std::uint8_t profile_object_size(std::uint16_t index, std::uint8_t sub) noexcept {
  struct Known {
    std::uint16_t index;
    std::uint8_t first_sub;
    std::uint8_t last_sub;
    std::uint8_t size;
  };
  // CiA 402-2 object sizes (UNSIGNED32/INTEGER32 = 4, UNSIGNED16/INTEGER16 = 2, *8 = 1).
  static constexpr Known kKnown[] = {
      {0x6007, 0, 0, 2}, {0x605A, 0, 0, 2}, {0x605B, 0, 0, 2}, {0x605C, 0, 0, 2},
      {0x605D, 0, 0, 2}, {0x605E, 0, 0, 2}, {0x6065, 0, 0, 4}, {0x6066, 0, 0, 2},
      {0x6067, 0, 0, 4}, {0x6068, 0, 0, 2}, {0x6071, 0, 0, 2}, {0x6072, 0, 0, 2},
      {0x6073, 0, 0, 2}, {0x6075, 0, 0, 4}, {0x6076, 0, 0, 4}, {0x607C, 0, 0, 4},
      {0x607D, 1, 2, 4}, {0x607E, 0, 0, 1}, {0x607F, 0, 0, 4}, {0x6080, 0, 0, 4},
      {0x6081, 0, 0, 4}, {0x6083, 0, 0, 4}, {0x6084, 0, 0, 4}, {0x6085, 0, 0, 4},
      {0x6086, 0, 0, 2}, {0x6087, 0, 0, 4}, {0x608F, 1, 2, 4}, {0x6091, 1, 2, 4},
      {0x6092, 1, 2, 4}, {0x60C5, 0, 0, 4}, {0x60C6, 0, 0, 4}, {0x60E0, 0, 0, 2},
      {0x60E1, 0, 0, 2}, {0x60F2, 0, 0, 2},
  };
  for (const Known& k : kKnown) {
    if (k.index == index && sub >= k.first_sub && sub <= k.last_sub) return k.size;
  }
  return 0;
}
}  // namespace od

}  // namespace tau::canopen
