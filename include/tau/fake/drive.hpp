#pragma once
// The fake CiA 402 drive: one CANopen node as a pure, steppable state machine.
//
// No sockets, no clock reads, no threads: the runner (DriveRunner) feeds received frames with
// on_frame(frame, now_ns), calls on_tick(now_ns) at next_deadline_ns() at the latest, and sends
// what pop_tx(now_ns, frame) hands out. The same sequence of calls gives the same frames, so the
// unit tests drive it directly. All methods after construction are noexcept and allocation-free.
//
// Behaviour (details in drivers/fake/README.md):
// - CiA 301: boot-up on power-on and after reset node/communication; NMT Pre-operational,
//   Operational, Stopped; heartbeat producer 0x1017; heartbeat consumer 0x1016 (monitoring
//   starts with the first heartbeat of the watched node; timeout -> EMCY 0x8130, the 0x6007
//   reaction and the 0x1029 NMT reaction); SYNC timeout after 1.5 x 0x1006 (EMCY 0x8100 and the
//   0x6007 reaction); SDO server, expedited, with CiA 301 abort codes; EMCY producer.
// - Synchronous PDOs packed by the mapping in force (CiA 301 mapping procedure, up to 8 entries
//   and 64 bits); default RPDO1 (0x200+n) = 0x6040 + 0x607A, latched at the next SYNC; TPDO1
//   (0x180+n) = 0x6041 + 0x6064 every 0x1800 sub2 SYNCs (default 1); TPDO2 (0x280+n) = 0x606C +
//   0x60F4 every 0x1801 sub2 SYNCs; sync window 0x1007.
// - Errors: one EMCY per occurrence with 0x1001, EMCY 0x0000 when it goes away; history 0x1003;
//   errors stored at boot (DriveSpec::stored_errors) refuse NMT Start until 0x1003:0 = 0.
// - CiA 402 power state machine per canopen-reference.md §2 (fault reset on the rising edge of
//   controlword bit 7 only; quick stop per 0x605A); CSP (0x6060 = 8): the target latched at
//   SYNC k is interpolated linearly over the interpolation period 0x60C2 and followed by the
//   MotorModel; statusword bit 12 = following the target, bit 13 = following error (window
//   0x6065 exceeded for longer than 0x6066 -> Fault, EMCY 0x8611).
// - Safe torque off (SafeTorqueOff): power stage off, statusword bit 4 low, bit 15 high.
#include <linux/can.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <variant>

#include "tau/canopen/frames.hpp"
#include "tau/fake/motor_model.hpp"
#include "tau/fake/object_dictionary.hpp"

