#pragma once
// CANopen master (CiA 301 subset) + CiA 402 cyclic-synchronous-position driver for up to three
// drives on one CAN channel. It composes the parts that do the work:
// - config.hpp: MasterConfig/DriveConfig and validate();
// - sdo_client.hpp: one expedited SDO transfer in flight per drive;
// - configurator.hpp: the SDO steps of a drive's configuration and their sequencer;
// - supervision.hpp: heartbeat, NMT state, EMCY, TPDO1 silence, statusword faults, latching;
// - cia402_step.hpp: the pure CiA 402 step (controlword and target per cycle).
// Each drive has one DriveState (drive_state.hpp), the one copy of what is reported, next to
// the parts' private memory.
//
// Two phases (reference §3.3):
// - Off the real-time path: the constructor validates the configuration (validate()) and
//   throws std::invalid_argument naming the field and the fix; start() resets communication of
//   every drive, waits for its boot-up, configures it by SDO (0x6060 = 8 read back via 0x6061,
//   0x60C2 = SYNC period, 0x1006, 0x6065/0x6066, 0x6007, 0x1016 watching the master, PDO
//   mapping and transmission types, 0x1017) and throws SdoFailure (sdo_error.hpp) on any abort,
//   timeout or read-back mismatch, naming node, object and abort text; it reads 0x1001/0x1003 (stored errors: reported, cleared or refused
//   by clear_stored_errors) and 0x1008/0x1009/0x100A (segmented SDO) for device_info(). NMT
//   start is sent by the first cycle, right before the first SYNC,
//   so no drive sees a SYNC or heartbeat gap between start-up and streaming.
// - Real-time: cycle() (= receive() + send()) is noexcept, allocation-free and does only
//   non-blocking channel I/O. Per cycle it drains the channel (TPDOs, heartbeats, EMCY, SDO
//   responses, error frames), supervises every drive, walks the CiA 402 state machine
//   (Shutdown -> Switch on -> Enable operation with the target seeded to the actual position),
//   sends one RPDO1 per drive, the SYNC, and the master heartbeat when due.
//
// Units: the master owns the axis scale. Targets come in arm radians and are converted with
// each drive's DriveConfig::scale; DriveState reports positions in counts and radians.
//
// Order inside a cycle: the RPDOs go out right before the SYNC, so the drives latch them at that
// SYNC (a synchronous RPDO takes effect at the next SYNC); the TPDOs answering that SYNC are read
// by the following cycle. A controller therefore sees positions one cycle old.
//
// Threading: everything after start() belongs to the one thread that calls cycle(); the request
// functions (request(), fault_reset(), ...) are real-time safe and must be called from it.
#include <linux/can.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "tau/can/socketcan.hpp"
#include "tau/canopen/bus_budget.hpp"
#include "tau/canopen/channel.hpp"
#include "tau/canopen/cia402_step.hpp"
#include "tau/canopen/config.hpp"
#include "tau/canopen/configurator.hpp"
#include "tau/canopen/drive_state.hpp"
#include "tau/canopen/frames.hpp"
#include "tau/canopen/sdo_client.hpp"
#include "tau/canopen/sdo_error.hpp"
#include "tau/canopen/supervision.hpp"
#include "tau/canopen/units.hpp"

namespace tau::canopen {

class Master final : private FrameSink {
 public:
  /// validate(config) (throws std::invalid_argument) and prepares every buffer. `channel`
  /// must outlive the master.
  Master(const MasterConfig& config, Channel& channel);

  /// SocketCAN endpoint settings for this configuration: our nodes' EMCY, TPDO1/2, SDO response
  /// and heartbeat identifiers (when kernel_filter), error frames, loopback on.
  [[nodiscard]] static can::EndpointConfig endpoint_config(const MasterConfig& config,
                                                           const std::string& interface);

