#pragma once
// The middleware thread's work: commands, setpoints and heartbeats from the cell (DDS) into the
// loop's rings; the loop's replies, events and snapshots out to DDS; diagnostics once a second.
// Not real-time; it shares only the loop's SPSC rings and the loop thread's counters.
//
// Every command gets exactly one reply: rejected here (wrong protocol version, client id 0,
// unknown kind, repeated or stale seq, busy, shutting down) or answered by the loop. No reply
// and no event is dropped: one that DDS cannot take now (a reader has not acknowledged enough)
// waits here, in order, and goes out later; meanwhile no further command of that client is
// handled (its commands wait here, then in the DDS reader, and at last its writer waits). The
// middleware also supervises the cell link: the client that moves the robot must be heard from
// within [dds] link_timeout_ms, or the loop is told to stop (kLinkLost); and it keeps the
// latched status topic (mode, fault, motion owner) current. A DUMP is its own: it asks the flight
// recorder for a recording and every file the dumper writes is published as EVENT_RECORDING.
#include <array>
#include <chrono>
#include <cstdint>
#include <deque>
#include <string>

#include "tau/dds/dds.hpp"
#include "tau/loop/controller.hpp"
#include "tau/service/flight_dump.hpp"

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
/// A loop reply's text as published: its reason, then the fault still present (a refused
/// FAULT_RESET) or the actual joints in degrees (an ENABLE refused for them).
[[nodiscard]] std::string reply_text(const loop::Reply& reply);

/// A reply that DDS could not take yet.
struct PendingReply {
  std::uint32_t client_id = 0;
  std::uint64_t seq = 0;
  bool accepted = false;
  bool busy = false;
  std::string reason;
};

/// What the middleware remembers of one cell client.
struct ClientRecord {
  std::uint32_t id = 0;
  std::uint64_t last_seq = 0;
  std::uint64_t commands = 0;
  std::uint64_t rejected = 0;
  std::uint64_t busy = 0;
  std::chrono::steady_clock::time_point last_heard{};
  std::deque<PendingReply> replies;           ///< its replies not written yet, oldest first
  std::deque<dds::ReceivedCommand> deferred;  ///< its commands held until those are out
};

/// The middleware's own counters (published in the diagnostics).
struct MiddlewareCounters {
  std::uint64_t commands = 0;
  std::uint64_t rejected = 0;
  std::uint64_t setpoints = 0;
  std::uint64_t setpoints_dropped = 0;  ///< setpoint ring full
  std::uint64_t heartbeats = 0;
  std::uint64_t events = 0;
  std::uint64_t replies_deferred = 0;   ///< replies that had to wait for their client's reader
  std::uint64_t commands_deferred = 0;  ///< commands held while their client's replies waited
  std::uint64_t events_deferred = 0;    ///< events that had to wait for a reader
  std::uint64_t events_dropped = 0;     ///< past kMaxPendingEvents (a gap in the numbers)
  std::uint64_t statuses = 0;           ///< status samples written
};

class Middleware {
 public:
  static constexpr std::size_t kMaxClients = 16;
  static_assert(kMaxClients <= loop::kSnapshotClients, "the loop's snapshot names every client");
  /// Commands in the loop's ring or being handled by it, at most: each makes at most a few
  /// events (a rejection; a STOP cancels at most the 17 moves there are), so the loop's event
  /// ring (64) cannot overflow however long this thread is kept from draining it.
  static constexpr std::uint64_t kMaxInFlight = 16;
  /// Commands taken from DDS and not yet handled (waiting for the loop's ring, or held for
  /// clients whose replies wait); past it no command is taken (the reader fills, then the
  /// cells' writers wait: flow control). A client whose replies wait is self-limiting: its own
  /// full reply reader stalls its receive thread, so its command writer soon waits too.
  static constexpr std::size_t kMaxHeld = 65536;
  /// Events waiting for a reader past which the oldest is dropped (the gap in the numbers
  /// tells; a reader that acknowledges nothing for this long is not one that keeps up).
  static constexpr std::size_t kMaxPendingEvents = 16384;

