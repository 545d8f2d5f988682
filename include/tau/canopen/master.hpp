#pragma once
// CANopen master (CiA 301 subset) + CiA 402 cyclic-synchronous-position driver for up to three
// drives on one CAN channel.
//
// Two phases (reference §3.3):
// - Off the real-time path: the constructor validates the configuration (node-IDs, units, bus
//   budget, 0x60C2 representation) and throws std::invalid_argument naming the field and the
//   fix; start() resets communication of every drive, waits for its boot-up, configures it by
//   SDO (0x6060 = 8 read back via 0x6061, 0x60C2 = SYNC period, 0x1006, 0x6065/0x6066, 0x6007,
//   0x1016 watching the master, PDO mapping and transmission types, 0x1017) and throws on any
//   abort or timeout, naming node, object and abort text. NMT start is sent by the first cycle, right before the first
//   SYNC, so no drive sees a SYNC or heartbeat gap between start-up and streaming.
// - Real-time: cycle() (= receive() + send()) is noexcept, allocation-free and does only
//   non-blocking channel I/O. Per cycle it drains the channel (TPDOs, heartbeats, EMCY, SDO
//   responses, error frames), supervises every drive, walks the CiA 402 state machine
//   (Shutdown -> Switch on -> Enable operation with the target seeded to the actual position),
//   sends one RPDO1 per drive, the SYNC, and the master heartbeat when due.
//
// Order inside a cycle: the RPDOs go out right before the SYNC, so the drives latch them at that
// SYNC (a synchronous RPDO takes effect at the next SYNC); the TPDOs answering that SYNC are read
// by the following cycle. A controller therefore sees positions one cycle old.
//
// Threading: everything after start() belongs to the one thread that calls cycle(); the request
// functions (enable(), fault_reset(), ...) are real-time safe and must be called from it.
#include <linux/can.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tau/can/socketcan.hpp"
#include "tau/canopen/bus_budget.hpp"
#include "tau/canopen/channel.hpp"
#include "tau/canopen/frames.hpp"
#include "tau/canopen/units.hpp"

namespace tau::canopen {

inline constexpr std::size_t kMaxDrives = 3;

/// One object mapped into a TPDO (written to 0x1A0x as index << 16 | subindex << 8 | bits).
struct PdoEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t bits = 0;
};

/// What a drive puts into one of its TPDOs, in order. The master decodes these objects:
/// 0x6041 statusword (16), 0x6064 position actual (32), 0x606C velocity actual (32),
/// 0x60F4 following error actual (32), 0x6077 torque actual (16), 0x6061 mode display (8),
/// 0x603F error code (16). TPDO1 must carry 0x6041 and 0x6064 (they are needed every cycle).
struct TpdoMapping {
  std::array<PdoEntry, 8> entries{};
  std::uint8_t count = 0;
  [[nodiscard]] unsigned bytes() const noexcept {
    unsigned bits = 0;
    for (std::uint8_t i = 0; i < count && i < entries.size(); ++i) bits += entries[i].bits;
    return bits / 8;
  }
};
[[nodiscard]] inline TpdoMapping default_tpdo1_mapping() noexcept {
  TpdoMapping m;
  m.entries[0] = {0x6041, 0, 16};
  m.entries[1] = {0x6064, 0, 32};
  m.count = 2;
  return m;
}
[[nodiscard]] inline TpdoMapping default_tpdo2_mapping() noexcept {
  TpdoMapping m;
  m.entries[0] = {0x606C, 0, 32};
  m.entries[1] = {0x60F4, 0, 32};
  m.count = 2;
  return m;
}

/// One drive as the master configures and supervises it.
struct DriveConfig {
  std::uint8_t node_id = 1;
  AxisScale scale{};                               ///< counts <-> arm radians
  std::uint32_t following_error_window_counts = 100'000;  ///< 0x6065 [counts]
  std::uint16_t following_error_timeout_ms = 10;   ///< 0x6066 [ms]
  std::uint16_t heartbeat_producer_ms = 50;        ///< 0x1017 on the drive [ms]
  std::uint16_t heartbeat_timeout_ms = 150;        ///< master's consumer time for it [ms]
  std::int16_t abort_connection_option = 1;        ///< 0x6007: 1 fault, 2 disable voltage, 3 quick stop
  std::uint8_t tpdo2_every_n_syncs = 10;           ///< 0x1801 sub2 (1..240); 0 = TPDO2 disabled
  TpdoMapping tpdo1 = default_tpdo1_mapping();     ///< TPDO1 (0x180 + n), every SYNC
  TpdoMapping tpdo2 = default_tpdo2_mapping();     ///< TPDO2 (0x280 + n), every n-th SYNC
};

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
  std::uint32_t boot_timeout_ms = 3000;          ///< start(): wait for boot-up [ms]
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

