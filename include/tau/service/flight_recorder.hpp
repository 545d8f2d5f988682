#pragma once
// The flight recorder: every cycle of the last N seconds (time, mode, TCP and joint commands,
// what each drive was sent and reported, the cycle's timing, the bus counters) in a ring the
// loop thread writes without allocating, locking or waiting. On a fault (after a short
// post-fault window) or on request the loop freezes the ring; a non-real-time thread copies
// it out oldest first and releases it (FlightDumper writes the copy to a file). While the ring
// is frozen the loop writes into a side buffer that it moves into the ring once it is released
// (kDrainPerCycle cycles per cycle), so no cycle is missing from a later recording unless the
// copy outlasts the side buffer (lost() counts those cycles).
//
// One writer (the loop thread: record(), on_fault()), one reader (the dumper: take()), and any
// thread may request() a recording. The hand-over is an acquire/release phase: the loop
// writes the ring only while it is not frozen, the dumper reads it only while it is.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "tau/canopen/drive_state.hpp"
#include "tau/loop/controller.hpp"
#include "tau/loop/cyclic.hpp"

namespace tau::service {

/// One cycle as the recorder keeps it (trivially copyable, 192 bytes).
struct FlightRecord {
  std::int64_t time_ns = 0;        ///< the cycle's deadline (CLOCK_MONOTONIC) [ns]
  std::uint64_t cycle = 0;         ///< the loop's cycle number
  std::int32_t latency_ns = 0;     ///< this cycle's wake-up latency [ns]
  std::int32_t compute_ns = 0;     ///< the cycle before's compute time (wake-up to wait) [ns]
  std::uint32_t fault_code = 0;    ///< the latched fault (0 = none)
  std::uint8_t mode = 0;           ///< loop::Mode
  std::int8_t stop_category = -1;  ///< the stop under way or last made (-1: none)
  std::uint8_t bus_state = 0;      ///< can::ControllerState (0 active .. 3 bus-off)
  std::uint8_t bus_fault = 0;      ///< the master's bus fault is latched
  std::array<double, 3> tcp_command_m{};        ///< NaN when a joint-space motion runs [m]
  std::array<double, 3> joint_command_rad{};    ///< the loop's setpoints [rad]
  std::array<double, 3> joint_actual_rad{};     ///< the drives' positions [rad]
  std::array<std::int32_t, 3> target_counts{};  ///< what each drive was sent (0x607A) [counts]
  std::array<std::int32_t, 3> actual_counts{};  ///< what each drive reported (0x6064) [counts]
  std::array<std::uint16_t, 3> controlword{};   ///< sent to each drive
  std::array<std::uint16_t, 3> statusword{};    ///< reported by each drive
  std::array<std::uint32_t, 3> drive_faults{};  ///< canopen::FaultBit set, latched, per drive
  std::uint32_t error_frames = 0;               ///< since start (the low 32 bits)
  std::uint32_t tx_dropped = 0;                 ///< since start
  std::uint32_t tx_failures = 0;                ///< since start
  std::uint32_t rx_kernel_drops = 0;            ///< since start
};

/// The record of one cycle: the loop thread calls it after Controller::step(). Real-time.
[[nodiscard]] FlightRecord make_flight_record(std::int64_t deadline_ns,
                                              const loop::CycleStats& timing,
                                              const loop::Controller& controller,
                                              const canopen::DriveStates& drives) noexcept;

/// Why a recording was made.
struct FlightTrigger {
  enum class Kind : std::uint8_t { kFault, kRequest };
  Kind kind = Kind::kFault;
  std::uint32_t fault_code = 0;  ///< kFault: the fault
  std::uint32_t client_id = 0;   ///< kRequest: who asked, and the command's seq
  std::uint64_t seq = 0;
  std::int64_t trigger_ns = 0;  ///< the cycle of the fault or of the request
  std::uint64_t trigger_cycle = 0;
  std::uint64_t lost = 0;  ///< cycles lost so far (side buffer full while frozen)
};

class FlightRecorder {
 public:
  /// `capacity` cycles of history (≥ 2), the ring frozen `after_fault` cycles after a fault,
  /// and room for `side_capacity` cycles while it is frozen. Allocates and touches all of it
  /// here (before the loop locks its memory and runs).
  FlightRecorder(std::size_t capacity, std::size_t after_fault, std::size_t side_capacity = 2048);

  // The loop thread (real-time: noexcept, no allocation, no lock, no wait).
  /// Keeps one cycle; then freezes the ring if a fault's window is over or a request waits.
  void record(const FlightRecord& r) noexcept;
  /// A fault was latched in this cycle: a recording follows after the post-fault window
  /// (a second fault before it is recorded with the first).
  void on_fault(std::uint32_t code) noexcept;

  /// The loop has ended (the loop thread, after its last record()): a fault whose post-fault
  /// window is still open is frozen now, so the service's end does not lose its recording.
  void finish() noexcept;

  // Any thread.
  /// Asks for a recording now; false when one is already asked for or being made (busy).
  [[nodiscard]] bool request(std::uint32_t client_id, std::uint64_t seq) noexcept;

  // The dumper thread.
  /// When the ring is frozen: copies it into `out` oldest first with why it was frozen,
  /// releases it (the loop resumes writing it) and returns true; else false.
  bool take(std::vector<FlightRecord>& out, FlightTrigger& why);
  /// The recording of a request is written (or failed): a new request may come.
  void request_done() noexcept;

  [[nodiscard]] std::size_t capacity() const noexcept { return ring_.size(); }
  [[nodiscard]] std::uint64_t lost() const noexcept {
    return lost_.load(std::memory_order_relaxed);
  }

 private:
  enum Phase : std::uint8_t { kRecording, kFrozen, kReleased };
  enum RequestState : std::uint8_t { kIdle, kAsked, kTaken };
  /// Side-buffer cycles moved into the ring per cycle once it is released.
  static constexpr std::size_t kDrainPerCycle = 32;
  void append(const FlightRecord& r) noexcept;
  void keep_aside(const FlightRecord& r) noexcept;
  void freeze(const FlightTrigger& why) noexcept;

  std::vector<FlightRecord> ring_;  ///< written by the loop only while not frozen
  std::vector<FlightRecord> side_;  ///< the loop's own while the ring is frozen
  std::size_t after_fault_;
  std::uint64_t written_ = 0;          ///< records ever appended to the ring (loop)
  std::size_t side_head_ = 0;          ///< oldest in side_ (loop)
  std::size_t side_count_ = 0;         ///< (loop)
  std::int64_t fault_countdown_ = -1;  ///< cycles left in the post-fault window; -1: none (loop)
  FlightTrigger pending_fault_{};      ///< (loop)
  FlightTrigger frozen_why_{};         ///< written by the loop before kFrozen, read after
  std::uint64_t frozen_written_ = 0;   ///< written_ at the freeze (as frozen_why_)
  std::uint32_t request_client_ = 0;   ///< written by request() before kAsked, read after
  std::uint64_t request_seq_ = 0;
  std::atomic<std::uint8_t> phase_{kRecording};
  std::atomic<std::uint8_t> request_{kIdle};
  std::atomic<std::uint64_t> lost_{0};
  FlightRecord last_{};  ///< the newest record (loop)
};

}  // namespace tau::service