  /// Both must outlive this object. `bitrate` [bit/s] of the CAN bus, for its measured load.
  Middleware(dds::RobotEndpoint& endpoint, loop::Controller& controller,
             const dds::BridgeConfig& config, std::uint32_t bitrate) noexcept
      : endpoint_(endpoint), controller_(controller), config_(config), bitrate_(bitrate) {}

  /// One round: waits up to timeout_ms for cell input, forwards (or rejects) every command,
  /// setpoint and heartbeat that is there, supervises the link, then publishes every pending
  /// reply and event and the newest snapshot. With `accepting` false new commands are rejected
  /// ("controller is shutting down").
  void poll(int timeout_ms, bool accepting, const LoopTiming& timing);
  /// The flight recorder DUMP asks and the dumper whose files EVENT_RECORDING names; both
  /// must outlive this object. Without them a DUMP is refused (no recorder).
  void attach_recorder(FlightRecorder& recorder, FlightDumper& dumper) noexcept {
    recorder_ = &recorder;
    dumper_ = &dumper;
  }
  /// Publishes the diagnostics of one second of the loop.
  void publish_diagnostics(const LoopDiagnostics& loop);
  /// The last snapshot published (mode kDisabled before the first).
  [[nodiscard]] const loop::Snapshot& last_published() const noexcept { return published_; }
  [[nodiscard]] bool published_any() const noexcept { return published_any_; }
  [[nodiscard]] const MiddlewareCounters& counters() const noexcept { return counters_; }
  /// Replies and events waiting for DDS now.
  [[nodiscard]] std::size_t replies_waiting() const noexcept;
  [[nodiscard]] std::size_t events_waiting() const noexcept { return events_.pending.size(); }

 private:
  void take_commands(bool accepting);
  void handle_command(const dds::ReceivedCommand& in, bool accepting);
  [[nodiscard]] bool room_for_command() const noexcept;
  void send_reply(ClientRecord* client, std::uint32_t client_id, std::uint64_t seq, bool accepted,
                  bool busy, const std::string& reason);
  void flush();
  void publish_status();
  void take_setpoints();
  void take_heartbeats();
  void supervise_link();
  void drain_loop(const LoopTiming& timing);
  void reject(ClientRecord* client, std::uint32_t client_id, std::uint64_t seq, bool busy,
              const std::string& reason);
  void publish_event(tau_msg_Event event);
  void handle_dump(ClientRecord* client, const tau_msg_Command& command, bool accepting);
  void publish_recordings();
  ClientRecord* client(std::uint32_t id, bool create);

  /// The events for the event writer: numbered here, waiting until it takes them.
  struct EventOutbox {
    std::deque<tau_msg_Event> pending;  ///< numbered, waiting for the event writer
    std::uint64_t number = 0;           ///< of the last one numbered
    std::uint64_t loop_lost_seen = 0;   ///< the loop's lost-event count already reported
  };
  /// The latched status topic as last written.
  struct StatusLatch {
    tau_msg_Status last{};
    bool any = false;
    std::uint64_t last_fault_event = 0;  ///< number of the last EVENT_FAULT (the status names it
                                         ///< while the snapshot shows a fault)
  };
  /// The motion kLinkLost was sent for: this owner's, on this move.
  struct LinkLoss {
    std::uint32_t client = 0;
    std::uint64_t seq = 0;
  };

  dds::RobotEndpoint& endpoint_;
  loop::Controller& controller_;
  dds::BridgeConfig config_;
  std::array<ClientRecord, kMaxClients> clients_{};
  MiddlewareCounters counters_{};
  loop::Snapshot published_{};
  bool published_any_ = false;
  std::uint32_t bitrate_ = 0;
  std::uint64_t frames_seen_ = 0;
  std::uint64_t outstanding_ = 0;            ///< commands pushed whose loop reply is not yet out
  std::deque<PendingReply> orphan_replies_;  ///< waiting replies to client 0 (no record)
  std::deque<dds::ReceivedCommand> inbox_;   ///< taken from DDS, not handled yet, in order
  std::size_t deferred_ = 0;                 ///< commands held in all clients' records
  EventOutbox events_;
  StatusLatch status_;
  LinkLoss link_lost_;
  FlightRecorder* recorder_ = nullptr;
  FlightDumper* dumper_ = nullptr;
};

}  // namespace tau::service
