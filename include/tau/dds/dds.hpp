#pragma once
// The middleware bridge: Cyclone DDS participants, topics, readers and writers for the TAU
// types of idl/tau.idl. Not real-time: the controller runs these on its own non-RT thread and
// exchanges plain structs with the loop through SPSC rings (tau/loop/mailbox.hpp).
//
// Topics (prefix configurable, default "tau"): <prefix>/command (cell -> robot),
// <prefix>/command_reply (robot -> cell, one per command), <prefix>/state (robot -> cell).
// All reliable; command and reply keep samples up to a bounded depth, state keeps the last.
// Commands are volatile (a restarted controller never acts on an old command); replies and
// state are transient-local (a cell client that just joined gets them even if the robot's
// writer had not yet discovered its reader).
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

#include "tau.h"  // generated from idl/tau.idl

namespace tau::dds {

struct BridgeConfig {
  std::uint32_t domain_id = 0;     ///< DDS domain; the default 0 unless the cell uses another
  std::uint32_t robot_id = 1;      ///< the key this controller answers to
  std::string topic_prefix = "tau";
  int history_depth = 32;          ///< command/reply queue depth per writer
};

/// Thrown for any DDS call that fails during setup: what() names the call and Cyclone's reason.
class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws DdsError naming what is out of range (the participant's constructor calls it).
void validate(const BridgeConfig& config);

/// RAII DDS participant with the three TAU topics.
class Participant {
 public:
  explicit Participant(const BridgeConfig& config);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  [[nodiscard]] int handle() const noexcept { return participant_; }
  [[nodiscard]] int command_topic() const noexcept { return command_topic_; }
  [[nodiscard]] int reply_topic() const noexcept { return reply_topic_; }
  [[nodiscard]] int state_topic() const noexcept { return state_topic_; }
  [[nodiscard]] const BridgeConfig& config() const noexcept { return config_; }

 private:
  BridgeConfig config_;
  int participant_ = 0;
  int command_topic_ = 0;
  int reply_topic_ = 0;
  int state_topic_ = 0;
};

/// The robot's side: takes commands addressed to its robot_id, replies, publishes state.
class RobotEndpoint {
 public:
  explicit RobotEndpoint(const BridgeConfig& config);
  ~RobotEndpoint();
  RobotEndpoint(const RobotEndpoint&) = delete;
  RobotEndpoint& operator=(const RobotEndpoint&) = delete;

  /// Waits up to timeout_ms for a command for this robot; commands for other robot_ids are
  /// taken and dropped (counted). Returns nullopt on timeout.
  std::optional<tau_msg_Command> take_command(int timeout_ms);
  /// Publishes the reply to command `seq`; `reason` is truncated to the IDL bound.
  void reply(std::uint64_t seq, bool accepted, const std::string& reason);
  /// Publishes a state sample (robot_id is filled in).
  void publish_state(tau_msg_RobotState state);
  /// Commands seen for other robots.
  [[nodiscard]] std::uint64_t foreign_commands() const noexcept { return foreign_; }
  /// Number of matched cell-side readers of the state topic (discovery finished).
  [[nodiscard]] int matched_state_readers() const;

 private:
  Participant participant_;
  int command_reader_ = 0;
  int reply_writer_ = 0;
  int state_writer_ = 0;
  int command_waitset_ = 0;  ///< made once: take_command() runs ~100 times a second
  std::uint64_t foreign_ = 0;
};

/// The cell controller's side: sends commands, waits for replies, reads state.
class CellEndpoint {
 public:
  explicit CellEndpoint(const BridgeConfig& config);
  ~CellEndpoint();
  CellEndpoint(const CellEndpoint&) = delete;
  CellEndpoint& operator=(const CellEndpoint&) = delete;

  /// Waits until the robot's command reader is matched (discovery); false on timeout.
  bool wait_for_robot(int timeout_ms);
  /// Sends a command; fills robot_id and a fresh seq, returns that seq.
  std::uint64_t send(tau_msg_Command command);
  /// Waits up to timeout_ms for the reply to `seq` (other replies are skipped).
  std::optional<tau_msg_CommandReply> wait_reply(std::uint64_t seq, int timeout_ms);
  /// Waits up to timeout_ms for the next state sample of this robot.
  std::optional<tau_msg_RobotState> next_state(int timeout_ms);

 private:
  Participant participant_;
  int command_writer_ = 0;
  int reply_reader_ = 0;
  int state_reader_ = 0;
  int reply_waitset_ = 0;
  int state_waitset_ = 0;
  std::uint64_t next_seq_ = 1;
};

/// Copies `text` into a bounded IDL string field of capacity `size` (including the NUL).
void copy_bounded(char* field, std::size_t size, const std::string& text) noexcept;

}  // namespace tau::dds
