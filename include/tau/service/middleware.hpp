#pragma once
// The middleware thread's work: commands from the cell (DDS) into the loop's command ring, the
// loop's replies and state snapshots out to DDS. Not real-time; it shares only the loop's SPSC
// rings and the loop thread's counters. Every command gets exactly one reply: rejected here
// (unknown kind, queue full, shutting down) or answered by the loop.
#include <cstdint>

#include "tau/dds/dds.hpp"
#include "tau/loop/controller.hpp"

namespace tau::service {

/// The loop thread's timing counters, published with every state sample.
struct LoopTiming {
  std::uint64_t overruns = 0;
  std::int64_t max_latency_ns = 0;
};

/// IDL command -> loop command; `known` is false for a kind the loop does not have.
[[nodiscard]] loop::Command to_loop(const tau_msg_Command& command, bool& known) noexcept;
/// Loop snapshot -> IDL state (robot_id is filled in by the endpoint).
[[nodiscard]] tau_msg_RobotState to_dds(const loop::Snapshot& snapshot,
                                        const LoopTiming& timing) noexcept;

class Middleware {
 public:
  /// Both must outlive this object.
  Middleware(dds::RobotEndpoint& endpoint, loop::Controller& controller) noexcept
      : endpoint_(endpoint), controller_(controller) {}

  /// One round: waits up to timeout_ms for a command and forwards it (or rejects it), then
  /// publishes every pending reply and the newest snapshot. With `accepting` false new commands
  /// are rejected ("controller is shutting down").
  void poll(int timeout_ms, bool accepting, const LoopTiming& timing);

 private:
  dds::RobotEndpoint& endpoint_;
  loop::Controller& controller_;
};

}  // namespace tau::service