namespace tau::fake {

using canopen::NmtState;
using cia402::PowerState;

/// Identity object 0x1018.
struct Identity {
  std::uint32_t vendor_id = 0x00000A1D;
  std::uint32_t product_code = 0x00000402;
  std::uint32_t revision = 0x00010000;
  std::uint32_t serial_number = 0;  ///< 0 = 1000 + node-ID
  /// 0x1008 / 0x1009 / 0x100A (VISIBLE_STRING, read-only; uploaded segmented when longer than
  /// 4 bytes). Fixed-size so the spec stays trivially copyable; at most 63 characters.
  std::array<char, 64> device_name{"TAU fake CiA 402 servo drive"};
  std::array<char, 64> hardware_version{"sim-1"};
  std::array<char, 64> software_version{"tau-fake-drive 0.1"};
};

/// Depth of the pre-defined error field 0x1003 (and the most stored errors a drive boots with).
inline constexpr std::size_t kErrorHistoryDepth = 8;

/// Static configuration of one fake drive (defaults of its object dictionary and its axis).
struct DriveSpec {
  std::uint8_t node_id = 1;
  Identity identity{};
  MotorParams motor{};
  std::int32_t initial_position_counts = 0;
  std::uint16_t heartbeat_period_ms = 0;                  ///< 0x1017 default (0 = off)
  std::uint8_t tpdo2_every_n_syncs = 10;                  ///< 0x1801 sub2 default (1..240)
  std::uint32_t following_error_window_counts = 100'000;  ///< 0x6065 default
  std::uint16_t following_error_timeout_ms = 10;          ///< 0x6066 default
  std::int16_t abort_connection_option = 1;               ///< 0x6007 default (1 = fault)
  std::int16_t quick_stop_option = 2;  ///< 0x605A default (2 = ramp, then disabled)
  std::int64_t boot_delay_ns = 0;      ///< power-on to boot-up message
  /// Errors the drive has stored when it boots (EMCY codes, oldest first, 0 = unused): after
  /// each boot-up they are in 0x1003 (newest at sub1), 0x1001 is set, one EMCY per code follows
  /// the boot-up message, and NMT Start is refused until 0x1003:0 = 0 clears them.
  std::array<std::uint16_t, kErrorHistoryDepth> stored_errors{};
};

/// Throws std::invalid_argument naming the field when the configuration is unusable.
void validate(const DriveSpec& config);

/// An EMCY error code a node has stored at boot (RunnerOptions, `--stored-error [NODE:]CODE`).
struct StoredError {
  std::uint8_t node = 0;  ///< 0 = every node
  std::uint16_t code = 0;
};

// ---- fault injection ------------------------------------------------------------------------
/// Enter Fault with this EMCY code (written to 0x603F, sent in an EMCY). With `latched` the
/// cause persists: fault reset is refused until the injection is cleared.
struct InjectFault {
  std::uint16_t emcy_code = 0x5530;
  bool latched = false;
};
/// Stop producing heartbeats (the rest goes on).
struct StopHeartbeat {};
/// Stop answering SYNC and PDOs: no TPDOs, received RPDOs and SYNCs are dropped.
struct Silence {};
/// Keep running but ignore received targets: hold position, statusword bit 12 = 0.
struct IgnoreTarget {};
/// Delay every frame the drive sends by this long (0 = no delay).
struct DelayResponses {
  std::uint32_t delay_ms = 0;
};
/// Send malformed frames: TPDO1 with 5 instead of 6 bytes, TPDO2 with 7 instead of 8,
/// heartbeats with 2 bytes, and one 29-bit and one RTR frame on the TPDO1 identifier per SYNC.
struct SendMalformed {};
/// Drop off the bus (no frames either way, volatile state lost) for `off_ms`, then power up
/// again with a boot-up message. off_ms = 0: stay off until cleared.
struct DropOut {
  std::uint32_t off_ms = 0;
};
/// Safe torque off (the drive's STO input, as a safety controller drives it after an emergency
/// stop): on, the power stage cannot be enabled (no torque; the axis stays where it is, as its
/// holding brake would keep it), statusword bit 4 "voltage enabled" is low and the vendor STO
/// bit (kStatuswordStoBit) high; a drive in Switched on, Operation enabled or Quick stop active
/// drops to Switch on disabled, Shutdown still reaches Ready to switch on, Switch on and Enable
/// operation are not honoured. Off: the normal CiA 402 sequence enables it again. The input
/// outlives power cycles (a drop-out); `clear` releases it.
struct SafeTorqueOff {
  bool active = true;
};
/// The manufacturer-specific statusword bit the fake sets while STO is on (as the Lenze i700
/// reports STO in bit 15 of 0x6041).
inline constexpr unsigned kStatuswordStoBit = 15;
/// Clear every injection (a latched fault becomes resettable; a drive that dropped out
/// comes back; STO is released).
struct ClearInjections {};

/// Short name used in tests: `bus.inject(2, tau::fake::Fault{0x2310})`.
using Fault = InjectFault;

using Injection = std::variant<InjectFault, StopHeartbeat, Silence, IgnoreTarget, DelayResponses,
                               SendMalformed, DropOut, SafeTorqueOff, ClearInjections>;

/// One received RPDO1 (target) and the SYNC at which it takes effect.
struct TargetRecord {
  std::uint8_t node = 0;
  std::uint64_t sync_count = 0;  ///< number of the SYNC (1 = first since power-on) it is latched at
  std::int16_t sync_counter = -1;  ///< counter byte of the SYNC that latched it; -1 = no counter
  std::int64_t rx_time_ns = 0;     ///< when the RPDO arrived
  std::uint16_t controlword = 0;
  std::int32_t target_counts = 0;
  /// Another RPDO arrived before that SYNC, so this one never took effect (sync_counter -1).
  bool superseded = false;
  /// Position actual (0x6064) [counts] at the SYNC that latched it, before it takes effect: where
  /// the axis really was then (0 when superseded).
  std::int32_t actual_counts = 0;
};

/// Counters of what the drive saw and did.
struct DriveCounters {
  std::uint64_t frames_received = 0;
  std::uint64_t frames_ignored = 0;      ///< not addressed to this node / not part of its OD
  std::uint64_t malformed_received = 0;  ///< wrong DLC for its COB-ID (PDO, SYNC, NMT, SDO)
  std::uint64_t syncs = 0;
  std::uint64_t rpdos = 0;
  std::uint64_t sdo_requests = 0;
  std::uint64_t sdo_aborts = 0;
  std::uint64_t tpdos_sent = 0;
  std::uint64_t emcys_sent = 0;
  std::uint64_t heartbeats_sent = 0;
  std::uint64_t boot_ups = 0;
  std::uint64_t tx_dropped = 0;  ///< TX queue full
  std::uint64_t target_log_dropped = 0;
  std::uint64_t rpdos_outside_window = 0;  ///< synchronous RPDOs after the 0x1007 window: dropped
  std::uint64_t tpdos_outside_window = 0;  ///< synchronous TPDOs not sent within the window
  std::uint64_t nmt_start_refused = 0;     ///< NMT Start while a stored error is present
};

class Drive {
 public:
  static constexpr std::size_t kTxCapacity = 64;
  static constexpr std::size_t kTargetLogCapacity = 1024;

