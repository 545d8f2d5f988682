#pragma once
// Runs fake CiA 402 drives on a SocketCAN interface: one thread, one raw socket (tau::can::
// Endpoint) for all nodes, a ppoll loop that wakes on frames, on the drives' next deadlines and
// on commands. Each wake-up reads what is queued with one recvmmsg, lets every drive answer
// every frame in arrival order (pump()) and sends all the answers with one sendmmsg, so the
// TPDOs of all nodes answering one SYNC leave together, as on a real bus, however late the
// thread ran; the target log is written after the sends and flushed at most every 200 ms.
// Usable in-process from tests and by tools/tau-fake-drive:
//
//   tau::fake::DriveRunner bus("vcan0", {1, 2, 3});
//   bus.start();                                   // boot-up of every node
//   bus.inject(2, tau::fake::InjectFault{0x2310});
//   auto s = bus.snapshot(2);                      // state, statusword, position, counters
//   bus.stop();
//
// The same runner on the drives' end of an in-memory bus (tau/canopen/mem_bus.hpp), in the
// process of the master, instead of a SocketCAN interface:
//
//   auto mem = std::make_shared<tau::canopen::MemBus>("cell");
//   tau::fake::DriveRunner bus(mem, {1, 2, 3});    // interface_name() "mem:cell"
//
// Not real-time: the fake drive only has to be faithful, and it is one mutex-protected loop.
#include <linux/can.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "tau/can/socketcan.hpp"
#include "tau/canopen/mem_bus.hpp"
#include "tau/fake/drive.hpp"

namespace tau::fake {

/// One step of the bus without the socket: every drive gets each of `frames` in order and,
/// right after each one, what the drives then send at `now_ns` is appended to `out` (node
/// order, so the replies to one SYNC stay together: 0x181, 0x182, 0x183, then the next SYNC's);
/// then every drive is ticked and collected once more. Frames that do not fit into `out` stay
/// queued in their drive for the next call. Returns the number of frames written to `out`.
/// With `frame_times`, a frame stamped on CLOCK_MONOTONIC (timestamp_ns > 0, the in-memory
/// bus's) arrives at its stamp (at most now_ns), not at now_ns: a drives' thread that looks
/// for frames now and then still sees when each was sent. noexcept and allocation-free.
std::size_t pump(std::span<Drive> drives, std::span<const can::RxFrame> frames, std::int64_t now_ns,
                 std::span<can_frame> out, bool frame_times = false) noexcept;

struct RunnerOptions {
  /// Template for every drive; node_id is replaced by each node's ID.
  DriveSpec drive{};
  /// Position actual at power-on per node, in the order of the node list [counts]; empty =
  /// drive.initial_position_counts for all.
  std::vector<std::int32_t> initial_positions_counts;
  /// CSV of every received target (node,sync_count,sync_counter,rx_time_ns,controlword,
  /// target_counts,superseded); empty = no file (targets() still has them).
  std::string target_log_path;
  /// Unix datagram control socket (commands in tau/fake/control.hpp); empty = none.
  std::string control_socket_path;
  /// Errors a node has stored when it boots (DriveSpec::stored_errors), in order of
  /// occurrence, appended to drive.stored_errors; node 0 = every node.
  std::vector<StoredError> stored_errors;
  /// SCHED_FIFO priority 1..99 of the runner's thread; 0 = the default scheduling. Not had
  /// (no privilege) is not fatal: scheduling() says what the thread got.
  int fifo_priority = 0;
};

/// What a test can see of one drive, copied under the bus lock.
struct DriveSnapshot {
  std::uint8_t node = 0;
  bool online = false;
  NmtState nmt = NmtState::kBootUp;
  PowerState power = PowerState::kNotReadyToSwitchOn;
  std::uint16_t statusword = 0;
  std::int32_t position_actual_counts = 0;
  std::int32_t velocity_actual_counts_per_s = 0;
  std::int32_t following_error_counts = 0;
  std::int32_t latched_target_counts = 0;
  std::uint16_t error_code = 0;  ///< 0x603F
  std::uint64_t sync_count = 0;
  bool sto = false;  ///< safe torque off is on
  DriveCounters counters{};
};

class DriveRunner {
 public:
  /// Validates the nodes (1..127, no duplicates) and the options; throws std::invalid_argument.
  DriveRunner(std::string interface_name, std::vector<std::uint8_t> nodes,
              RunnerOptions options = {});
  /// The drives on the drives' end of an in-memory bus; interface_name() is "mem:NAME".
  DriveRunner(std::shared_ptr<canopen::MemBus> bus, std::vector<std::uint8_t> nodes,
              RunnerOptions options = {});
  ~DriveRunner();
  DriveRunner(const DriveRunner&) = delete;
  DriveRunner& operator=(const DriveRunner&) = delete;

  /// Opens the CAN socket (and the control socket and log file), powers the drives on and
  /// starts the thread. Throws std::system_error / std::runtime_error naming what failed.
  void start();
  /// Stops the thread and closes everything. Idempotent.
  void stop() noexcept;
  [[nodiscard]] bool running() const noexcept { return running_.load(); }

  /// Applies an injection to one node (0 = all). Throws std::invalid_argument for a node the
  /// bus does not simulate.
  void inject(std::uint8_t node, const Injection& injection);
  /// Runs one control command (same text as on the control socket); returns the reply
  /// ("ok ..." or "error: ...").
  std::string command(std::string_view line);

  [[nodiscard]] DriveSnapshot snapshot(std::uint8_t node) const;
  /// Every target received by `node` so far, in order.
  [[nodiscard]] std::vector<TargetRecord> targets(std::uint8_t node) const;
  /// Frames the socket could not send (TX queue full) plus frames dropped by the drives.
  [[nodiscard]] std::uint64_t tx_dropped() const;

  [[nodiscard]] const std::vector<std::uint8_t>& nodes() const noexcept { return nodes_; }
  [[nodiscard]] const std::string& interface_name() const noexcept { return interface_; }
  /// The runner thread's scheduling after start(): "default", "SCHED_FIFO 70" or what was
  /// refused and why.
  [[nodiscard]] const std::string& scheduling() const noexcept { return scheduling_; }

 private:
  struct Impl;
  void run() noexcept;
  [[nodiscard]] std::size_t index_of(std::uint8_t node) const;
  /// The drive template for `node` with its stored errors; throws std::invalid_argument.
  [[nodiscard]] DriveSpec spec_for(std::uint8_t node) const;
  std::string status_line(std::size_t i) const;
  void apply_priority() noexcept;

  std::string interface_;
  std::vector<std::uint8_t> nodes_;
  RunnerOptions options_;
  std::shared_ptr<canopen::MemBus> mem_bus_;  ///< null: the SocketCAN interface_
  std::string scheduling_ = "default";
  std::unique_ptr<Impl> impl_;
  mutable std::mutex mutex_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

}  // namespace tau::fake
