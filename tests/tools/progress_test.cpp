// tau-cell's waits follow progress (issue 24): what counts as progress, the stall that ends a
// wait, and the message that names what stopped.
#include <gtest/gtest.h>

#include <string>

#include "tau-cell/progress.hpp"

namespace {

using tau::cell::Progress;
using tau::cell::ProgressClock;
using std::chrono::milliseconds;
using std::chrono::seconds;

const ProgressClock::time_point t0{};

tau_msg_Command move_to(double x, double y, double z) {
  tau_msg_Command c{};
  c.kind = tau_msg_COMMAND_MOVE_TO;
  c.target[0] = x;
  c.target[1] = y;
  c.target[2] = z;
  return c;
}

tau_msg_RobotState state(std::uint64_t cycle, std::int32_t mode, std::uint64_t active, double x,
                         double y = 0.0, double z = 0.0) {
  tau_msg_RobotState s{};
  s.cycle = cycle;
  s.mode = mode;
  s.active_seq = active;
  s.tcp_command_m[0] = x;
  s.tcp_command_m[1] = y;
  s.tcp_command_m[2] = z;
  s.speed_override = 1.0;
  return s;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// A sample comes after a command once the loop had taken it: the client's own last_seq in the
// sample, whatever the other clients' seqs; a client the sample does not list falls back to
// the running move or the loop's last command.
TEST(ComesAfter, TheClientsOwnLastTakenSeqDecides) {
  tau_msg_RobotState s = state(10, tau_msg_MODE_HOLDING, 0, 1.3);
  s.client_count = 2;
  s.clients[0].client_id = 7;
  s.clients[0].last_seq = 900'000;  // another client, a later start: larger seqs
  s.clients[1].client_id = 5;
  s.clients[1].last_seq = 41;
  s.last_command_seq = 900'000;
  EXPECT_FALSE(tau::cell::comes_after(s, 5, 42));  // the loop has not taken 42 yet
  EXPECT_TRUE(tau::cell::comes_after(s, 5, 41));
  EXPECT_TRUE(tau::cell::comes_after(s, 5, 40));
  EXPECT_TRUE(tau::cell::comes_after(s, 7, 900'000));
  // Not listed (a ninth client): the running move, or the loop's last command no older.
  EXPECT_TRUE(tau::cell::comes_after(s, 9, 899'999));
  EXPECT_FALSE(tau::cell::comes_after(s, 9, 900'001));
  s.active_seq = 900'001;
  EXPECT_TRUE(tau::cell::comes_after(s, 9, 900'001));
  // Only the first client_count entries count.
  s.active_seq = 0;
  s.last_command_seq = 30;
  s.clients[1].last_seq = 50;
  EXPECT_TRUE(tau::cell::comes_after(s, 5, 42));
  s.client_count = 1;
  EXPECT_FALSE(tau::cell::comes_after(s, 5, 42));
}

TEST(Progress, ASlowMoveThatComesCloserNeverStalls) {
  Progress p(move_to(1.0, 0, 0), 7, seconds(10), t0);
  // A move that takes 100 s, sampled every second: 1 cm closer each time.
  for (int i = 0; i <= 100; ++i) {
    const auto now = t0 + seconds(i);
    p.see(state(static_cast<std::uint64_t>(10 * i), tau_msg_MODE_MOVING, 7, 0.01 * i), now);
    EXPECT_FALSE(p.stalled(now + seconds(9))) << "at " << i << " s";
  }
}

TEST(Progress, AMoveThatStopsComingCloserStallsAfterTheStallTimeAndSaysWhere) {
  Progress p(move_to(1.0, 0, 0), 7, seconds(10), t0);
  p.see(state(1, tau_msg_MODE_MOVING, 7, 0.0), t0);
  p.see(state(2, tau_msg_MODE_MOVING, 7, 0.5), t0 + seconds(1));
  // The loop runs on (cycles advance) but the TCP stays (less than 1 µm is no progress).
  for (int i = 2; i <= 12; ++i) {
    p.see(state(static_cast<std::uint64_t>(i + 1), tau_msg_MODE_MOVING, 7, 0.5 + 1e-8 * i), t0 + seconds(i));
  }
  EXPECT_FALSE(p.stalled(t0 + milliseconds(10'999)));
  EXPECT_TRUE(p.stalled(t0 + seconds(11)));
  const std::string why = p.what_stopped("holding", t0 + seconds(12));
  EXPECT_TRUE(contains(why, "no progress toward holding for 10.0 s")) << why;
  EXPECT_TRUE(contains(why, "the robot stopped advancing (mode moving, 0.500000 m from the goal)")) << why;
}

TEST(Progress, ALoopThatStopsIsNamed) {
  Progress p(move_to(1.0, 0, 0), 7, seconds(5), t0);
  p.see(state(100, tau_msg_MODE_MOVING, 7, 0.2), t0);
  for (int i = 1; i <= 6; ++i) p.see(state(100, tau_msg_MODE_MOVING, 7, 0.2), t0 + seconds(i));
  ASSERT_TRUE(p.stalled(t0 + seconds(6)));
  const std::string why = p.what_stopped("holding", t0 + seconds(6));
  EXPECT_TRUE(contains(why, "the controller's loop stopped (cycle 100, mode moving)")) << why;
}

TEST(Progress, AStateThatStopsIsNamed) {
  Progress p(move_to(1.0, 0, 0), 7, seconds(5), t0);
  p.see(state(100, tau_msg_MODE_MOVING, 7, 0.2), t0);
  ASSERT_TRUE(p.stalled(t0 + seconds(5)));
  const std::string why = p.what_stopped("holding", t0 + seconds(5));
  EXPECT_TRUE(contains(why, "the controller's state stopped (no state sample for 5.0 s)")) << why;
}

TEST(Progress, AQueuedMoveProgressesWhileTheMovesAheadOfItRun) {
  Progress p(move_to(1.0, 0, 0), 9, seconds(3), t0);
  // Move 8 runs first, away from our goal: the TCP moving is progress of the queue.
  for (int i = 0; i <= 10; ++i) {
    p.see(state(static_cast<std::uint64_t>(i + 1), tau_msg_MODE_MOVING, 8, 1.0 - 0.05 * i), t0 + seconds(i));
    EXPECT_FALSE(p.stalled(t0 + seconds(i) + seconds(2)));
  }
  // Then it stands still with move 8 active: a stall, naming the move ahead.
  for (int i = 11; i <= 14; ++i) p.see(state(static_cast<std::uint64_t>(i + 1), tau_msg_MODE_MOVING, 8, 0.5), t0 + seconds(i));
  ASSERT_TRUE(p.stalled(t0 + seconds(14)));
  EXPECT_TRUE(contains(p.what_stopped("holding", t0 + seconds(14)), "move 8 ahead of this one"));
}

TEST(Progress, AModeChangeIsProgressAndAPausedMoveSaysSo) {
  tau_msg_Command enable{};
  enable.kind = tau_msg_COMMAND_ENABLE;
  Progress p(enable, 3, seconds(2), t0);
  p.see(state(1, tau_msg_MODE_DISABLED, 0, 0.1), t0);
  p.see(state(2, tau_msg_MODE_ENABLING, 0, 0.1), t0 + milliseconds(1900));
  EXPECT_FALSE(p.stalled(t0 + milliseconds(3800)));
  EXPECT_TRUE(p.stalled(t0 + milliseconds(3900)));

  Progress q(move_to(1.0, 0, 0), 7, seconds(2), t0);
  auto paused = state(1, tau_msg_MODE_MOVING, 7, 0.3);
  paused.speed_override = 0.0;
  q.see(paused, t0);
  paused.cycle = 50;
  q.see(paused, t0 + seconds(2));
  EXPECT_TRUE(contains(q.what_stopped("holding", t0 + seconds(2)), "speed override 0: the move is paused"));
}

}  // namespace