  /// Builds the object dictionary. Throws std::invalid_argument on a bad config.
  explicit Drive(const DriveSpec& config);

  /// Power on at `now_ns`: boot-up after boot_delay_ns, then Pre-operational.
  void power_on(std::int64_t now_ns) noexcept;
  /// A frame from the bus (any identifier; foreign ones are counted and ignored).
  void on_frame(const can_frame& frame, std::int64_t now_ns) noexcept;
  /// Timers: heartbeat producer/consumer, SYNC timeout, boot, drop-out, motor ramps.
  void on_tick(std::int64_t now_ns) noexcept;
  /// Next frame due at `now_ns` (delayed frames wait); false when none.
  [[nodiscard]] bool pop_tx(std::int64_t now_ns, can_frame& out) noexcept;
  /// When on_tick() or pop_tx() next has something to do (INT64_MAX = nothing pending).
  [[nodiscard]] std::int64_t next_deadline_ns() const noexcept;
  /// Oldest unread target record; false when none.
  [[nodiscard]] bool pop_target_record(TargetRecord& out) noexcept;

  void inject(const Injection& injection, std::int64_t now_ns) noexcept;

  // ---- observers ----
  [[nodiscard]] std::uint8_t node_id() const noexcept { return config_.node_id; }
  [[nodiscard]] NmtState nmt_state() const noexcept { return nmt_.state; }
  [[nodiscard]] bool online() const noexcept { return nmt_.online; }
  [[nodiscard]] PowerState power_state() const noexcept { return cia402_.power; }
  [[nodiscard]] std::uint16_t statusword() const noexcept;
  [[nodiscard]] std::int32_t position_actual_counts() const noexcept;
  [[nodiscard]] std::int32_t velocity_actual_counts_per_s() const noexcept;
  /// Position demand minus position actual [counts] (0x60F4).
  [[nodiscard]] std::int32_t following_error_counts() const noexcept;
  /// The target latched at the last SYNC (what the axis is moving to).
  [[nodiscard]] std::int32_t latched_target_counts() const noexcept {
    return cia402_.latched_target;
  }
  [[nodiscard]] std::uint16_t latched_controlword() const noexcept { return cia402_.latched_cw; }
  [[nodiscard]] std::uint16_t error_code() const noexcept;  ///< 0x603F
  [[nodiscard]] std::uint64_t sync_count() const noexcept { return sync_.count; }
  [[nodiscard]] const DriveCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const ObjectDictionary& od() const noexcept { return od_; }
  [[nodiscard]] const MotorModel& motor() const noexcept { return motor_; }
  [[nodiscard]] const DriveSpec& config() const noexcept { return config_; }
  /// True while errors stored at boot (DriveSpec::stored_errors) are present (until 0x1003:0 = 0).
  [[nodiscard]] bool stored_errors_present() const noexcept { return errors_.stored_present; }
  /// True while safe torque off is on (SafeTorqueOff).
  [[nodiscard]] bool sto_active() const noexcept { return injected_.sto; }
  /// The text of a visible-string object (0x1008/9/A of the identity, the label 0x2100) at
  /// sub-index `sub`, or nullptr when it is not one.
  [[nodiscard]] const char* string_object(std::uint16_t index, std::uint8_t sub) const noexcept;
  /// The visible-string objects (sub 0, outside the table; od().string_at() describes them).
  static constexpr std::array<std::uint16_t, 4> kStringObjects{0x1008, 0x1009, 0x100A, 0x2100};
  /// 0x2100 "axis label": VISIBLE_STRING, rw, up to kLabelBytes (written by segmented download
  /// when longer than 4 bytes; empty at power-on).
  static constexpr std::uint16_t kLabelObject = 0x2100;
  static constexpr std::size_t kLabelBytes = 32;

