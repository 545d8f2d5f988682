#pragma once
// tau-cell's side of a DDS conversation: every wait here is cut into slices of at most
// kHeartbeatMs and heartbeats between them, so a robot moving on this client's command never
// misses the link supervision while tau-cell waits; Ctrl-C ends a wait early.
#include <chrono>
#include <cstdint>
#include <optional>
#include <set>

#include "tau-cell/endpoint.hpp"
#include "tau-cell/request.hpp"
#include "tau/dds/dds.hpp"

namespace tau::cell {

using Clock = std::chrono::steady_clock;

/// SIGINT and SIGTERM set a flag the waits watch (a second signal acts as usual).
void install_interrupt_handlers();
[[nodiscard]] bool interrupted() noexcept;

class Session {
 public:
  explicit Session(CellEndpoint& cell) : cell_(cell) {}

  [[nodiscard]] CellEndpoint& cell() noexcept { return cell_; }
  [[nodiscard]] std::uint32_t client_id() const noexcept { return cell_.client_id(); }

  /// Heartbeats when the last heartbeat is kHeartbeatMs old.
  void tick();
  /// Discovery: waits until the robot's endpoints are matched; false on timeout or Ctrl-C.
  bool wait_for_robot(Clock::time_point deadline);
  /// Sends a command (a fresh seq) and returns its seq.
  std::uint64_t send(const tau_msg_Command& command);
  /// The seq of this session's last accepted command that the loop runs (every kind but
  /// DUMP, which the middleware answers); 0 before any. A state sample that comes_after() it
  /// (progress.hpp) shows what every accepted command did.
  [[nodiscard]] std::uint64_t last_accepted() const noexcept { return last_accepted_; }
  /// The reply to `seq`; nullopt at `deadline` or on Ctrl-C.
  std::optional<tau_msg_CommandReply> reply(std::uint64_t seq, Clock::time_point deadline);
  /// Any reply to this client; nullopt at `until` or on Ctrl-C.
  std::optional<tau_msg_CommandReply> any_reply(Clock::time_point until);
  /// The next state sample; nullopt at `until` or on Ctrl-C. Remembered as last_state().
  std::optional<tau_msg_RobotState> state(Clock::time_point until);
  std::optional<tau_msg_Event> event(Clock::time_point until);
  std::optional<tau_msg_Status> status(Clock::time_point until);
  std::optional<tau_msg_Diagnostics> diagnostics(Clock::time_point until);
  /// Sleeps until `t`, heartbeating; returns early on Ctrl-C.
  void sleep_until(Clock::time_point t);

  [[nodiscard]] const std::optional<tau_msg_RobotState>& last_state() const noexcept {
    return last_state_;
  }

 private:
  [[nodiscard]] Clock::time_point next_beat() const noexcept {
    return last_beat_ + std::chrono::milliseconds(kHeartbeatMs);
  }
  template <class T, class Take>
  std::optional<T> sliced(Clock::time_point until, Take take);

  void note(const std::optional<tau_msg_CommandReply>& reply);

  CellEndpoint& cell_;
  Clock::time_point last_beat_{};
  std::optional<tau_msg_RobotState> last_state_;
  std::set<std::uint64_t> unanswered_;  ///< sent commands the loop runs, no reply yet
  std::uint64_t last_accepted_ = 0;
};

/// `now + seconds`, or forever (time_point::max()) for nullopt.
[[nodiscard]] Clock::time_point deadline_in(std::optional<double> seconds);

}  // namespace tau::cell
