#pragma once
// The control loop's logic, one call per cycle: commands in, mode machine, straight-line motion,
// compensated inverse kinematics, joint setpoints out, state snapshots out. It owns two small
// interfaces (the drive bus and the mailboxes) and names no CAN or DDS type; the service wires
// the CANopen master and the DDS bridge to them.
//
// Real-time: step() is noexcept, never allocates, locks or blocks. Construction validates the
// configuration and may throw.
#include <array>
#include <cstdint>

#include "tau/comp/compensation.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/loop/mailbox.hpp"
#include "tau/motion/linear_move.hpp"
#include "tau/motion/stream_interpolator.hpp"
#include "tau/motion/time_scale.hpp"
#include "tau/motion/velocity_ramp.hpp"

namespace tau::loop {

using kin::Vec3;

/// Operating mode, as published to the cell controller (same values as the IDL's MODE_*).
enum class Mode : std::uint8_t {
  kDisabled, kEnabling, kHolding, kMoving, kStopping, kFault, kJogging, kStreaming
};
[[nodiscard]] const char* to_string(Mode mode) noexcept;

// ---- the drive bus the loop talks to ----------------------------------------------------------

/// What the loop asks of the three drives this cycle.
struct DriveRequest {
  std::array<double, 3> theta_rad{};  ///< joint setpoints [rad] (arm angle, not drive counts)
  bool enable = false;                ///< reach / stay in Operation enabled
  bool quick_stop = false;            ///< quick stop now
  bool fault_reset = false;           ///< request a fault reset (the driver makes the edge)
};

/// What the drives reported in this cycle.
struct DriveFeedback {
  std::array<double, 3> theta_rad{};        ///< actual joint positions [rad]
  std::array<std::uint16_t, 3> statusword{};  ///< CiA 402 statusword per drive
  bool valid = false;         ///< all three drives reported fresh data this cycle
  bool enabled = false;       ///< all three in Operation enabled and following the target
  bool fault = false;         ///< any drive or the bus in fault (latched by the driver)
  /// The drives' own part of a fault reset still runs (a drive configured again after it
  /// rebooted, left Operational or lost its heartbeat; a silent drive given its SYNCs to answer
  /// again): the reset's outcome is not known until it is done. The bus bounds it.
  bool recovering = false;
  std::uint32_t fault_code = 0;     ///< first fault (e.g. EMCY code, or a bus fault code)
  const char* fault_text = "";      ///< static text for fault_code
};

/// Implemented by the service over the CANopen master (and by in-process fakes in tests).
class DriveBus {
 public:
  virtual ~DriveBus() = default;
  /// Reads what arrived since the last cycle; `now_ns` is the loop's cycle time
  /// (CLOCK_MONOTONIC [ns]), the bus reads no clock of its own. Real-time: noexcept, non-blocking.
  virtual void read_feedback(std::int64_t now_ns, DriveFeedback& out) noexcept = 0;
  /// Sends this cycle's request (SYNC, setpoints) at the loop's cycle time `now_ns`
  /// (CLOCK_MONOTONIC [ns]). Real-time: noexcept, non-blocking.
  virtual void write_request(std::int64_t now_ns, const DriveRequest& request) noexcept = 0;
};

// ---- mailboxes --------------------------------------------------------------------------------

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
};

enum class EventKind : std::uint8_t {
  kMode, kFault, kFaultCleared, kRejected, kMoveDone, kMoveCancelled, kLinkLost, kStreamEnded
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
};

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
};

using CommandRing = SpscRing<Command, 64>;
// Streamed points wait here between the middleware and the loop: room for a stall's worth (1024
// points: 4 s at 250 points/s), so the stream ring ([motion] stream_buffer_points) decides.
using SetpointRing = SpscRing<Setpoint, 1024>;
using ReplyRing = SpscRing<Reply, 128>;
using EventRing = SpscRing<Event, 64>;
using SnapshotRing = SpscRing<Snapshot, 16>;

// ---- the controller ---------------------------------------------------------------------------

/// Fault codes the loop itself raises (drive faults pass through with their own codes).
enum LoopFault : std::uint32_t {
  kFaultEnableTimeout = 0xF0000001,
  kFaultFollowingError = 0xF0000002,
  kFaultFeedbackLost = 0xF0000003,
  kFaultIkFailed = 0xF0000004,
  kFaultJointStep = 0xF0000005,
  kFaultDriveDisabled = 0xF0000006,
};

