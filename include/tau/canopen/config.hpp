#pragma once
// What the CANopen master is told: the drives, the SYNC period, timeouts and limits. validate()
// is the one check of it (the master's constructor and the service both call it).
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tau/canopen/bus_budget.hpp"
#include "tau/canopen/objects.hpp"
#include "tau/canopen/units.hpp"

namespace tau::canopen {

inline constexpr std::size_t kMaxDrives = 3;
inline constexpr std::int64_t kNsPerMs = 1'000'000;  ///< the configuration's [ms] -> [ns]

/// One object mapped into a PDO (written to 0x1600/0x1A0x as index << 16 | subindex << 8 | bits).
struct PdoEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t bits = 0;
};

/// The objects of one PDO, in order.
/// A TPDO (what a drive sends): the master decodes 0x6041 statusword (16), 0x6064 position
/// actual (32), 0x606C velocity actual (32), 0x60F4 following error actual (32), 0x6077 torque
/// actual (16), 0x6061 mode display (8), 0x603F error code (16). TPDO1 must carry 0x6041 and
/// 0x6064 (they are needed every cycle).
/// RPDO1 (what the master sends every cycle): 0x6040 controlword (16) and 0x607A target
/// position (32), both required, in any order; 0x60B1 velocity offset (32) and 0x60B2 torque
/// offset (16) may be mapped too, for a drive whose fixed mapping has them (sent as 0).
struct PdoMapping {
  std::array<PdoEntry, 8> entries{};
  std::uint8_t count = 0;
  [[nodiscard]] unsigned bytes() const noexcept {
    unsigned bits = 0;
    for (std::uint8_t i = 0; i < count && i < entries.size(); ++i) bits += entries[i].bits;
    return bits / 8;
  }
};
using TpdoMapping = PdoMapping;
/// Width [bits] of an object the master sends in RPDO1 (`rpdo`) or decodes from a TPDO (the
/// lists above); 0 for any other object.
[[nodiscard]] unsigned pdo_object_bits(std::uint16_t index, bool rpdo) noexcept;
[[nodiscard]] inline PdoMapping default_rpdo1_mapping() noexcept {
  PdoMapping m;
  m.entries[0] = {od::kControlword, 0, 16};
  m.entries[1] = {od::kTargetPosition, 0, 32};
  m.count = 2;
  return m;
}
[[nodiscard]] inline TpdoMapping default_tpdo1_mapping() noexcept {
  TpdoMapping m;
  m.entries[0] = {od::kStatusword, 0, 16};
  m.entries[1] = {od::kPositionActual, 0, 32};
  m.count = 2;
  return m;
}
[[nodiscard]] inline TpdoMapping default_tpdo2_mapping() noexcept {
  TpdoMapping m;
  m.entries[0] = {od::kVelocityActual, 0, 32};
  m.entries[1] = {od::kFollowingErrorActual, 0, 32};
  m.count = 2;
  return m;
}

/// One of a drive's own parameters, written by SDO at start-up after the identity checks and
/// before the master's own objects (profile limits, factors, current limits...), in the order
/// given: a [drives.N.sdo] entry of the controller's file or a ParameterValue of the drive's DCF.
struct ParameterWrite {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 4;  ///< bytes, 1..4 (expedited download)
  std::uint32_t value = 0;
  std::string origin;  ///< where it was given ("controller.toml:42"), for messages
};

/// One drive as the master configures and supervises it.
struct DriveConfig {
  std::uint8_t node_id = 1;
  AxisScale scale{};                               ///< counts <-> arm radians
  std::uint32_t following_error_window_counts = 200'000;  ///< 0x6065 [counts]
  std::uint16_t following_error_timeout_ms = 10;   ///< 0x6066 [ms]
  std::uint16_t heartbeat_producer_ms = 50;        ///< 0x1017 on the drive [ms]
  std::uint16_t heartbeat_timeout_ms = 150;        ///< master's consumer time for it [ms]
  std::int16_t abort_connection_option = 1;        ///< 0x6007: 1 fault, 2 disable voltage, 3 quick stop
  std::uint8_t tpdo2_every_n_syncs = 10;           ///< 0x1801 sub2 (1..240); 0 = TPDO2 disabled
  PdoMapping rpdo1 = default_rpdo1_mapping();      ///< RPDO1 (0x200 + n), every SYNC
  TpdoMapping tpdo1 = default_tpdo1_mapping();     ///< TPDO1 (0x180 + n), every SYNC
  TpdoMapping tpdo2 = default_tpdo2_mapping();     ///< TPDO2 (0x280 + n), every n-th SYNC
  /// The identity the node must have (0x1018:1..3), checked at start-up before anything is
  /// written; 0 = not checked. The device type (0x1000, CiA 402) and CSP support (0x6502 bit 7)
  /// are always checked.
  std::uint32_t vendor_id = 0;
  std::uint32_t product_code = 0;
  std::uint32_t revision = 0;
  /// The drive's own parameters, in order (at most kMaxParameterWrites).
  std::vector<ParameterWrite> parameters;
  /// Software position limits (0x607D:1 min, :2 max) [counts]: written after the parameters
  /// and read back at start-up, so the drive itself stops its axis outside them whatever
  /// target it is sent. Both 0: not written (the drive's own stay in force).
  std::int32_t position_limit_min_counts = 0;
  std::int32_t position_limit_max_counts = 0;
  /// The drive's own safe-torque-off bit in the statusword, where its manual names one (a
  /// manufacturer-specific bit: 8, 14 or 15; e.g. 15 on the Lenze i700 and the fake drive);
  /// -1 = none. Without it STO is recognised only by voltage enabled (bit 4) low in Ready to
  /// switch on / Switched on (DriveState::sto).
  std::int8_t sto_statusword_bit = -1;
};
inline constexpr std::size_t kMaxParameterWrites = 64;

