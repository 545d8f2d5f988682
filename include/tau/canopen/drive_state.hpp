#pragma once
// What the master reports per drive and for the bus, and what the application asks of a drive.
// The master keeps exactly one DriveState per drive and hands it out as it is.
#include <array>
#include <cstddef>
#include <cstdint>

#include "tau/can/socketcan.hpp"
#include "tau/canopen/config.hpp"
#include "tau/canopen/frames.hpp"

namespace tau::canopen {

/// Latched fault causes per drive (DriveState::faults).
enum FaultBit : std::uint32_t {
  kFaultDrive = 1U << 0,           ///< statusword: Fault or Fault reaction active
  kFaultEmcy = 1U << 1,            ///< EMCY with a code other than 0x0000
  kFaultHeartbeat = 1U << 2,       ///< no heartbeat within heartbeat_timeout_ms
  kFaultSilent = 1U << 3,          ///< TPDO1 missing for tpdo_timeout_cycles SYNCs
  kFaultFollowingError = 1U << 4,  ///< statusword bit 13
  kFaultNmtState = 1U << 5,        ///< heartbeat reports a state other than Operational
  kFaultRemoteReset = 1U << 6,     ///< unexpected boot-up (the drive reset or came back)
  kFaultConfig = 1U << 7,          ///< SDO (re)configuration failed (abort or timeout)
  kFaultBus = 1U << 8,             ///< bus-off or repeated TX drops (set on every drive)
  kFaultNotFollowing = 1U << 9,    ///< Operation enabled but bit 12 = 0 (target ignored)
};
/// Comma-separated names of the bits in `faults`, into `buffer`; returns the used length.
std::size_t describe_faults(std::uint32_t faults, char* buffer, std::size_t size) noexcept;

/// What the application asks of one drive. kDisableVoltage removes the power at once from any
/// state (a category 0 stop); kQuickStop leaves the stop to the drive's 0x605A.
enum class Request : std::uint8_t { kDisable, kEnable, kQuickStop, kDisableVoltage };

struct DriveState {
  std::uint8_t node_id = 0;
  cia402::PowerState power = cia402::PowerState::kUnknown;
  NmtState nmt = NmtState::kBootUp;  ///< from the last heartbeat
  bool heartbeat_seen = false;
  bool configured = false;           ///< SDO configuration done and NMT start sent
  bool reconfiguring = false;        ///< an SDO (re)configuration is running
  bool resetting = false;            ///< a fault reset runs: its outcome is not known yet
  Request request = Request::kDisable;
  bool operation_enabled = false;    ///< power == Operation enabled
  bool following_target = false;     ///< statusword bit 12
  bool following_error = false;      ///< statusword bit 13
  /// Safe torque off active: voltage enabled (bit 4) low in Ready to switch on / Switched on, or
  /// the drive's own STO bit (DriveConfig::sto_statusword_bit) set. Not a fault: the drive cannot
  /// be enabled until it is released.
  bool sto = false;
  std::uint16_t statusword = 0;
  std::int32_t position_actual_counts = 0;  ///< 0x6064 [counts]
  double position_rad = 0.0;                ///< the same in arm radians [rad]
  bool position_valid = false;              ///< a TPDO1 has been received
  bool tpdo1_fresh = false;                 ///< TPDO1 received by the last receive()
  std::uint32_t tpdo1_missed_cycles = 0;
  std::int64_t tpdo1_timestamp_ns = 0;      ///< kernel receive time of the last TPDO1 (REALTIME)
  bool tpdo2_valid = false;
  std::int32_t velocity_actual_counts_per_s = 0;  ///< 0x606C [counts/s]
  std::int32_t following_error_actual_counts = 0;  ///< 0x60F4 [counts]
  std::int16_t torque_actual_permille = 0;  ///< 0x6077 [per mille of rated torque], if mapped
  std::int8_t mode_display = 0;             ///< 0x6061, if mapped
  std::uint16_t error_code = 0;             ///< 0x603F, if mapped
  std::uint16_t controlword_sent = 0;
  std::int32_t target_sent_counts = 0;
  bool target_limited = false;              ///< the step limit clamped the target this cycle
  std::uint32_t faults = 0;                 ///< latched FaultBit set
  std::uint32_t active_faults = 0;          ///< causes present now
  std::uint16_t last_emcy_code = 0;
  std::uint8_t last_emcy_register = 0;
  std::uint32_t emcy_count = 0;
  std::uint32_t last_sdo_abort = 0;         ///< abort code of the failed (re)configuration
  std::uint16_t last_sdo_index = 0;
  std::uint8_t last_sdo_subindex = 0;
  std::uint64_t malformed_frames = 0;       ///< from this node, wrong length or content
  std::uint32_t boot_ups = 0;
};

/// Power state, bits 12/13, STO and radians from statusword, position and scale; the master runs
/// it for every drive at the end of each receive(). `sto_bit`: DriveConfig::sto_statusword_bit.
inline void refresh_feedback(DriveState& d, const AxisScale& scale,
                             std::int8_t sto_bit = -1) noexcept {
  d.power = d.position_valid ? cia402::decode_power_state(d.statusword) : cia402::PowerState::kUnknown;
  d.operation_enabled = d.power == cia402::PowerState::kOperationEnabled;
  const bool voltage = (d.statusword & cia402::kSwVoltageEnabled) != 0;
  const bool vendor_bit = sto_bit >= 0 && ((d.statusword >> sto_bit) & 1U) != 0;
  d.sto = d.position_valid &&
          (vendor_bit || (!voltage && (d.power == cia402::PowerState::kReadyToSwitchOn ||
                                       d.power == cia402::PowerState::kSwitchedOn)));
  d.following_target = (d.statusword & cia402::kSwFollowingTarget) != 0;
  d.following_error = (d.statusword & cia402::kSwFollowingError) != 0;
  d.position_rad = to_rad(d.position_actual_counts, scale);
}

struct BusState {
  can::ControllerState controller = can::ControllerState::kErrorActive;  ///< the channel's
  bool fault = false;                    ///< bus-off or repeated TX drops (latched)
  std::uint64_t frames_received = 0;
  std::uint64_t error_frames = 0;
  std::uint64_t malformed_frames = 0;    ///< from our nodes, unusable (all nodes)
  std::uint64_t foreign_frames = 0;      ///< not from our nodes, or not a function we consume
  std::uint64_t tx_frames = 0;           ///< the channel's count
  std::uint64_t tx_dropped = 0;          ///< TX queue full, frame dropped (the channel's count)
  std::uint64_t tx_failures = 0;         ///< the channel's count
  std::uint32_t tx_consecutive_drops = 0;  ///< the channel's count
  std::uint32_t rx_kernel_drops = 0;     ///< SO_RXQ_OVFL
  std::uint16_t last_error_classes = 0;  ///< CAN_ERR_* classes of the last error frame
  bool restarted = false;                ///< the controller reported a restart after bus-off
};

struct DriveStates {
  std::array<DriveState, kMaxDrives> drives{};
  std::size_t count = 0;
  BusState bus{};
  std::uint64_t cycle = 0;
  std::uint8_t sync_counter = 0;  ///< counter byte of the last SYNC (0 without counter)
  bool any_fault = false;
  bool all_enabled = false;       ///< every drive in Operation enabled and following (bit 12)
};

}  // namespace tau::canopen