struct ControllerConfig {
  double period_s = 0.001;                ///< cycle period [s] (250 Hz .. 1 kHz: 0.004 .. 0.001)
  /// Speed and acceleration when a MOVE_TO gives 0; its jerk is the limit of every move.
  motion::PathLimits default_limits{0.25, 1.0, 20.0};
  /// A MOVE_TO asking for more speed or acceleration is rejected (the jerk is not used).
  motion::PathLimits max_limits{1.0, 5.0};
  /// ... and so is one asking for less (a crawl that never ends is not a move).
  double min_speed_m_s = 0.001;
  double min_accel_m_s2 = 0.01;
  /// A move (TCP or joint) whose planned duration is longer is rejected [s].
  double max_move_duration_s = 120.0;
  /// Every stop (STOP, DISABLE, cancel, link loss, end of a jog or stream) decelerates with
  /// these, whatever the move asked for [m/s², m/s³].
  double stop_decel_m_s2 = 2.0;
  double stop_jerk_m_s3 = 40.0;
  /// Joint-space moves: defaults when MOVE_JOINTS gives 0, and the maxima [rad/s, rad/s²].
  double joint_speed_rad_s = 1.0;
  double joint_accel_rad_s2 = 4.0;
  double joint_max_accel_rad_s2 = 20.0;
  double max_joint_speed_rad_s = 4.0;     ///< a setpoint step faster than this → FAULT
  /// Jog: the largest TCP speed and acceleration, and the longest timeout a JOG may ask for.
  double jog_max_speed_m_s = 0.25;
  double jog_accel_m_s2 = 1.0;
  double jog_max_timeout_s = 1.0;
  /// Streaming: fixed delay between a point's arrival and its playback (a late point within it
  /// is still played), and the limits each streamed point is checked against.
  double stream_delay_s = 0.02;
  double stream_max_accel_m_s2 = 20.0;
  double stream_start_tolerance_m = 1e-4;   ///< the first point's distance from the TCP [m]
  /// The highest rate a cell streams at [points/s]: the ring is sized for it.
  double stream_max_rate_hz = 250.0;
  /// Points the stream's ring holds; 0 = stream_buffer_needed() (the delay's worth at the
  /// highest rate with kStreamBufferMargin). A value below that is refused.
  int stream_buffer_points = 0;
  /// When a cycle comes late, paths, jogs, stops and streams advance by the cycle's measured
  /// time, but at most by (1 + this) periods in one cycle: one missed cycle is made up, a
  /// longer stall delays the motion by the rest instead of jumping (README "Time base").
  double max_catch_up_periods = 1.0;
  double override_rate_per_s = 2.0;         ///< how fast the speed override changes [1/s]
  double fault_reset_timeout_s = 1.0;       ///< a FAULT_RESET that has not cleared by then fails
  double enable_timeout_s = 3.0;            ///< ENABLING → FAULT after this long
  double following_window_rad = 0.02;       ///< |command − actual| per joint → FAULT beyond this
  int feedback_loss_cycles = 5;             ///< consecutive cycles without valid feedback → FAULT
  int snapshot_every = 10;                  ///< push a snapshot every N cycles
  int path_check_points = 64;               ///< samples of a move's path checked for reachability
};

/// The stream ring's margin over the delay's worth of points at the highest rate: half as many
/// again, for a cell (or a guest) late by half the delay.
inline constexpr double kStreamBufferMargin = 1.5;
/// Points the stream ring needs: ceil(margin × delay × highest rate) + 2 (the pair around the
/// playback time).
[[nodiscard]] int stream_buffer_needed(const ControllerConfig& config) noexcept;
/// The ring's size in effect: stream_buffer_points, or stream_buffer_needed() when that is 0.
[[nodiscard]] int stream_buffer_points(const ControllerConfig& config) noexcept;

/// Throws std::invalid_argument naming what is out of range (the constructor calls it).
void validate(const ControllerConfig& config);

class Controller {
 public:
  /// `table` may be null (no compensation: nominal IK of the design). Both must outlive the
  /// controller. Throws std::invalid_argument for a bad configuration or a table that does not
  /// belong to the geometry.
  Controller(const kin::Geometry& geometry, const comp::Table* table,
             const ControllerConfig& config);

  /// One cycle at time now_ns: read feedback, take commands, compute, write the request.
  void step(std::int64_t now_ns, DriveBus& bus) noexcept;

  /// Mailboxes: commands and setpoints in (producer: the middleware thread), replies, events
  /// and snapshots out. Commands are taken only while the reply ring has room for their
  /// replies, so no reply is ever lost inside the loop.
  CommandRing& commands() noexcept { return commands_; }
  SetpointRing& setpoints() noexcept { return setpoints_; }
  ReplyRing& replies() noexcept { return replies_; }
  EventRing& events() noexcept { return events_; }
  SnapshotRing& snapshots() noexcept { return snapshots_; }

