#pragma once
// What tau-cell's waits call progress (issue 24): a wait lasts while the robot comes closer to
// where the command sends it and fails only after a stall time without progress, naming what
// stopped. Pure logic over state samples and times (tested in tests/tools/progress_test.cpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <iterator>
#include <optional>
#include <string>

#include "tau/dds/names.hpp"
#include "tau.h"  // generated from idl/tau.idl

namespace tau::cell {

using ProgressClock = std::chrono::steady_clock;  // the same as Session's Clock

inline double distance(const double (&a)[3], const double (&b)[3]) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

/// Whether state sample `st` comes after command `seq` of client `client_id`: the loop had
/// taken it by the sample's cycle (the client's ClientStats.last_seq). For a client the
/// sample does not list (more than 8 talk to the robot), a guess: its move runs, or the loop's
/// last command (of any client, whose seqs have another base) is no older.
[[nodiscard]] inline bool comes_after(const tau_msg_RobotState& st, std::uint32_t client_id,
                                      std::uint64_t seq) noexcept {
  const std::size_t listed = std::min<std::size_t>(st.client_count, std::size(st.clients));
  for (std::size_t i = 0; i < listed; ++i) {
    if (st.clients[i].client_id == client_id) return st.clients[i].last_seq >= seq;
  }
  return st.active_seq == seq || st.last_command_seq >= seq;
}

/// What a wait calls progress: the robot coming closer to where the command sends it, judged
/// from the state. A wait lasts while there is progress and fails once there has been none
/// for the stall time (--timeout), naming what stopped: a slow machine makes a move slower,
/// not a failure.
class Progress {
 public:
  /// Below these a change is no progress (a TCP count is 0.13 µm, a joint count 0.1 µrad).
  static constexpr double kMinStepM = 1e-6;
  static constexpr double kMinStepRad = 1e-6;

  Progress(const tau_msg_Command& command, std::uint64_t seq, ProgressClock::duration stall,
           ProgressClock::time_point now)
      : command_(command), seq_(seq), stall_(stall), since_(now), sampled_(now), cycled_(now) {}

  /// A state sample (after the command). Progress: a mode change, the loop advancing toward
  /// the goal (a new closest distance of our move), or, while a move of the queue ahead of ours
  /// or a stop runs, the commanded TCP moving.
  void see(const tau_msg_RobotState& st, ProgressClock::time_point now) {
    sampled_ = now;
    const bool first = !last_;
    bool progress = first || st.mode != last_->mode;
    if (const std::optional<double> d = to_goal(st)) {
      if (!best_ || *d < *best_ - step()) {
        progress = true;
        best_ = d;
      }
    } else if (!first && distance(st.tcp_command_m, moved_from_) > kMinStepM) {
      progress = true;
    }
    if (progress || first) {
      since_ = now;
      std::copy(std::begin(st.tcp_command_m), std::end(st.tcp_command_m), std::begin(moved_from_));
    }
    if (!first && st.cycle != last_->cycle) cycled_ = now;
    last_ = st;
  }
  [[nodiscard]] bool stalled(ProgressClock::time_point now) const { return now - since_ >= stall_; }

  /// Why the wait ends: what stopped, with the numbers.
  [[nodiscard]] std::string what_stopped(const std::string& goal_mode, ProgressClock::time_point now) const {
    char b[320];
    const double stall_s = std::chrono::duration<double>(stall_).count();
    if (!last_ || now - sampled_ >= stall_) {
      std::snprintf(b, sizeof b,
                    "no progress toward %s for %.1f s: the controller's state stopped (no state "
                    "sample for %.1f s)",
                    goal_mode.c_str(), stall_s, std::chrono::duration<double>(now - sampled_).count());
      return b;
    }
    const tau_msg_RobotState& st = *last_;
    if (now - cycled_ >= stall_) {
      std::snprintf(b, sizeof b,
                    "no progress toward %s for %.1f s: the controller's loop stopped (cycle %llu, "
                    "mode %s)",
                    goal_mode.c_str(), stall_s, static_cast<unsigned long long>(st.cycle),
                    tau::dds::mode_name(st.mode));
      return b;
    }
    std::string where;
    if (const std::optional<double> d = to_goal(st)) {
      char w[96];
      std::snprintf(w, sizeof w, ", %.6f %s from the goal", *d,
                    command_.kind == tau_msg_COMMAND_MOVE_JOINTS ? "rad" : "m");
      where = w;
    } else if (st.active_seq != 0 && st.active_seq != seq_) {
      where = ", move " + std::to_string(st.active_seq) + " ahead of this one";
    }
    const char* paused = st.speed_override <= 0.0 ? " (speed override 0: the move is paused)" : "";
    std::snprintf(b, sizeof b,
                  "no progress toward %s for %.1f s: the robot stopped advancing (mode %s%s)%s",
                  goal_mode.c_str(), stall_s, tau::dds::mode_name(st.mode), where.c_str(), paused);
    return b;
  }

 private:
  /// Distance of our running move to its goal; nullopt when it is not ours that runs.
  [[nodiscard]] std::optional<double> to_goal(const tau_msg_RobotState& st) const {
    if (st.active_seq != seq_) return std::nullopt;
    if (command_.kind == tau_msg_COMMAND_MOVE_TO) return distance(st.tcp_command_m, command_.target);
    if (command_.kind == tau_msg_COMMAND_MOVE_JOINTS) {
      double d = 0.0;
      for (int i = 0; i < 3; ++i) d = std::max(d, std::abs(st.joint_command_rad[i] - command_.target[i]));
      return d;
    }
    return std::nullopt;
  }
  [[nodiscard]] double step() const {
    return command_.kind == tau_msg_COMMAND_MOVE_JOINTS ? kMinStepRad : kMinStepM;
  }

  tau_msg_Command command_;
  std::uint64_t seq_;
  ProgressClock::duration stall_;
  ProgressClock::time_point since_;    ///< of the last progress
  ProgressClock::time_point sampled_;  ///< of the last state sample
  ProgressClock::time_point cycled_;   ///< of the last sample whose cycle had advanced
  std::optional<tau_msg_RobotState> last_;
  std::optional<double> best_;  ///< closest distance to the goal so far
  double moved_from_[3] = {0, 0, 0};
};

}  // namespace tau::cell