 private:
  struct TxSlot {
    can_frame frame;
    std::int64_t due_ns;
    std::int64_t expires_ns;  ///< a synchronous TPDO not sent by then is dropped (0x1007)
  };
  /// A PDO's mapping in force, compiled from 0x1600/0x1A0x into OD slots.
  struct PdoMap {
    std::array<std::uint8_t, 8> slot{};
    std::array<std::uint8_t, 8> bytes{};
    std::uint8_t count = 0;
    std::uint8_t length = 0;  ///< bytes of the PDO
  };
  /// An RPDO received and waiting for its SYNC (or an SDO target write).
  struct PendingRpdo {
    bool valid = false;
    bool has_cw = false;
    bool has_target = false;
    std::uint8_t n_other = 0;
    std::uint16_t cw = 0;
    std::int32_t target = 0;
    std::array<std::uint8_t, 8> other_slot{};
    std::array<std::uint32_t, 8> other_value{};
    TargetRecord record{};
  };
  /// Communication errors (CiA 301): each raises EMCY once per occurrence and sets 0x1001 bit 4.
  enum CommError : std::uint8_t {
    kErrHeartbeat = 1U << 0,
    kErrSyncTimeout = 1U << 1,
    kErrRpdoShort = 1U << 2,
    kErrRpdoLong = 1U << 3,
    kErrSyncLength = 1U << 4,
  };
  enum PdoIndex : std::uint8_t { kRpdo1 = 0, kTpdo1 = 1, kTpdo2 = 2 };
  struct Consumer {
    std::uint8_t node = 0;
    std::uint32_t timeout_ms = 0;
    bool active = false;  ///< started by the first heartbeat
    bool timed_out = false;
    std::int64_t last_ns = 0;
  };

