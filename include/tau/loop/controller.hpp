#pragma once
// The control loop's logic, one call per cycle: commands in, mode machine, motion, compensated
// inverse kinematics, joint setpoints out, state snapshots out. step() is the orchestrator: it
// supervises the feedback, hands each command to its part and runs the mode machine; the parts
// are small types of their own (loop/): the move queue, the path, jog and brake, the stream,
// the speed override, the fault reset, the command checks (pure functions) and the clock. It
// owns two small interfaces (the drive bus and the mailboxes) and names no CAN or DDS type; the
// service wires the CANopen master and the DDS bridge to them.
//
// Real-time: step() is noexcept, never allocates, locks or blocks. Construction validates the
// configuration and may throw.
#include <cstdint>

#include "tau/comp/compensation.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/loop/arm.hpp"
#include "tau/loop/config.hpp"
#include "tau/loop/cycle_clock.hpp"
#include "tau/loop/drive_bus.hpp"
#include "tau/loop/fault_reset.hpp"
#include "tau/loop/faults.hpp"
#include "tau/loop/messages.hpp"
#include "tau/loop/move_queue.hpp"
#include "tau/loop/path_follower.hpp"
#include "tau/loop/speed_override.hpp"
#include "tau/loop/stream_follower.hpp"
#include "tau/loop/velocity_follower.hpp"

namespace tau::loop {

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
  CommandRing& commands() noexcept { return io_.commands; }
  SetpointRing& setpoints() noexcept { return io_.setpoints; }
  ReplyRing& replies() noexcept { return io_.replies; }
  EventRing& events() noexcept { return io_.events; }
  SnapshotRing& snapshots() noexcept { return io_.snapshots; }

