#pragma once
// The middleware thread's work: commands, setpoints and heartbeats from the cell (DDS) into the
// loop's rings; the loop's replies, events and snapshots out to DDS; diagnostics once a second.
// Not real-time; it shares only the loop's SPSC rings and the loop thread's counters.
//
// Every command gets exactly one reply: rejected here (wrong protocol version, client id 0,
// unknown kind, repeated or stale seq, busy, shutting down) or answered by the loop. The
// middleware also supervises the cell link: the client that moves the robot must be heard from
// within [dds] link_timeout_ms, or the loop is told to stop (kLinkLost).
#include <array>
#include <chrono>
#include <cstdint>
#include <string>

#include "tau/dds/dds.hpp"
#include "tau/loop/controller.hpp"

namespace tau::service {

struct LoopDiagnostics;

/// The loop thread's timing counters, published with every state sample.
struct LoopTiming {
  std::uint64_t overruns = 0;
  std::int64_t max_latency_ns = 0;
};

/// IDL command -> loop command; `known` is false for a kind the loop does not have.
[[nodiscard]] loop::Command to_loop(const tau_msg_Command& command, bool& known) noexcept;
/// Loop snapshot -> IDL state (robot_id and protocol version are filled in by the endpoint).
[[nodiscard]] tau_msg_RobotState to_dds(const loop::Snapshot& snapshot, const LoopTiming& timing);
/// The fault text as published: drive faults name their node ("node 3: drive in CiA 402
/// Fault"), from the code's top byte.
[[nodiscard]] std::string describe_fault(std::uint32_t code, const char* text);

/// What the middleware remembers of one cell client.
struct ClientRecord {
  std::uint32_t id = 0;
  std::uint64_t last_seq = 0;
  std::uint64_t commands = 0;
  std::uint64_t rejected = 0;
  std::uint64_t busy = 0;
  std::chrono::steady_clock::time_point last_heard{};
};

/// The middleware's own counters (published in the diagnostics).
struct MiddlewareCounters {
  std::uint64_t commands = 0;
  std::uint64_t rejected = 0;
  std::uint64_t setpoints = 0;
  std::uint64_t setpoints_dropped = 0;  ///< setpoint ring full
  std::uint64_t heartbeats = 0;
  std::uint64_t events = 0;
  std::uint64_t replies_lost = 0;       ///< a client's reader did not acknowledge in time
};

class Middleware {
 public:
  static constexpr std::size_t kMaxClients = 16;

  /// Both must outlive this object. `bitrate` [bit/s] of the CAN bus, for its measured load.
  Middleware(dds::RobotEndpoint& endpoint, loop::Controller& controller,
             const dds::BridgeConfig& config, std::uint32_t bitrate) noexcept
      : endpoint_(endpoint), controller_(controller), config_(config), bitrate_(bitrate) {}

  /// One round: waits up to timeout_ms for cell input, forwards (or rejects) every command,
  /// setpoint and heartbeat that is there, supervises the link, then publishes every pending
  /// reply and event and the newest snapshot. With `accepting` false new commands are rejected
  /// ("controller is shutting down").
  void poll(int timeout_ms, bool accepting, const LoopTiming& timing);
  /// Publishes the diagnostics of one second of the loop.
  void publish_diagnostics(const LoopDiagnostics& loop);
  /// The last snapshot published (mode kDisabled before the first).
  [[nodiscard]] const loop::Snapshot& last_published() const noexcept { return published_; }
  [[nodiscard]] bool published_any() const noexcept { return published_any_; }
  [[nodiscard]] const MiddlewareCounters& counters() const noexcept { return counters_; }

 private:
  void take_commands(bool accepting);
  void take_setpoints();
  void take_heartbeats();
  void supervise_link();
  void drain_loop(const LoopTiming& timing);
  void reject(ClientRecord* client, std::uint32_t client_id, std::uint64_t seq, bool busy,
              const std::string& reason);
  void publish_event(tau_msg_Event event);
  ClientRecord* client(std::uint32_t id, bool create);

  dds::RobotEndpoint& endpoint_;
  loop::Controller& controller_;
  dds::BridgeConfig config_;
  std::array<ClientRecord, kMaxClients> clients_{};
  MiddlewareCounters counters_{};
  loop::Snapshot published_{};
  std::uint32_t bitrate_ = 0;
  std::uint64_t frames_seen_ = 0;
  std::uint64_t event_number_ = 0;
  std::uint64_t outstanding_ = 0;       ///< commands pushed whose loop reply is not yet out
  std::uint64_t loop_events_lost_seen_ = 0;
  std::uint32_t link_lost_client_ = 0;  ///< kLinkLost sent for this owner's motion ...
  std::uint64_t link_lost_seq_ = 0;     ///< ... and this move
  bool published_any_ = false;
};

}  // namespace tau::service
