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

namespace tau::loop {

using kin::Vec3;

/// Operating mode, as published to the cell controller.
enum class Mode : std::uint8_t { kDisabled, kEnabling, kHolding, kMoving, kStopping, kFault };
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

enum class CommandKind : std::uint8_t { kEnable, kDisable, kMoveTo, kStop, kFaultReset };

/// A command from the cell controller (trivially copyable, through an SPSC ring).
struct Command {
  std::uint64_t seq = 0;
  CommandKind kind = CommandKind::kStop;
  std::array<double, 3> target_m{};  ///< kMoveTo: TCP target [m, world]
  double max_speed_m_s = 0.0;        ///< kMoveTo: 0 = configured default
  double max_accel_m_s2 = 0.0;       ///< kMoveTo: 0 = configured default
};

/// The loop's answer to one command; `reason` is static text (empty when accepted).
struct Reply {
  std::uint64_t seq = 0;
  bool accepted = false;
  const char* reason = "";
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
  std::uint64_t replies_dropped = 0;  ///< replies lost because the reply ring was full
};

using CommandRing = SpscRing<Command, 64>;
using ReplyRing = SpscRing<Reply, 64>;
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
  /// Speed and acceleration when a MOVE_TO gives 0; its jerk is the limit of every move and
  /// stop.
  motion::PathLimits default_limits{0.25, 1.0, 20.0};
  /// A MOVE_TO asking for more speed or acceleration is rejected (the jerk is not used).
  motion::PathLimits max_limits{1.0, 5.0};
  double enable_timeout_s = 3.0;          ///< ENABLING → FAULT after this long
  double following_window_rad = 0.02;     ///< |command − actual| per joint → FAULT beyond this
  double max_joint_speed_rad_s = 4.0;     ///< a setpoint step faster than this → FAULT
  int feedback_loss_cycles = 5;           ///< consecutive cycles without valid feedback → FAULT
  int snapshot_every = 10;                ///< push a snapshot every N cycles
  int path_check_points = 64;             ///< samples of a MOVE_TO path checked for reachability
};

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

  /// Mailboxes: commands in (producer: the middleware thread), replies and snapshots out.
  CommandRing& commands() noexcept { return commands_; }
  ReplyRing& replies() noexcept { return replies_; }
  SnapshotRing& snapshots() noexcept { return snapshots_; }

  [[nodiscard]] Mode mode() const noexcept { return mode_; }
  [[nodiscard]] const Snapshot& last_snapshot() const noexcept { return snapshot_; }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return cycle_; }

 private:
  void handle(const Command& cmd, const DriveFeedback& fb) noexcept;
  const char* check_move(const Vec3& goal, const motion::PathLimits& limits) const noexcept;
  bool joints_for(const Vec3& tcp, Vec3& theta) const noexcept;
  Vec3 tcp_of(const Vec3& theta) const noexcept;
  void enter_fault(std::uint32_t code, const char* text) noexcept;
  void enter_holding(const Vec3& theta, const Vec3& tcp) noexcept;
  void reply(std::uint64_t seq, bool accepted, const char* reason) noexcept;
  [[nodiscard]] double move_time_s() const noexcept;

  // The cache-line aligned rings first, then by alignment: no padding to speak of.
  CommandRing commands_;
  ReplyRing replies_;  ///< its rejected() count is published as Snapshot::replies_dropped
  SnapshotRing snapshots_;

  const kin::Geometry& geometry_;
  const comp::Table* table_;
  ControllerConfig config_;
  motion::LinearMove move_;
  Vec3 theta_cmd_ = Vec3::Zero();
  Vec3 tcp_cmd_ = Vec3::Zero();
  DriveRequest request_{};
  Snapshot snapshot_{};
  std::uint64_t cycle_ = 0;
  std::int64_t now_ns_ = 0;
  std::int64_t mode_since_ns_ = 0;
  std::uint64_t move_start_cycle_ = 0;
  std::uint64_t last_seq_ = 0;
  const char* fault_text_ = "";
  int invalid_feedback_cycles_ = 0;
  std::uint32_t fault_code_ = 0;
  Mode mode_ = Mode::kDisabled;
  bool disable_after_stop_ = false;
  bool fault_reset_pending_ = false;
  bool have_command_ = false;
};

}  // namespace tau::loop