  // ---- the drive's state, one struct per concern (defaults = the state at construction) ----
  /// NMT life cycle (power, boot-up, the NMT state) and the heartbeat producer (0x1017).
  struct Nmt {
    bool online = false;  ///< powered and on the bus (false after a drop-out)
    bool booted = false;  ///< the boot-up message is sent
    NmtState state = NmtState::kBootUp;
    std::int64_t boot_at_ns = 0;         ///< when the boot-up message is due
    std::int64_t next_heartbeat_ns = 0;  ///< when the producer sends its next heartbeat
  };
  /// SYNC consumer and its supervision (timeout 1.5 x 0x1006).
  struct Sync {
    std::uint64_t count = 0;    ///< SYNCs since boot-up
    std::int64_t last_ns = -1;  ///< when the last one arrived (-1 = none since boot-up)
    bool timed_out = false;
  };
  /// CiA 402 power state machine and what it latched at the last SYNC.
  struct Cia402 {
    PowerState power = PowerState::kNotReadyToSwitchOn;
    std::uint16_t latched_cw = 0;
    std::int32_t latched_target = 0;
    std::int64_t fe_since_ns = -1;  ///< following error outside 0x6065 since (-1 = inside)
    bool following_error = false;   ///< statusword bit 13
    bool fault_latched = false;     ///< an injected latched fault: fault reset is refused
    bool internal_limit = false;    ///< the last target was outside 0x607D: statusword bit 11
  };
  /// The CSP position demand [counts]: a linear ramp from `from` at start_ns to `to` over
  /// len_ns (0 = holding `to`), and the time up to which the motor model has followed it.
  struct Demand {
    double from = 0.0;
    double to = 0.0;
    std::int64_t start_ns = 0;
    std::int64_t len_ns = 0;
    std::int64_t motor_time_ns = 0;
    [[nodiscard]] double at(std::int64_t t_ns) const noexcept;
    [[nodiscard]] double velocity_at(std::int64_t t_ns) const noexcept;  ///< [counts/s]
    /// The ramp has not ended at motor_time_ns.
    [[nodiscard]] bool ramping() const noexcept;
  };
  /// What makes up the error register 0x1001: fault bits | stored-error bits |
  /// (communication errors ? 0x11 : 0).
  struct Errors {
    std::uint8_t comm = 0;            ///< CommError bits
    std::uint8_t fault_register = 0;  ///< of the fault's code, until fault reset
    std::uint8_t stored_register = 0;
    bool stored_present = false;  ///< DriveSpec::stored_errors present (until 0x1003:0 = 0)
  };
  /// The injections in force (Injection); an InjectFault lives in Cia402::fault_latched.
  struct Injections {
    bool no_heartbeat = false;
    bool silence = false;
    bool ignore_target = false;
    bool malformed = false;
    bool dropped_out = false;
    bool sto = false;  ///< safe torque off (SafeTorqueOff)
    std::int64_t delay_ns = 0;
    std::int64_t dropout_until_ns = 0;  ///< 0 = until cleared
  };
  /// The PDOs: the mappings in force, the RPDO waiting for its SYNC, the TPDO rate countdowns.
  struct Pdos {
    std::array<PdoMap, 3> maps{};  ///< by PdoIndex
    PendingRpdo pending{};
    std::uint64_t tpdo1_countdown = 1;  ///< SYNCs to the next TPDO1
    std::uint64_t tpdo2_countdown = 1;
  };
  /// A segmented SDO upload in progress (of a visible string; text == nullptr = none).
  struct SegmentedUpload {
    const char* text = nullptr;
    std::size_t offset = 0;
    std::size_t length = 0;
    std::uint16_t index = 0;
    bool toggle = false;  ///< the toggle the next request must carry
  };
  /// A segmented SDO download of the label in progress.
  struct SegmentedDownload {
    bool active = false;
    bool toggle = false;  ///< the toggle the next segment must carry
    std::size_t length = 0;
    std::size_t announced = 0;
    std::array<char, kLabelBytes + 1> text{};  ///< the label being downloaded
  };
  /// The SDO server's segmented transfers (one at a time, like the SDO channel itself) and the
  /// label they write.
  struct SdoServer {
    SegmentedUpload upload{};
    SegmentedDownload download{};
    std::array<char, kLabelBytes + 1> label{};  ///< 0x2100, NUL-terminated
  };
  /// A fixed-capacity FIFO (no allocation): push() refuses an item when full.
  template <typename T, std::size_t N>
  struct Ring {
    std::array<T, N> items{};
    std::size_t head = 0;
    std::size_t count = 0;
    [[nodiscard]] bool empty() const noexcept { return count == 0; }
    [[nodiscard]] const T& front() const noexcept { return items[head]; }
    /// False (and nothing stored) when full.
    bool push(const T& item) noexcept {
      if (count == N) return false;
      items[(head + count) % N] = item;
      ++count;
      return true;
    }
    /// Drops the front item; its slot keeps its value until the next push.
    void pop() noexcept {
      head = (head + 1) % N;
      --count;
    }
    void clear() noexcept { count = 0; }
  };

  void build_od();
  void build_communication_od();
  void build_pdo_od();
  void build_profile_od();
  void boot_up(std::int64_t now_ns) noexcept;
  void reset_communication(std::int64_t now_ns) noexcept;
  void reset_node(std::int64_t now_ns) noexcept;
  void set_nmt(NmtState state, std::int64_t now_ns) noexcept;

