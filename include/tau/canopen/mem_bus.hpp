#pragma once
// An in-memory CAN bus between the CANopen master and in-process fake drives (`[can] interface =
// "mem:NAME"`): two preallocated lock-free single-producer/single-consumer rings of frames, one
// per direction, and one eventfd per direction so each side can sleep until the other sent.
// The master wakes the drives' thread only when it said it sleeps (drive_prepare_wait()): one
// eventfd write a cycle, not one a frame (each write that wakes a thread costs microseconds
// on a virtual machine).
// For measurement and fast tests natively, without a VM or kernel CAN; it does not exercise the
// kernel's CAN stack, socket queues, error frames or bus-off (see the README).
//
//   auto bus = std::make_shared<tau::canopen::MemBus>("cell");
//   tau::canopen::MemChannel channel(bus);        // the master's end (a Channel)
//   // the drives' end: bus->drive_fd(), drive_receive_batch(), drive_send_batch()
//
// One producer and one consumer per ring: the master's end is used by one thread at a time
// (start-up, then the loop thread, handed over by thread start), the drives' end by the fake
// drive runner's thread.
#include <linux/can.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "tau/can/socketcan.hpp"
#include "tau/canopen/channel.hpp"

namespace tau::canopen {

/// Prefix of a `[can] interface` value that selects the in-memory bus.
inline constexpr std::string_view kMemBusPrefix = "mem:";
/// True if `interface` names an in-memory bus ("mem:NAME"; NAME may still be empty).
[[nodiscard]] constexpr bool is_mem_bus(std::string_view interface) noexcept {
  return interface.starts_with(kMemBusPrefix);
}

/// Bounded lock-free ring of frames for one producer thread and one consumer thread. The
/// storage is allocated once in the constructor; push/pop are noexcept, wait-free and never
/// allocate.
class FrameRing {
 public:
  /// `capacity` frames, rounded up to a power of two (at least 2).
  explicit FrameRing(std::size_t capacity);
  /// False (and nothing stored) when the ring is full. Producer side.
  bool push(const can::RxFrame& frame) noexcept;
  /// False when the ring is empty. Consumer side.
  bool pop(can::RxFrame& out) noexcept;
  /// Frames queued now (exact only on the consumer or producer side while the other is idle).
  [[nodiscard]] std::size_t size() const noexcept;
  [[nodiscard]] std::size_t capacity() const noexcept { return mask_ + 1; }

 private:
  // head_ and tail_ on cache lines of their own (the read-only storage shares head_'s).
  alignas(64) std::atomic<std::size_t> head_{0};  ///< next slot to read (consumer)
  std::unique_ptr<can::RxFrame[]> slots_;
  std::size_t mask_;
  alignas(64) std::atomic<std::size_t> tail_{0};  ///< next slot to write (producer)
};

/// The bus: the two rings, their eventfds and the drives' end.
class MemBus {
 public:
  /// Default depth of each direction [frames]: about a socket's default send buffer.
  static constexpr std::size_t kDefaultCapacity = 512;
  /// Throws std::invalid_argument for an empty name, std::system_error if no eventfd.
  explicit MemBus(std::string name, std::size_t capacity_per_direction = kDefaultCapacity);
  ~MemBus();
  MemBus(const MemBus&) = delete;
  MemBus& operator=(const MemBus&) = delete;

  [[nodiscard]] const std::string& name() const noexcept { return name_; }

  // ---- the drives' end (one thread; not real-time) ----
  /// Readable (poll) when the master sent since the drives' thread last called
  /// drive_prepare_wait() (and not yet drive_receive_batch()).
  [[nodiscard]] int drive_fd() const noexcept { return to_drives_fd_; }
  /// Before the drives' thread sleeps on drive_fd(): from now on the master's next frame wakes
  /// it. False if frames are already queued (then take them instead of sleeping).
  [[nodiscard]] bool drive_prepare_wait() noexcept;
  /// Takes up to out.size() frames the master sent, in order, each stamped with its send time
  /// on CLOCK_MONOTONIC; returns how many.
  std::size_t drive_receive_batch(std::span<can::RxFrame> out) noexcept;
  /// Queues `frames` for the master in order, stamped with the receive time (CLOCK_REALTIME,
  /// as the kernel stamps); frames that do not fit are dropped and counted (rx_overflows()).
  /// Returns the number queued.
  std::size_t drive_send_batch(std::span<const can_frame> frames) noexcept;
  /// Frames the drives sent that did not fit into the master's ring (SO_RXQ_OVFL's analogue).
  [[nodiscard]] std::uint32_t rx_overflows() const noexcept {
    return rx_overflows_.load(std::memory_order_relaxed);
  }

  // ---- the master's end (MemChannel) ----
  /// Queues one frame for the drives, waking their thread if it sleeps; false if the ring is
  /// full.
  bool master_push(const can_frame& frame) noexcept;
  /// Takes the oldest frame the drives sent; false if none.
  bool master_pop(can::RxFrame& out) noexcept { return to_master_.pop(out); }
  /// Blocks up to timeout_ms until the drives sent something. Not for the real-time path.
  bool master_wait(int timeout_ms) noexcept;

 private:
  FrameRing to_drives_;
  FrameRing to_master_;
  std::string name_;
  int to_drives_fd_ = -1;  ///< eventfd: the master sent
  int to_master_fd_ = -1;  ///< eventfd: the drives sent
  std::atomic<std::uint32_t> rx_overflows_{0};
  /// The drives' thread sleeps (or is about to) on to_drives_fd_ and no frame has woken it.
  std::atomic<bool> drives_asleep_{false};
};

/// The master's end of a MemBus as a Channel. send()/receive() are real-time safe: noexcept,
/// non-blocking, no allocation, no lock (one ring operation and, for the send that wakes the
/// drives' thread, one eventfd write).
/// A full ring is a TX drop, counted as a full socket queue is. controller_state() stays error
/// active: nothing on this bus makes error frames.
class MemChannel final : public Channel {
 public:
  explicit MemChannel(std::shared_ptr<MemBus> bus);
  can::TxStatus send(const can_frame& frame) noexcept override;
  can::RxStatus receive(can::RxFrame& out) noexcept override;
  bool wait_readable(int timeout_ms) noexcept override { return bus_->master_wait(timeout_ms); }
  [[nodiscard]] const can::EndpointStats& stats() const noexcept override { return stats_; }
  [[nodiscard]] can::ControllerState controller_state() const noexcept override {
    return can::ControllerState::kErrorActive;
  }
  [[nodiscard]] MemBus& bus() noexcept { return *bus_; }

 private:
  std::shared_ptr<MemBus> bus_;
  can::EndpointStats stats_{};
};

}  // namespace tau::canopen