  /// Off the RT path: boot-up / reset communication, SDO configuration of every drive. Throws
  /// SdoFailure (a std::runtime_error) for a failed SDO transfer, std::runtime_error for the
  /// rest (no boot-up, stored errors), each naming the node and the object.
  void start();

  // ---- real-time ----
  /// receive(now) + send(targets, now) + snapshot(out); targets in arm radians [rad].
  void cycle(const std::array<double, kMaxDrives>& target_rad, std::int64_t now_ns,
             DriveStates& out) noexcept;
  /// The same on CLOCK_MONOTONIC.
  void cycle(const std::array<double, kMaxDrives>& target_rad, DriveStates& out) noexcept;
  /// Drains the channel and supervises the drives.
  void receive(std::int64_t now_ns) noexcept;
  /// CiA 402 step per drive, RPDO1s (targets [rad] -> counts by each drive's scale), SYNC,
  /// master heartbeat, NMT/SDO when due.
  void send(const std::array<double, kMaxDrives>& target_rad, std::int64_t now_ns) noexcept;
  /// One DriveState copy per drive, the bus figures (the channel's counters) and the summary.
  void snapshot(DriveStates& out) const noexcept;

  /// Sets what the application asks of `drive`; cheap and idempotent, so it may be called every
  /// cycle. The master's own quick stop (stop_all_on_fault turned an enable into a quick stop)
  /// holds against kEnable while any fault is latched; another request or a fault reset that
  /// clears every fault ends the hold.
  void request(std::size_t drive, Request request) noexcept;
  void request_all(Request request) noexcept;
  void enable_all() noexcept { request_all(Request::kEnable); }
  void disable_all() noexcept { request_all(Request::kDisable); }
  void quick_stop_all() noexcept { request_all(Request::kQuickStop); }
  /// Clears latched faults whose cause is gone, resets a drive in Fault (rising edge of
  /// controlword bit 7) and reconfigures a drive that reset or left Operational.
  void fault_reset(std::size_t drive) noexcept;
  void fault_reset_all() noexcept;

  /// Off the RT path, after the last cycle (the drives disabled): hands the drives back so that
  /// none faults when the master goes quiet. NMT enter pre-operational (PDOs and SYNC no longer
  /// expected), then by SDO each drive's controlword 0 (disable voltage: one the cycle could
  /// not disable is not left powered), heartbeat consumer of the master (0x1016:1) and SYNC
  /// supervision (0x1006) set to 0; the master heartbeat goes on meanwhile. Every drive is tried;
  /// throws std::runtime_error naming the drives whose SDO failed.
  void release();

  // ---- off the RT path, only while cycle() is not being called ----
  /// Expedited SDO upload; throws SdoFailure on abort (with its text) or timeout. The same for
  /// the three below.
  std::uint32_t sdo_read(std::size_t drive, std::uint16_t index, std::uint8_t subindex);
  /// SDO upload of a string or byte object (segmented when the server chooses, up to 256 bytes).
  std::string sdo_read_bytes(std::size_t drive, std::uint16_t index, std::uint8_t subindex);
  /// SDO download of a string or byte object (1..256 bytes; segmented above 4).
  void sdo_write_bytes(std::size_t drive, std::uint16_t index, std::uint8_t subindex,
                       std::string_view bytes);
  /// Expedited SDO download of `size` bytes (1..4).
  void sdo_write(std::size_t drive, std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
                 std::uint8_t size);

  /// What start() read of each drive: 0x1008 device name, 0x1009 hardware and 0x100A software
  /// version (empty when the drive has no such object; "?" with the reason when the read failed).
  struct DeviceInfo {
    std::string name;
    std::string hardware;
    std::string software;
    std::uint8_t error_register = 0;          ///< 0x1001 at start-up, before any clearing
    std::vector<std::uint32_t> stored_errors;  ///< 0x1003:1.. at start-up, newest first
    bool errors_cleared = false;              ///< start() cleared 0x1003 (clear_stored_errors)
    bool in_fault = false;                    ///< 0x1001 set by a present CiA 402 Fault
  };
  [[nodiscard]] const DeviceInfo& device_info(std::size_t drive) const { return info_.at(drive); }

