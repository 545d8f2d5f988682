#pragma once
// The cell controller's side of the cell interface: the DDS endpoint of tau-cell and of the
// tests' cell clients. It makes its readers and writers with the QoS of tau/dds/entities.hpp,
// the ones the robot's endpoint (tau/dds/dds.hpp) matches.
#include <cstdint>
#include <optional>

#include "tau.h"  // generated from idl/tau.idl
#include "tau/dds/dds.hpp"

namespace tau::cell {

/// Sends commands, setpoints and heartbeats; reads replies, state, events and diagnostics.
class CellEndpoint {
 public:
  /// Role::kMonitor: readers of state, event and diagnostics only, for a client that observes
  /// (tau-cell watch, record, events, state, wait) and for the `monitor` identity of
  /// tools/dds-certs. A monitor sends nothing: send() and send_setpoint() throw DdsError,
  /// heartbeat() does nothing, and it has no replies.
  explicit CellEndpoint(const dds::BridgeConfig& config, dds::Role role = dds::Role::kFull);
  ~CellEndpoint();
  CellEndpoint(const CellEndpoint&) = delete;
  CellEndpoint& operator=(const CellEndpoint&) = delete;

  /// Waits until the robot's command reader and state writer are matched
  /// (discovery); false on timeout.
  bool wait_for_robot(int timeout_ms);
  /// Sends a command; fills robot_id, client_id, protocol version and a fresh seq (unless
  /// `keep_seq`: the caller's seq goes out unchanged); returns the seq.
  std::uint64_t send(tau_msg_Command command, bool keep_seq = false);
  /// Waits up to timeout_ms for the reply to `seq` of this client (other replies are skipped).
  std::optional<tau_msg_CommandReply> wait_reply(std::uint64_t seq, int timeout_ms);
  /// Takes any reply to this client that has arrived, waiting up to timeout_ms for one.
  std::optional<tau_msg_CommandReply> next_reply(int timeout_ms);
  /// Streams one setpoint (robot_id, client_id and seq are filled in).
  void send_setpoint(double t_s, const double (&target_m)[3]);
  /// Tells the robot this client is alive.
  void heartbeat();
  /// Waits up to timeout_ms for the next sample of this robot.
  std::optional<tau_msg_RobotState> next_state(int timeout_ms);
  std::optional<tau_msg_Event> next_event(int timeout_ms);
  /// The latched status (a late joiner gets the current one at once).
  std::optional<tau_msg_Status> next_status(int timeout_ms);
  std::optional<tau_msg_Diagnostics> next_diagnostics(int timeout_ms);

  [[nodiscard]] std::uint32_t client_id() const noexcept { return client_id_; }
  [[nodiscard]] std::uint32_t robot_id() const noexcept { return participant_.config().robot_id; }
  [[nodiscard]] bool monitor() const noexcept { return monitor_; }

 private:
  /// A reader and the waitset that wakes on its data (both deleted with the participant).
  struct Subscription {
    int reader = 0;
    int waitset = 0;
  };
  void check_sends(const char* what) const;
  void make_writers(const dds::BridgeConfig& config);
  /// The reply reader's filter (arg: this endpoint): only this client's replies enter its
  /// history (the partition already keeps other clients' replies off the wire; the filter
  /// guards against a peer that writes into it anyway).
  static bool own_reply(const void* sample, void* self);
  /// The next sample of `sub` for this robot, waiting up to timeout_ms.
  template <class T>
  std::optional<T> next_of(const Subscription& sub, int timeout_ms);

  dds::Participant participant_;
  bool monitor_ = false;
  Subscription reply_;
  Subscription state_;
  Subscription event_;
  Subscription status_;
  Subscription diagnostics_;
  int command_writer_ = 0;
  int setpoint_writer_ = 0;
  int heartbeat_writer_ = 0;
  std::uint32_t client_id_ = 0;
  std::uint64_t next_seq_ = 1;
  std::uint64_t setpoint_seq_ = 0;
  std::uint64_t heartbeats_ = 0;
};

}  // namespace tau::cell