  [[nodiscard]] Mode mode() const noexcept { return mode_; }
  [[nodiscard]] const Snapshot& last_snapshot() const noexcept { return snapshot_; }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return clock_.cycle(); }
  /// This cycle's joint setpoints [rad] (what step() sent last).
  [[nodiscard]] const Vec3& joint_setpoint() const noexcept { return pose_.theta; }
  /// This cycle's TCP setpoint [m] when a TCP motion set it, else null (joint space, at rest).
  [[nodiscard]] const Vec3* tcp_setpoint() const noexcept {
    return pose_.tcp_known ? &pose_.tcp : nullptr;
  }
  /// The latched fault (0 = none) and the stop category as the snapshot names them.
  [[nodiscard]] std::uint32_t fault_code() const noexcept { return fault_.code; }
  [[nodiscard]] std::int16_t stop_category() const noexcept { return motion_.after_stop.category; }

  static constexpr std::size_t kQueueCapacity = MoveQueue::kCapacity;

 private:
  /// What produces the setpoints while the robot moves.
  enum class Source : std::uint8_t { kNone, kPath, kJog, kStream, kBrake };
  /// The setpoint the loop sends, and the TCP setpoint of the cycle before (a stream's velocity).
  struct Pose {
    Vec3 theta = Vec3::Zero();
    Vec3 tcp = Vec3::Zero();
    Vec3 tcp_prev = Vec3::Zero();
    bool tcp_known = false;  ///< tcp set by a motion (else the snapshot shows FK of theta)
  };
  /// What follows the stop under way, and its category (stops.hpp).
  struct AfterStop {
    bool disable = false;        ///< a category 1 stop while moving: disabled at rest
    bool queue_goes_on = false;  ///< the running move was cancelled: the queue goes on
    /// The stop under way or the one that left the robot where it is (kNoStop: none since the
    /// last motion, enable or fault reset); published in the snapshot and every event.
    std::int16_t category = kNoStop;
  };
  /// What supervision counts from cycle to cycle.
  struct Watch {
    int invalid_feedback_cycles = 0;
    std::uint64_t late_cycles = 0;  ///< bit k: the cycle k cycles ago was late
    std::uint8_t sto_mask = 0;      ///< DriveFeedback::sto_mask of this cycle (ENABLE is refused)
    bool actual_valid = false;      ///< DriveFeedback::valid of this cycle
    Vec3 actual = Vec3::Zero();     ///< its actual joints [rad] (ENABLE checks them)
    bool pose_checked = false;      ///< enabling: the actual joints passed check_actual_pose()
  };
  struct Fault {
    std::uint32_t code = 0;
    const char* text = "";
  };
  /// What moves the robot: the part that produces its setpoints (source) and the parts
  /// themselves, on whose command (move), and what follows its stop.
  struct Motion {
    explicit Motion(int stream_capacity) : stream(stream_capacity) {}
    Source source = Source::kNone;
    Move move{};            ///< its client (0 = none) and seq
    PathFollower path;      ///< a move (TCP or joint space)
    VelocityFollower ramp;  ///< jog, and the brake of a jog or stream
    StreamFollower stream;  ///< streamed setpoints
    AfterStop after_stop{};
  };

  // Supervision and the mode machine (controller.cpp).
  void supervise(const DriveFeedback& fb, const Vec3& actual) noexcept;
  void supervise_timing() noexcept;
  void run_mode(const DriveFeedback& fb, const Vec3& actual, DriveRequest& request) noexcept;
  void publish_snapshot(const DriveFeedback& fb, const Vec3& actual) noexcept;
  void set_mode(Mode mode) noexcept;
  void enter_fault(std::uint32_t code, const char* text) noexcept;
  void enter_holding() noexcept;
  void step_fault_reset(const DriveFeedback& fb, DriveRequest& request) noexcept;
  /// `joints`: the actual joints a refused ENABLE names (Reply::joint_actual_rad), or null.
  void reply(const Command& cmd, bool accepted, const char* reason, std::uint32_t fault_code = 0,
             const char* fault_text = "", const Vec3* joints = nullptr) noexcept;
  void event(EventKind kind, std::uint32_t client, std::uint64_t seq, std::uint32_t code,
             const char* text) noexcept;
  [[nodiscard]] bool moving() const noexcept;

  // Commands (controller_commands.cpp).
  void handle(const Command& cmd) noexcept;
  /// Records `seq` as the last command taken from `client_id` (Snapshot::taken).
  void note_taken(std::uint32_t client_id, std::uint64_t seq) noexcept;
  void handle_enable(const Command& cmd) noexcept;
  void handle_disable(const Command& cmd) noexcept;
  void handle_fault_reset(const Command& cmd) noexcept;
  void handle_move(const Command& cmd) noexcept;
  void handle_jog(const Command& cmd) noexcept;
  void handle_stream_start(const Command& cmd) noexcept;
  void handle_stream_stop(const Command& cmd) noexcept;
  void handle_override(const Command& cmd) noexcept;
  void handle_cancel(const Command& cmd) noexcept;
  void handle_link_lost(const Command& cmd) noexcept;
  void handle_shutdown() noexcept;
  [[nodiscard]] const char* refuse_move_in_mode(const Command& cmd) const noexcept;

  // Motion (controller_motion.cpp).
  void start_move(const Move& move) noexcept;
  /// Controlled stop of whatever moves the robot, with the configured stop limits; the queue
  /// is dropped unless `keep_queue` (a cancelled running move).
  void stop_motion(bool keep_queue = false) noexcept;
  void finish_path(bool reached) noexcept;
  void step_motion() noexcept;
  void step_path(double dt) noexcept;
  void step_ramp(double dt) noexcept;
  void step_stream() noexcept;
  void take_setpoints() noexcept;
  void brake(const Vec3& velocity) noexcept;
  bool apply_tcp(const Vec3& tcp) noexcept;
  bool apply_theta(const Vec3& theta, const Vec3& tcp) noexcept;
  [[nodiscard]] Vec3 goal_tcp_of(const Move& move) const noexcept;
  void drop_queue(std::uint32_t code, const char* why) noexcept;

  // Stops by category (controller_stops.cpp).
  /// A stop for `cause` with its configured category, announced by an event of `kind` naming
  /// it: category 0 latches a fault, 1 stops on the path and then removes power, 2 stops on
  /// the path and holds.
  void stop_for(StopCause cause, EventKind kind, const char* text) noexcept;
  /// Records `category` as the stop under way (events and snapshots name it from here on).
  void note_stop(StopCategory category) noexcept;
  /// A category 1 or 2 stop of whatever runs: at rest already, 1 removes power at once.
  void controlled_stop(StopCategory category) noexcept;

  Mailboxes io_;  ///< the cache-line aligned rings first
  Arm arm_;
  ControllerConfig config_;
  CycleClock clock_;
  Motion motion_;
  SpeedOverride override_;
  MoveQueue queue_;
  FaultReset reset_;
  Pose pose_{};
  Snapshot snapshot_{};
  Fault fault_{};
  std::int64_t mode_since_ns_ = 0;
  std::uint64_t last_seq_ = 0;
  Watch watch_{};
  Mode mode_ = Mode::kDisabled;
};

}  // namespace tau::loop