  [[nodiscard]] const MasterConfig& config() const noexcept { return config_; }
  [[nodiscard]] const BusBudget& budget() const noexcept { return budget_; }
  [[nodiscard]] const BusBudgetInput& budget_input() const noexcept { return budget_input_; }
  [[nodiscard]] std::size_t drive_count() const noexcept { return count_; }
  [[nodiscard]] bool started() const noexcept { return started_; }

 private:
  /// One drive: the reported state plus what each part keeps for itself.
  struct Axis {
    DriveState state{};
    DriveConfig config{};
    SdoClient sdo{};
    Configurator configurator{};
    Watch watch{};
    Cia402Memory cia402{};
    bool nmt_start_pending = false;  ///< configured: NMT start goes out with the next cycle
    bool booted = false;             ///< start(): boot-up seen
    bool fault_stop = false;         ///< the master turned this drive's enable into a quick stop
  };

  void transmit(const can_frame& frame) noexcept override;
  [[nodiscard]] int find(std::uint8_t node) const noexcept;
  void process(const can::RxFrame& frame, std::int64_t now_ns) noexcept;
  void process_error_frame(const can_frame& frame) noexcept;
  void on_sdo(Axis& axis, const Sdo& sdo) noexcept;
  /// Unpacks a TPDO by its mapping; false when the length does not match it.
  [[nodiscard]] static bool unpack(const can_frame& frame, const TpdoMapping& mapping, DriveState& state) noexcept;
  /// Packs RPDO1 of `axis` by its mapping (controlword and target sent; offsets 0).
  static void pack_rpdo1(const Axis& axis, can_frame& frame) noexcept;
  void on_boot_up(Axis& axis) noexcept;
  void latch(Axis& axis, std::uint32_t bits) noexcept;
  void latch_all(std::uint32_t bits) noexcept;
  /// stop_all_on_fault: every drive asked to enable is quick-stopped.
  void stop_all() noexcept;
  [[nodiscard]] bool any_latched() const noexcept;
  [[nodiscard]] bool bus_condition_present() const noexcept;
  void begin_sequence(Axis& axis) noexcept;
  void step_sequence(Axis& axis, std::int64_t now_ns) noexcept;
  void send_nmt_start(Axis& axis, std::int64_t now_ns) noexcept;
  void step_drive(Axis& axis, std::int32_t target_counts) noexcept;
  void pump_sdo(Axis& axis, std::int64_t now_ns) noexcept;
  void wait_and_pump(int timeout_ms);
  void wait_for_boot_up();
  void configure_all();
  void read_device_info();
  void check_stored_errors();
  void run_transfer(Axis& axis);

  MasterConfig config_;
  Channel& channel_;
  BusBudgetInput budget_input_{};
  BusBudget budget_{};
  std::array<Axis, kMaxDrives> axes_{};
  std::size_t count_ = 0;

  bool started_ = false;
  bool first_cycle_ = true;
  /// A cause latched while send() packs the RPDOs (TPDO1 silence, TX drops): the quick stop
  /// waits for the end of the drives' RPDOs, so no drive gets it in that cycle and the user's
  /// next request (the loop's Disable voltage) is what the drives see next.
  bool packing_rpdos_ = false;
  bool stop_after_rpdos_ = false;
  std::uint64_t cycle_ = 0;
  std::uint8_t sync_counter_ = 0;
  std::int64_t next_master_heartbeat_ns_ = 0;
  BusState bus_{};  ///< the master's own figures; the channel's are added by snapshot()
  std::array<DeviceInfo, kMaxDrives> info_{};  ///< off the RT path (start())
};

}  // namespace tau::canopen
