#pragma once
// What crosses the loop's mailboxes: commands and streamed setpoints in (from the middleware
// thread), replies, events and snapshots out. All trivially copyable, through SPSC rings.
#include <array>
#include <cstddef>
#include <cstdint>

#include "tau/loop/mailbox.hpp"
#include "tau/loop/stops.hpp"

namespace tau::loop {

/// Operating mode, as published to the cell controller (same values as the IDL's MODE_*).
enum class Mode : std::uint8_t {
  kDisabled, kEnabling, kHolding, kMoving, kStopping, kFault, kJogging, kStreaming
};
[[nodiscard]] const char* to_string(Mode mode) noexcept;

enum class CommandKind : std::uint8_t {
  kEnable,
  kDisable,
  kMoveTo,       ///< straight TCP line; queued behind a running move of the same client
  kStop,         ///< controlled stop with the configured stop limits, queue cleared
  kFaultReset,   ///< answered when the outcome is known
  kMoveJoints,   ///< straight line in joint space
  kJog,          ///< TCP velocity `target` for `timeout_s`
  kStreamStart,  ///< setpoints follow through the setpoint ring
  kStreamStop,   ///< the stream ends at its last point
  kSetOverride,  ///< speed override `fraction` (0..1)
  kCancel,       ///< cancel move `ref_seq` (running: stop, then the queue goes on)
  kLinkLost,     ///< internal (the middleware): client `client_id` went quiet: stop
  kShutdown,     ///< internal (SIGTERM/SIGINT): stop ([stops] shutdown), then power off
};

/// A command from the cell controller (trivially copyable, through an SPSC ring). Commands of
/// client 0 are the controller's own (e.g. the DISABLE on SIGTERM): their replies are not sent.
struct Command {
  std::uint32_t client_id = 0;
  std::uint64_t seq = 0;
  CommandKind kind = CommandKind::kStop;
  std::array<double, 3> target{};  ///< kMoveTo [m]; kMoveJoints [rad]; kJog [m/s]
  double max_speed = 0.0;          ///< kMoveTo [m/s], kMoveJoints [rad/s]; 0 = configured default
  double max_accel = 0.0;          ///< kMoveTo [m/s²], kMoveJoints [rad/s²]; 0 = default
  double timeout_s = 0.0;          ///< kJog
  double fraction = 0.0;           ///< kSetOverride
  std::uint64_t ref_seq = 0;       ///< kCancel
};

/// A streamed TCP setpoint (the middleware forwards those of the streaming client).
struct Setpoint {
  std::uint32_t client_id = 0;
  double t_s = 0.0;                  ///< the cell's time of the point [s]
  std::array<double, 3> target_m{};  ///< [m, world]
};

/// The loop's answer to one command; `reason` is static text (empty when accepted).
struct Reply {
  std::uint32_t client_id = 0;
  std::uint64_t seq = 0;
  bool accepted = false;
  const char* reason = "";
  /// A refused FAULT_RESET: the cause still present, as DriveFeedback names it (code 0: none).
  std::uint32_t fault_code = 0;
  const char* fault_text = "";  ///< static text
  /// A refused ENABLE whose actual joints fail check_actual_pose(): those joints [rad], for the
  /// middleware to print after `reason`.
  bool has_joints = false;
  std::array<double, 3> joint_actual_rad{};
};

enum class EventKind : std::uint8_t {
  kMode,
  kFault,
  kFaultCleared,
  kRejected,
  kMoveDone,
  kMoveCancelled,
  kLinkLost,
  kStreamEnded,
  kStop,  ///< a stop the controller made on its own (overrun burst, shutdown): `text` says why
};

/// Something the cell should hear about once (published on the event topic).
struct Event {
  EventKind kind = EventKind::kMode;
  Mode mode = Mode::kDisabled;  ///< the mode after the event
  std::int64_t stamp_ns = 0;
  std::uint32_t client_id = 0;
  std::uint64_t seq = 0;
  std::uint32_t code = 0;
  const char* text = "";  ///< static text
  /// The category of the stop under way or last made (0, 1, 2; kNoStop = -1: none).
  std::int16_t stop_category = kNoStop;
};

/// The last command the loop has taken from one client (Snapshot::taken).
struct ClientSeq {
  std::uint32_t client_id = 0;  ///< 0: an empty slot
  std::uint64_t seq = 0;
};
/// Clients a snapshot names the last command of: as many as the middleware serves.
inline constexpr std::size_t kSnapshotClients = 16;

/// A snapshot of the loop for the cell controller.
struct Snapshot {
  std::uint64_t cycle = 0;
  std::int64_t stamp_ns = 0;
  Mode mode = Mode::kDisabled;
  std::array<double, 3> tcp_command_m{};
  std::array<double, 3> tcp_actual_m{};
  std::array<double, 3> joint_command_rad{};
  std::array<double, 3> joint_actual_rad{};
  std::array<std::uint16_t, 3> statusword{};
  std::uint32_t fault_code = 0;
  const char* fault_text = "";
  std::uint64_t last_command_seq = 0;
  std::uint32_t motion_owner = 0;     ///< client whose command moves the robot (0 = none)
  std::uint64_t active_seq = 0;       ///< the running move's seq (0 = none)
  std::uint16_t queue_length = 0;     ///< moves waiting behind it
  double speed_override = 1.0;
  std::uint64_t replies_dropped = 0;  ///< replies lost because the reply ring was full
  /// The stop under way or the one that left the robot where it is (kNoStop = -1: none since
  /// the last motion, enable or fault reset).
  std::int16_t stop_category = kNoStop;
  /// Per client, the last command the loop had taken by this cycle (accepted or not), the
  /// most recent client first, empty slots (client 0) last: a cell tells from it that a sample
  /// comes after its own command, whatever other clients send.
  std::array<ClientSeq, kSnapshotClients> taken{};
};

/// The seq of the last command of `client` the loop had taken by `s.cycle` (0: none, or the
/// client is not among the kSnapshotClients most recent).
[[nodiscard]] inline std::uint64_t taken_seq(const Snapshot& s, std::uint32_t client) noexcept {
  for (const ClientSeq& c : s.taken) {
    if (c.client_id == client && client != 0) return c.seq;
  }
  return 0;
}

using CommandRing = SpscRing<Command, 64>;
// Streamed points wait here between the middleware and the loop: room for a stall's worth (1024
// points: 4 s at 250 points/s), so the stream ring ([motion] stream_buffer_points) decides.
using SetpointRing = SpscRing<Setpoint, 1024>;
using ReplyRing = SpscRing<Reply, 128>;
using EventRing = SpscRing<Event, 64>;
using SnapshotRing = SpscRing<Snapshot, 16>;

/// The loop's five mailboxes (one producer and one consumer each).
struct Mailboxes {
  CommandRing commands;
  SetpointRing setpoints;
  ReplyRing replies;  ///< its rejected() count is published as Snapshot::replies_dropped
  EventRing events;
  SnapshotRing snapshots;
};

}  // namespace tau::loop