/// What the application asks of one drive.
enum class Request : std::uint8_t { kDisable, kEnable, kQuickStop };

struct DriveState {
  std::uint8_t node_id = 0;
  cia402::PowerState power = cia402::PowerState::kUnknown;
  NmtState nmt = NmtState::kBootUp;  ///< from the last heartbeat
  bool heartbeat_seen = false;
  bool configured = false;           ///< SDO configuration done and NMT start sent
  bool reconfiguring = false;        ///< an SDO (re)configuration is running
  Request request = Request::kDisable;
  bool operation_enabled = false;    ///< power == Operation enabled
  bool following_target = false;     ///< statusword bit 12
  bool following_error = false;      ///< statusword bit 13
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

struct BusState {
  can::ControllerState controller = can::ControllerState::kErrorActive;
  bool fault = false;                    ///< bus-off or repeated TX drops (latched)
  std::uint64_t frames_received = 0;
  std::uint64_t error_frames = 0;
  std::uint64_t malformed_frames = 0;    ///< from our nodes, unusable (all nodes)
  std::uint64_t foreign_frames = 0;      ///< not from our nodes, or not a function we consume
  std::uint64_t tx_frames = 0;
  std::uint64_t tx_dropped = 0;          ///< TX queue full, frame dropped
  std::uint64_t tx_failures = 0;
  std::uint32_t tx_consecutive_drops = 0;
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

class Master {
 public:
  /// Validates `config` (throws std::invalid_argument) and prepares every buffer. `channel`
  /// must outlive the master.
  Master(const MasterConfig& config, Channel& channel);

  /// SocketCAN endpoint settings for this configuration: our nodes' EMCY, TPDO1/2, SDO response
  /// and heartbeat identifiers (when kernel_filter), error frames, loopback on.
  [[nodiscard]] static can::EndpointConfig endpoint_config(const MasterConfig& config,
                                                           const std::string& interface);

  /// Off the RT path: boot-up / reset communication, SDO configuration of every drive. Throws
  /// std::runtime_error naming the node and the object.
  void start();

  // ---- real-time ----
  /// receive(now) + send(targets, now) + snapshot(out); targets in drive counts.
  void cycle(const std::array<std::int32_t, kMaxDrives>& target_counts, std::int64_t now_ns,
             DriveStates& out) noexcept;
  /// The same on CLOCK_MONOTONIC.
  void cycle(const std::array<std::int32_t, kMaxDrives>& target_counts, DriveStates& out) noexcept;
  /// Drains the channel and supervises the drives.
  void receive(std::int64_t now_ns) noexcept;
  /// CiA 402 step per drive, RPDO1s, SYNC, master heartbeat, NMT/SDO when due.
  void send(const std::array<std::int32_t, kMaxDrives>& target_counts, std::int64_t now_ns) noexcept;
  void snapshot(DriveStates& out) const noexcept;

  void request(std::size_t drive, Request request) noexcept;
  void request_all(Request request) noexcept;
  void enable_all() noexcept { request_all(Request::kEnable); }
  void disable_all() noexcept { request_all(Request::kDisable); }
  void quick_stop_all() noexcept { request_all(Request::kQuickStop); }
  /// Clears latched faults whose cause is gone, resets a drive in Fault (rising edge of
  /// controlword bit 7) and reconfigures a drive that reset or left Operational.
  void fault_reset(std::size_t drive) noexcept;
  void fault_reset_all() noexcept;

  // ---- off the RT path, only while cycle() is not being called ----
  /// Expedited SDO upload; throws std::runtime_error on abort (with its text) or timeout.
  std::uint32_t sdo_read(std::size_t drive, std::uint16_t index, std::uint8_t subindex);
  /// Expedited SDO download of `size` bytes (1..4).
  void sdo_write(std::size_t drive, std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
                 std::uint8_t size);

  [[nodiscard]] const MasterConfig& config() const noexcept { return config_; }
  [[nodiscard]] const BusBudget& budget() const noexcept { return budget_; }
  [[nodiscard]] const BusBudgetInput& budget_input() const noexcept { return budget_input_; }
  [[nodiscard]] std::size_t drive_count() const noexcept { return count_; }
  [[nodiscard]] bool started() const noexcept { return started_; }

 private:
  struct SdoStep {
    bool read = false;  ///< read and compare with `value` instead of writing
    std::uint16_t index = 0;
    std::uint8_t subindex = 0;
    std::uint8_t size = 0;
    std::uint32_t value = 0;
  };
  static constexpr std::size_t kMaxSteps = 40;