  void handle_nmt(const can_frame& frame, std::int64_t now_ns) noexcept;
  void handle_sync(const can_frame& frame, std::int64_t now_ns) noexcept;
  void handle_rpdo1(const can_frame& frame, std::int64_t now_ns) noexcept;
  void apply_rpdo(const PendingRpdo& p, std::int64_t now_ns) noexcept;
  void compile_maps() noexcept;
  /// 0 when `raw` (index << 16 | sub << 8 | bits) may be mapped, else the SDO abort code.
  [[nodiscard]] std::uint32_t check_map_entry(std::uint32_t raw, bool rpdo) const noexcept;
  [[nodiscard]] std::uint32_t check_mapping_count(std::uint16_t mapping,
                                                  std::uint32_t n) const noexcept;
  [[nodiscard]] std::int64_t sync_window_ns() const noexcept;
  void set_mode(std::int8_t mode, std::int64_t now_ns) noexcept;
  void raise_error(std::uint8_t error, std::uint16_t code, bool emcy, std::int64_t now_ns) noexcept;
  void clear_error(std::uint8_t error, std::int64_t now_ns) noexcept;
  void update_error_register() noexcept;
  void push_error_history(std::uint16_t code) noexcept;
  void clear_error_history() noexcept;
  void handle_sdo(const can_frame& frame, std::int64_t now_ns) noexcept;
  void sdo_download_initiate_segmented(const canopen::Sdo& req, std::int64_t now_ns) noexcept;
  void sdo_upload(const canopen::Sdo& req, std::int64_t now_ns) noexcept;
  void sdo_upload_string(const canopen::Sdo& req, const char* text, std::int64_t now_ns) noexcept;
  void sdo_download(const can_frame& frame, const canopen::Sdo& req, std::int64_t now_ns) noexcept;
  void upload_segment(const can_frame& frame, std::int64_t now_ns) noexcept;
  void download_segment(const can_frame& frame, std::int64_t now_ns) noexcept;
  void handle_heartbeat(const can_frame& frame, std::int64_t now_ns) noexcept;

  std::uint32_t sdo_write(std::uint16_t index, std::uint8_t sub, std::uint8_t size, bool size_given,
                          std::uint32_t value, std::int64_t now_ns) noexcept;
  std::uint32_t check_write(const OdEntry& entry, std::uint32_t value) const noexcept;
  void after_write(std::uint16_t index, std::uint8_t sub, std::int64_t now_ns) noexcept;
  void refresh_process_objects() noexcept;
  void load_consumers() noexcept;

  void apply_controlword(std::uint16_t cw, std::int64_t now_ns) noexcept;
  void set_sto(bool active, std::int64_t now_ns) noexcept;
  void enter_fault(std::uint16_t code, std::int64_t now_ns) noexcept;
  /// Heartbeat or SYNC loss: error register, EMCY `code`, the 0x6007 reaction.
  void communication_error(std::uint8_t error, std::uint16_t code, std::int64_t now_ns) noexcept;
  /// The 0x6007 reaction of an enabled drive (fault with `code`, disable voltage, quick stop).
  void connection_lost(std::uint16_t code, std::int64_t now_ns) noexcept;
  void set_power(PowerState state, std::int64_t now_ns) noexcept;
  void advance_motor(std::int64_t now_ns) noexcept;
  void check_following_error(std::int64_t now_ns) noexcept;
  void latch_target(std::int32_t target, std::int64_t now_ns) noexcept;
  void hold_here(std::int64_t now_ns) noexcept;
  [[nodiscard]] bool follows_target() const noexcept;
  [[nodiscard]] std::int64_t interpolation_period_ns() const noexcept;

  void send(const can_frame& frame, std::int64_t now_ns,
            std::int64_t expires_ns = INT64_MAX) noexcept;
  void send_heartbeat(std::int64_t now_ns) noexcept;
  void send_emcy(std::uint16_t code, std::int64_t now_ns) noexcept;
  void send_sdo_abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code,
                      std::int64_t now_ns) noexcept;
  void send_tpdos(std::int64_t now_ns) noexcept;
  void send_tpdo(PdoIndex pdo, std::uint16_t communication, std::int64_t now_ns) noexcept;
  void record_target(const TargetRecord& record) noexcept;

  DriveSpec config_;
  ObjectDictionary od_;
  MotorModel motor_;
  Nmt nmt_{};
  Sync sync_{};
  Cia402 cia402_{};
  Demand demand_{};
  Errors errors_{};
  Injections injected_{};
  Pdos pdo_{};
  std::array<Consumer, 4> consumers_{};
  SdoServer sdo_{};
  Ring<TxSlot, kTxCapacity> tx_{};
  Ring<TargetRecord, kTargetLogCapacity> target_log_{};
  DriveCounters counters_{};
};

}  // namespace tau::fake