struct MasterConfig {
  std::vector<DriveConfig> drives;               ///< 1..3; index = position in cycle arrays
  std::int64_t cycle_period_ns = 1'000'000;      ///< SYNC period [ns]
  std::uint32_t bitrate = 1'000'000;             ///< for the bus budget [bit/s]
  std::uint8_t sync_counter_overflow = 0;        ///< 0 = SYNC without counter, else 2..240 (0x1019)
  std::uint8_t master_node_id = 127;             ///< our heartbeat goes out on 0x700 + this
  std::uint16_t master_heartbeat_ms = 50;        ///< master heartbeat period [ms]
  std::uint16_t drive_consumer_timeout_ms = 200;  ///< 0x1016 on each drive, watching us [ms]
  /// Write the SYNC period to 0x1006 so the drives supervise SYNC (timeout 1.5 periods on
  /// CANopenNode-like drives); false writes 0 (no SYNC supervision, e.g. on a loaded test VM).
  bool drive_sync_supervision = true;
  /// Write the default PDO mapping and transmission types (RPDO1/TPDO1 every SYNC, TPDO2
  /// every n-th) instead of relying on the drive's defaults.
  bool write_pdo_mapping = true;
  /// A drive whose error register (0x1001) is set at start-up has its error history (0x1003)
  /// cleared (0x1003:0 = 0) and is checked again; false refuses such a drive. The history is
  /// reported (Master::device_info()) either way.
  bool clear_stored_errors = false;
  std::uint32_t boot_timeout_ms = 3000;          ///< start(): wait for boot-up [ms]
  /// The (re)configuration of a drive starts by bringing its power stage down by SDO: quick
  /// stop (0x6040 = 0x0002), then up to this long for it to leave Operation enabled / Quick stop
  /// active (its quick-stop ramp), then disable voltage (0x6040 = 0); after as long again still
  /// enabled, the configuration fails [ms].
  std::uint16_t quick_stop_wait_ms = 2000;
  std::uint32_t sdo_timeout_ms = 200;            ///< per SDO request [ms]
  std::uint8_t sdo_retries = 2;                  ///< re-sends after a timeout
  std::uint32_t tpdo_timeout_cycles = 3;         ///< TPDO1 missing this many SYNCs -> silent
  std::uint32_t not_following_fault_cycles = 20;  ///< OE with bit 12 = 0 this long -> fault
  std::uint32_t tx_drop_fault_threshold = 3;     ///< consecutive TX drops -> bus fault
  std::int32_t max_target_step_counts = 0;       ///< per-cycle target step limit; 0 = none
  bool stop_all_on_fault = true;                 ///< a fault on one drive quick-stops all
  bool auto_reconfigure = true;                  ///< reconfigure a drive that booted again
  bool kernel_filter = true;                     ///< EndpointConfig filters (see endpoint_config)
  double tcp_radius_max_m = 1.5;                 ///< workspace outer radius for the unit check [m]
  double max_tcp_per_count_m = 0.2e-6;           ///< TCP motion of one count must stay below [m]
};

/// Checks `config` (node-IDs, units, 0x60C2 representation, mappings, bus budget) and throws
/// std::invalid_argument naming the field and the fix. Needs no channel: the service calls it
/// while it reads its configuration.
void validate(const MasterConfig& config);

/// The bus budget figures of `config` (tau/canopen/bus_budget.hpp).
[[nodiscard]] BusBudgetInput budget_input(const MasterConfig& config);

/// 0x60C2 interpolation time period: period = value * 10^exponent s.
struct InterpolationPeriod {
  std::uint8_t value = 1;
  std::int8_t exponent = -3;
};
/// The coarsest 0x60C2 representation of `period_ns` (exponent -3..-6); false if there is none.
[[nodiscard]] bool interpolation_period(std::int64_t period_ns, InterpolationPeriod& out) noexcept;

}  // namespace tau::canopen