  enum class SdoResult : std::uint8_t { kIdle, kPending, kDone, kAborted, kTimedOut, kMismatch };
  struct SdoTransfer {
    SdoResult result = SdoResult::kIdle;
    bool sent = false;
    bool read = false;
    std::uint16_t index = 0;
    std::uint8_t subindex = 0;
    std::uint8_t size = 0;
    std::uint32_t value = 0;      ///< written value, or the value read
    std::uint32_t abort_code = 0;
    std::int64_t deadline_ns = 0;
    std::uint8_t retries_left = 0;
  };

  enum class ResetPhase : std::uint8_t { kNone, kLow, kHigh };

  struct Axis {
    DriveConfig config{};
    std::array<SdoStep, kMaxSteps> steps{};
    std::size_t step_count = 0;
    // configuration sequencer
    bool sequencing = false;
    bool preop_pending = false;
    std::size_t next_step = 0;
    SdoTransfer sdo{};
    bool nmt_start_pending = false;
    bool configured = false;
    bool expect_operational = false;
    bool booted = false;
    // supervision
    bool heartbeat_seen = false;
    NmtState nmt = NmtState::kBootUp;
    std::int64_t last_heartbeat_ns = 0;
    std::int64_t nmt_start_ns = 0;
    bool operational_seen = false;  ///< an Operational heartbeat since the last NMT start
    bool tpdo1_since_sync = false;
    bool tpdo1_fresh = false;
    std::uint32_t tpdo1_missed = 0;
    std::uint32_t not_following = 0;
    std::uint32_t faults = 0;
    std::uint32_t active = 0;
    bool clearing = false;  ///< fault_reset() running: causes that disappear are unlatched
    // process data
    bool position_valid = false;
    std::uint16_t statusword = 0;
    std::int32_t position = 0;
    std::int64_t tpdo1_timestamp_ns = 0;
    bool tpdo2_valid = false;
    std::int32_t velocity = 0;
    std::int32_t following_error = 0;
    std::int16_t torque = 0;
    std::int8_t mode_display = 0;
    std::uint16_t error_code = 0;
    // CiA 402
    Request request = Request::kDisable;
    ResetPhase reset_phase = ResetPhase::kNone;
    std::uint32_t reset_cycles = 0;
    bool was_enabled = false;
    std::uint16_t controlword = 0;
    std::int32_t target = 0;
    bool target_limited = false;
    // reports
    std::uint16_t last_emcy_code = 0;
    std::uint8_t last_emcy_register = 0;
    std::uint32_t emcy_count = 0;
    std::uint32_t last_sdo_abort = 0;
    std::uint16_t last_sdo_index = 0;
    std::uint8_t last_sdo_subindex = 0;
    std::uint64_t malformed = 0;
    std::uint32_t boot_ups = 0;
  };

  void build_steps(Axis& axis) const;
  [[nodiscard]] int find(std::uint8_t node) const noexcept;
  void process(const can::RxFrame& frame, std::int64_t now_ns) noexcept;
  void on_sdo(Axis& axis, const Sdo& sdo) noexcept;
  /// Unpacks a TPDO by its mapping; false when the length does not match it.
  [[nodiscard]] static bool unpack(const can_frame& frame, const TpdoMapping& mapping, Axis& axis) noexcept;
  void on_heartbeat(Axis& axis, const Heartbeat& hb, std::int64_t now_ns) noexcept;
  void supervise(std::int64_t now_ns) noexcept;
  void latch(Axis& axis, std::uint32_t bits) noexcept;
  void latch_all(std::uint32_t bits) noexcept;
  void begin_sequence(Axis& axis) noexcept;
  void step_sequence(Axis& axis, std::int64_t now_ns) noexcept;
  void begin_transfer(Axis& axis, bool read, std::uint16_t index, std::uint8_t subindex,
                      std::uint32_t value, std::uint8_t size) noexcept;
  void pump_transfer(Axis& axis, std::int64_t now_ns) noexcept;
  void step_cia402(Axis& axis, std::int32_t target) noexcept;
  void transmit(const can_frame& frame) noexcept;
  void wait_and_pump(int timeout_ms);
  [[nodiscard]] std::string transfer_error(const Axis& axis, const char* what) const;
  [[nodiscard]] std::string node_name(const Axis& axis) const;

  MasterConfig config_;
  Channel& channel_;
  BusBudgetInput budget_input_{};
  BusBudget budget_{};
  std::array<Axis, kMaxDrives> axes_{};
  std::size_t count_ = 0;
  std::uint8_t interpolation_value_ = 1;
  std::int8_t interpolation_exponent_ = -3;

  bool started_ = false;
  bool first_cycle_ = true;
  std::uint64_t cycle_ = 0;
  std::uint8_t sync_counter_ = 0;
  std::int64_t next_master_heartbeat_ns_ = 0;
  BusState bus_{};
};

}  // namespace tau::canopen