  [[nodiscard]] Mode mode() const noexcept { return mode_; }
  [[nodiscard]] const Snapshot& last_snapshot() const noexcept { return snapshot_; }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return cycle_; }

  static constexpr std::size_t kQueueCapacity = 16;

 private:
  /// A move the loop runs or has queued: a straight line in TCP or in joint space.
  struct Move {
    std::uint32_t client_id = 0;
    std::uint64_t seq = 0;
    bool joint_space = false;
    Vec3 goal = Vec3::Zero();  ///< [m] or [rad]
    motion::PathLimits limits{};
  };
  /// What produces the setpoints while the robot moves.
  enum class Motion : std::uint8_t { kNone, kPath, kJog, kStream, kBrake };

  void handle(const Command& cmd) noexcept;
  void handle_move(const Command& cmd) noexcept;
  void handle_jog(const Command& cmd) noexcept;
  void handle_stream_start(const Command& cmd) noexcept;
  void handle_stop(const Command& cmd) noexcept;
  void handle_cancel(const Command& cmd) noexcept;
  const char* check_path(const Move& move, const Vec3& from) const noexcept;
  const char* check_limits(const Command& cmd, Move& move) const noexcept;
  bool joints_for(const Vec3& tcp, Vec3& theta) const noexcept;
  Vec3 tcp_of(const Vec3& theta) const noexcept;
  void start_move(const Move& move) noexcept;
  /// Controlled stop of whatever moves the robot, with the configured stop limits; the queue
  /// is dropped unless `keep_queue` (a cancelled running move).
  void stop_motion(bool keep_queue = false) noexcept;
  void finish_path(bool reached) noexcept;
  void step_path(double dt) noexcept;
  void step_ramp(double dt) noexcept;
  void step_stream() noexcept;
  void take_setpoints() noexcept;
  void brake(const Vec3& velocity) noexcept;
  bool apply_tcp(const Vec3& tcp) noexcept;
  bool apply_theta(const Vec3& theta, const Vec3& tcp) noexcept;
  void set_mode(Mode mode) noexcept;
  void enter_fault(std::uint32_t code, const char* text) noexcept;
  void enter_holding() noexcept;
  void step_fault_reset(const DriveFeedback& fb) noexcept;
  void reply(const Command& cmd, bool accepted, const char* reason, std::uint32_t fault_code = 0,
             const char* fault_text = "") noexcept;
  void event(EventKind kind, std::uint32_t client, std::uint64_t seq, std::uint32_t code,
             const char* text) noexcept;
  [[nodiscard]] Vec3 goal_tcp_of(const Move& move) const noexcept;
  /// Time since the previous cycle [s], at least one period.
  [[nodiscard]] double cycle_dt_s() const noexcept;
  void advance_motion_clock() noexcept;
  void drop_queue(std::uint32_t code, const char* why) noexcept;

  // The cache-line aligned rings first, then by alignment: no padding to speak of.
  CommandRing commands_;
  SetpointRing setpoints_;
  ReplyRing replies_;  ///< its rejected() count is published as Snapshot::replies_dropped
  EventRing events_;
  SnapshotRing snapshots_;

  const kin::Geometry& geometry_;
  const comp::Table* table_;
  ControllerConfig config_;
  motion::LinearMove path_;            ///< the running move (TCP or joint space)
  motion::VelocityRamp ramp_;          ///< jog, and the brake of a jog or stream
  motion::StreamInterpolator stream_;  ///< streamed setpoints
  motion::TimeScale override_;
  std::array<Move, kQueueCapacity> queue_{};
  Move active_{};
  Vec3 theta_cmd_ = Vec3::Zero();
  Vec3 tcp_cmd_ = Vec3::Zero();
  Vec3 tcp_prev_ = Vec3::Zero();       ///< the TCP setpoint of the previous cycle
  Vec3 stream_last_p_ = Vec3::Zero();  ///< the last accepted streamed point and its velocity
  Vec3 stream_last_v_ = Vec3::Zero();
  Vec3 jog_velocity_ = Vec3::Zero();   ///< what the last JOG asked for [m/s]
  DriveRequest request_{};
  Snapshot snapshot_{};
  std::uint64_t cycle_ = 0;
  std::int64_t now_ns_ = 0;
  std::int64_t previous_now_ns_ = 0;   ///< the cycle before (velocity estimates of a stream)
  /// The motion's time base: advanced each cycle by motion_dt_s_ (the measured cycle time, at
  /// most 1 + max_catch_up_periods periods); streams play in it.
  std::int64_t motion_clock_ns_ = 0;
  double motion_dt_s_ = 0.0;           ///< this cycle's advance of the motion [s]
  std::int64_t mode_since_ns_ = 0;
  std::int64_t jog_until_ns_ = 0;
  std::int64_t reset_until_ns_ = 0;
  std::uint64_t last_seq_ = 0;
  std::uint64_t reset_seq_ = 0;
  double path_time_s_ = 0.0;
  double stream_last_t_ = 0.0;
  double override_target_ = 1.0;       ///< the cell's speed override (a stop freezes the factor)
  const char* fault_text_ = "";
  std::size_t queue_head_ = 0;
  std::size_t queue_size_ = 0;
  int invalid_feedback_cycles_ = 0;
  std::uint32_t fault_code_ = 0;
  std::uint32_t owner_ = 0;        ///< client whose command moves the robot
  std::uint32_t reset_client_ = 0;
  int stream_points_ = 0;          ///< accepted points of the running stream
  Mode mode_ = Mode::kDisabled;
  Motion motion_ = Motion::kNone;
  bool disable_after_stop_ = false;
  bool reset_pending_ = false;     ///< a FAULT_RESET waits for its outcome
  bool reset_edge_ = false;        ///< ask the bus for a reset this cycle (one edge per command)
  bool have_command_ = false;
  bool stream_ending_ = false;
  bool cancel_continues_ = false;  ///< the running move was cancelled: the queue goes on
};

}  // namespace tau::loop
