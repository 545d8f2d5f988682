// The control loop's logic against an in-process drive bus (pure logic; the CAN path is tested
// over vcan in tests/e2e).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "support/alloc_counter.hpp"
#include "support/ideal_drives.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/loop/controller.hpp"

namespace {

using tau::loop::Command;
using tau::loop::CommandKind;
using tau::loop::Controller;
using tau::loop::ControllerConfig;
using tau::loop::DriveFeedback;
using tau::loop::DriveRequest;
using tau::loop::Mode;
using tau::loop::Reply;
using tau::loop::Vec3;

constexpr std::int64_t kPeriodNs = 1'000'000;

// Three ideal drives: enable after a few cycles, actual = last setpoint one cycle later.
using FakeBus = tau::test::IdealDrives;

class ControllerTest : public ::testing::Test {
 protected:
  static constexpr std::uint32_t kClient = 5;
  std::vector<tau::loop::Event> events_;
  const tau::kin::Geometry& geometry_ = tau::kin::reference_geometry();
  static Vec3 home_tcp() { return Vec3(1.35, 0.0, 0.0); }
  Vec3 joints_at(const Vec3& tcp) const {
    const auto ik = tau::kin::nominal_ik(geometry_, tcp);
    EXPECT_EQ(ik.status, tau::kin::Status::kOk);
    return ik.theta_rad;
  }

  void run(Controller& sut, FakeBus& bus, int cycles) {
    for (int i = 0; i < cycles; ++i) {
      now_ += kPeriodNs;
      sut.step(now_, bus);
    }
  }
  std::uint64_t send(Controller& sut, CommandKind kind, const Vec3& target = Vec3::Zero(),
                     double speed = 0.0) {
    Command c;
    c.client_id = kClient;
    c.seq = ++seq_;
    c.kind = kind;
    c.target = {target.x(), target.y(), target.z()};
    c.max_speed = speed;
    EXPECT_TRUE(sut.commands().try_push(c));
    return c.seq;
  }
  std::uint64_t send(Controller& sut, Command c) {
    if (c.client_id == 0) c.client_id = kClient;
    c.seq = ++seq_;
    EXPECT_TRUE(sut.commands().try_push(c));
    return c.seq;
  }
  // Events so far, oldest first.
  std::vector<tau::loop::Event> events(Controller& sut) {
    tau::loop::Event e;
    while (sut.events().try_pop(e)) events_.push_back(e);
    return events_;
  }
  bool saw_event(Controller& sut, tau::loop::EventKind kind, std::uint64_t seq) {
    for (const auto& e : events(sut)) {
      if (e.kind == kind && e.seq == seq) return true;
    }
    return false;
  }
  Vec3 tcp_sent(const FakeBus& bus) const {
    const Vec3 theta(bus.last.theta_rad[0], bus.last.theta_rad[1], bus.last.theta_rad[2]);
    return tau::kin::nominal_fk(geometry_, theta).tcp_m;
  }
  Reply reply_of(Controller& sut, std::uint64_t seq) {
    Reply r;
    while (sut.replies().try_pop(r)) {
      if (r.seq == seq) return r;
    }
    ADD_FAILURE() << "no reply to command " << seq;
    return Reply{};
  }
  void enable(Controller& sut, FakeBus& bus) {
    const auto seq = send(sut, CommandKind::kEnable);
    run(sut, bus, 10);
    ASSERT_TRUE(reply_of(sut, seq).accepted);
    ASSERT_EQ(sut.mode(), Mode::kHolding);
  }
  // A drive fault that a reset does not clear (until the test clears it): the loop in fault.
  void latch_drive_fault(Controller& sut, FakeBus& bus) {
    bus.fault = true;
    bus.clear_on_reset = false;
    run(sut, bus, 1);
    ASSERT_EQ(sut.mode(), Mode::kFault);
  }
  // Drives a move to completion (bounded); returns the cycles it took.
  int move_to(Controller& sut, FakeBus& bus, const Vec3& goal, double speed = 0.5) {
    const auto seq = send(sut, CommandKind::kMoveTo, goal, speed);
    now_ += kPeriodNs;
    sut.step(now_, bus);
    const Reply r = reply_of(sut, seq);
    EXPECT_TRUE(r.accepted) << r.reason;
    int cycles = 1;
    while (sut.mode() == Mode::kMoving && cycles < 20000) {
      run(sut, bus, 1);
      ++cycles;
    }
    return cycles;
  }

  std::int64_t now_ = 1'000'000'000;
  std::uint64_t seq_ = 0;
};

TEST_F(ControllerTest, TheBusGetsTheLoopsCycleTime) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  sut.step(1'234'000'000, bus);
  EXPECT_EQ(bus.read_now_ns, 1'234'000'000);
  EXPECT_EQ(bus.write_now_ns, 1'234'000'000);
}

TEST_F(ControllerTest, EnablingHoldsTheActualPositionWithoutAJump) {
  const Vec3 theta0 = joints_at(Vec3(1.3, 0.2, -0.05));
  FakeBus bus(theta0);
  Controller sut(geometry_, nullptr, ControllerConfig{});
  run(sut, bus, 3);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_FALSE(bus.last.enable);
  enable(sut, bus);
  EXPECT_TRUE(bus.last.enable);
  EXPECT_EQ(bus.max_step, 0.0);  // every setpoint equalled the actual position
  for (int i = 0; i < 3; ++i) EXPECT_EQ(bus.last.theta_rad[i], theta0[i]);
  const auto& s = sut.last_snapshot();
  EXPECT_NEAR(s.tcp_command_m[0], 1.3, 1e-9);
  EXPECT_NEAR(s.tcp_command_m[1], 0.2, 1e-9);
}

TEST_F(ControllerTest, MoveReachesTheGoalAlongTheLineWithinTheJointSpeedLimit) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  const Vec3 goal(1.25, 0.3, -0.15);
  const int cycles = move_to(sut, bus, goal, 0.5);
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_GT(cycles, 100);
  const auto fk = tau::kin::nominal_fk(geometry_, bus.actual);
  ASSERT_EQ(fk.status, tau::kin::Status::kOk);
  EXPECT_LT((fk.tcp_m - goal).norm(), 1e-9);
  EXPECT_LE(bus.max_step, config.max_joint_speed_rad_s * config.period_s * 1.5);
  // Holding keeps the last setpoint.
  const auto held = bus.last.theta_rad;
  run(sut, bus, 50);
  EXPECT_EQ(bus.last.theta_rad, held);
}

// Issue 24, the time base: a late cycle advances the path by its measured time, at most by
// 1 + max_catch_up_periods periods; a longer stall delays the path by the rest.
TEST_F(ControllerTest, AStallMakesUpAtMostTheCatchUpAndDelaysThePathByTheRest) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;  // max_catch_up_periods 1
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.3, 0.0), 0.3);
  run(sut, bus, 500);  // cruising
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  auto step_of = [&](const std::array<double, 3>& before) {
    double step = 0.0;
    for (int i = 0; i < 3; ++i) step = std::max(step, std::abs(bus.last.theta_rad[i] - before[i]));
    return step;
  };
  auto before = bus.last.theta_rad;
  run(sut, bus, 1);
  const double one = step_of(before);  // one period of cruising: about 0.3 mrad
  ASSERT_GT(one, 1e-4);
  before = bus.last.theta_rad;
  now_ += kPeriodNs;  // one cycle missed: made up
  run(sut, bus, 1);
  EXPECT_NEAR(step_of(before), 2 * one, 0.03 * one);
  before = bus.last.theta_rad;
  now_ += 1500 * kPeriodNs;  // the loop was not scheduled for 1.5 s: 2 periods, not 1501
  run(sut, bus, 1);
  EXPECT_NEAR(step_of(before), 2 * one, 0.03 * one);
  EXPECT_EQ(sut.mode(), Mode::kMoving);
  before = bus.last.theta_rad;
  run(sut, bus, 1);
  EXPECT_NEAR(step_of(before), one, 0.03 * one);  // and on as before
}

// A loop that runs only every 5th period (an emulated guest on a busy host) keeps a move's
// duration with max_catch_up_periods 4; with 0 (per cycle) the move takes 5 times as long.
TEST_F(ControllerTest, ASlowLoopKeepsTheMovesDurationWithinItsCatchUp) {
  auto wall_time_of_move = [&](double catch_up) {
    FakeBus bus(joints_at(home_tcp()));
    ControllerConfig config;
    config.max_catch_up_periods = catch_up;
    config.overrun_burst = 0;  // every cycle late by design: the timing, not its supervision
    Controller sut(geometry_, nullptr, config);
    enable(sut, bus);
    const std::int64_t t0 = now_;
    send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.3, 0.0), 0.3);
    int cycles = 0;
    while ((cycles == 0 || sut.mode() != Mode::kHolding) && cycles < 100000) {
      now_ += 4 * kPeriodNs;  // and run() adds the fifth
      run(sut, bus, 1);
      ++cycles;
    }
    EXPECT_EQ(sut.mode(), Mode::kHolding);
    EXPECT_LE(bus.max_step, config.max_joint_speed_rad_s * config.period_s * 5 * 1.5);
    return static_cast<double>(now_ - t0) * 1e-9;
  };
  const double caught_up = wall_time_of_move(4.0);
  const double per_cycle = wall_time_of_move(0.0);
  // 0.3 m at 0.3 m/s with the default acceleration and jerk: about 1.3 s.
  EXPECT_GT(caught_up, 1.0);
  EXPECT_LT(caught_up, 2.0);
  EXPECT_NEAR(per_cycle / caught_up, 5.0, 0.1);
}

TEST_F(ControllerTest, RejectsMovesThatAreNotSafe) {
  FakeBus bus(joints_at(Vec3(1.21, 0.0, 0.0)));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  // Not enabled yet.
  auto seq = send(sut, CommandKind::kMoveTo, Vec3(1.3, 0, 0));
  run(sut, bus, 1);
  Reply r = reply_of(sut, seq);
  EXPECT_FALSE(r.accepted);
  EXPECT_STREQ(r.reason, "robot is not enabled: send ENABLE and wait for holding");
  enable(sut, bus);

  struct Case {
    Vec3 target;
    double speed;
    const char* reason;
  };
  const double a = 60.0 * std::numbers::pi / 180.0;
  const std::vector<Case> cases = {
      {Vec3(1.8, 0.0, 0.0), 0.0, "target outside the workspace"},
      {Vec3(1.3, 0.0, 0.5), 0.0, "target outside the workspace"},
      {Vec3(NAN, 0.0, 0.0), 0.0, "target is not a finite position"},
      {Vec3(1.3, 0.0, 0.0), -1.0, "speed and acceleration must be finite and positive (0 = default)"},
      {Vec3(1.3, 0.0, 0.0), 1e-300, "speed or acceleration below the configured minimum"},
      // 0.05 m at the minimum speed 1 mm/s: 50 s, fine; 0.3 m: 300 s > 120 s.
      {Vec3(1.35, 0.3, 0.0), 0.001, "move would take longer than the configured maximum duration"},
      {Vec3(1.3, 0.0, 0.0), 50.0, "speed or acceleration above the configured maximum"},
      // From azimuth 0 at r = 1.21 to azimuth 120°: the chord passes inside r_min.
      {Vec3(1.21 * std::cos(2 * a), 1.21 * std::sin(2 * a), 0.0), 0.0,
       "straight path leaves the workspace"},
  };
  for (const Case& c : cases) {
    seq = send(sut, CommandKind::kMoveTo, c.target, c.speed);
    run(sut, bus, 1);
    r = reply_of(sut, seq);
    EXPECT_FALSE(r.accepted) << c.reason;
    EXPECT_STREQ(r.reason, c.reason);
    EXPECT_EQ(sut.mode(), Mode::kHolding);
  }
}

TEST_F(ControllerTest, MoveWhileMovingIsQueuedAndStopEndsOnThePathAndDropsTheQueue) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  const Vec3 goal(1.35, 0.3, 0.0);
  const auto first = send(sut, CommandKind::kMoveTo, goal, 0.2);
  run(sut, bus, 500);
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  const auto queued = send(sut, CommandKind::kMoveTo, Vec3(1.3, 0, 0));
  run(sut, bus, 10);
  EXPECT_TRUE(reply_of(sut, queued).accepted);
  EXPECT_EQ(sut.last_snapshot().queue_length, 1U);
  EXPECT_EQ(sut.last_snapshot().active_seq, first);
  EXPECT_EQ(sut.last_snapshot().motion_owner, kClient);
  // Another client may not queue behind this client's move.
  Command other;
  other.client_id = kClient + 1;
  other.kind = CommandKind::kMoveTo;
  other.target = {1.3, 0.0, 0.0};
  auto seq = send(sut, other);
  run(sut, bus, 1);
  Reply r = reply_of(sut, seq);
  EXPECT_FALSE(r.accepted);
  EXPECT_STREQ(r.reason, "robot is moving on another client's command");
  seq = send(sut, CommandKind::kStop);
  run(sut, bus, 1);
  EXPECT_TRUE(reply_of(sut, seq).accepted);
  EXPECT_EQ(sut.mode(), Mode::kStopping);
  run(sut, bus, 2000);
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_EQ(sut.last_snapshot().queue_length, 0U);  // the stop dropped the queued move
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveCancelled, first));
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveCancelled, queued));
  const auto fk = tau::kin::nominal_fk(geometry_, bus.actual);
  EXPECT_LT(fk.tcp_m.y(), goal.y() - 0.05);  // stopped well before the goal
  EXPECT_NEAR(fk.tcp_m.x(), 1.35, 1e-9);     // on the line
  EXPECT_NEAR(fk.tcp_m.z(), 0.0, 1e-9);
}

TEST_F(ControllerTest, QueuedMovesRunOneAfterTheOtherEachWithItsDoneEvent) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  const std::vector<Vec3> goals = {Vec3(1.35, 0.05, 0.0), Vec3(1.3, 0.05, 0.05),
                                   Vec3(1.3, -0.05, 0.0)};
  std::vector<std::uint64_t> seqs;
  for (const Vec3& g : goals) seqs.push_back(send(sut, CommandKind::kMoveTo, g, 0.5));
  run(sut, bus, 1);
  for (const auto seq : seqs) EXPECT_TRUE(reply_of(sut, seq).accepted);
  const auto cancelled = send(sut, CommandKind::kMoveTo, Vec3(1.25, 0.0, 0.0), 0.5);
  Command cancel;
  cancel.kind = CommandKind::kCancel;
  run(sut, bus, 1);
  EXPECT_TRUE(reply_of(sut, cancelled).accepted);
  cancel.ref_seq = cancelled;
  const auto cancel_seq = send(sut, cancel);
  run(sut, bus, 1);
  EXPECT_TRUE(reply_of(sut, cancel_seq).accepted);
  int cycles = 0;
  while (sut.mode() != Mode::kHolding && cycles < 10000) {
    run(sut, bus, 1);
    ++cycles;
  }
  ASSERT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_LT((tcp_sent(bus) - goals.back()).norm(), 1e-9);
  for (const auto seq : seqs) EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveDone, seq));
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveCancelled, cancelled));
  EXPECT_FALSE(saw_event(sut, tau::loop::EventKind::kMoveDone, cancelled));
  EXPECT_LE(bus.max_step, ControllerConfig{}.max_joint_speed_rad_s * 1e-3);
}

// Every accepted move ends in MOVE_DONE or MOVE_CANCELLED: a fault cancels the running move
// and each queued one, naming the fault (found by the cell interface's load test).
TEST_F(ControllerTest, AFaultCancelsTheRunningAndEveryQueuedMoveWithItsEvent) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  std::vector<std::uint64_t> seqs;
  for (const Vec3& g : {Vec3(1.35, 0.05, 0.0), Vec3(1.3, 0.05, 0.05), Vec3(1.3, -0.05, 0.0)}) {
    seqs.push_back(send(sut, CommandKind::kMoveTo, g, 0.5));
  }
  run(sut, bus, 5);
  for (const auto seq : seqs) ASSERT_TRUE(reply_of(sut, seq).accepted);
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  latch_drive_fault(sut, bus);
  for (const auto seq : seqs) {
    bool cancelled = false;
    for (const auto& e : events(sut)) {
      cancelled = cancelled || (e.kind == tau::loop::EventKind::kMoveCancelled && e.seq == seq &&
                                e.code == 0x8611U);
    }
    EXPECT_TRUE(cancelled) << "move " << seq << " has no MOVE_CANCELLED naming the fault";
  }
}

TEST_F(ControllerTest, CancellingTheRunningMoveStopsItAndTheQueueGoesOn) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  const auto running = send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.3, 0.0), 0.2);
  const Vec3 next_goal(1.3, 0.0, 0.0);
  const auto next = send(sut, CommandKind::kMoveTo, next_goal, 0.2);
  run(sut, bus, 300);
  Command cancel;
  cancel.kind = CommandKind::kCancel;
  cancel.ref_seq = running;
  const auto seq = send(sut, cancel);
  run(sut, bus, 1);
  EXPECT_TRUE(reply_of(sut, seq).accepted);
  EXPECT_EQ(sut.mode(), Mode::kStopping);
  int cycles = 0;
  while (sut.mode() != Mode::kHolding && cycles < 20000) {
    run(sut, bus, 1);
    ++cycles;
  }
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveCancelled, running));
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveDone, next));
  EXPECT_LT((tcp_sent(bus) - next_goal).norm(), 1e-9);
  Command unknown;
  unknown.kind = CommandKind::kCancel;
  unknown.ref_seq = 424242;
  const auto bad = send(sut, unknown);
  run(sut, bus, 1);
  EXPECT_FALSE(reply_of(sut, bad).accepted);
}

// Issue 11, defect 4: a move asking for a tiny acceleration is refused, and a STOP decelerates
// with the configured stop limits, not with the move's acceleration.
TEST_F(ControllerTest, StopUsesTheConfiguredDecelerationWhateverTheMoveAskedFor) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  Command crawl;
  crawl.kind = CommandKind::kMoveTo;
  crawl.target = {1.35, 0.1, 0.0};
  crawl.max_speed = 0.05;
  crawl.max_accel = 1e-300;
  auto seq = send(sut, crawl);
  run(sut, bus, 1);
  Reply r = reply_of(sut, seq);
  EXPECT_FALSE(r.accepted);
  EXPECT_STREQ(r.reason, "speed or acceleration below the configured minimum");
  crawl.max_accel = config.min_accel_m_s2;  // the gentlest allowed: 5 s to reach 0.05 m/s
  seq = send(sut, crawl);
  run(sut, bus, 1);
  ASSERT_TRUE(reply_of(sut, seq).accepted);
  run(sut, bus, 3000);  // 3 s: 0.03 m/s and still accelerating
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  send(sut, CommandKind::kStop);
  int cycles = 0;
  while (sut.mode() != Mode::kHolding && cycles < 10000) {
    run(sut, bus, 1);
    ++cycles;
  }
  // v/a + a/j of the stop limits: 0.03/2 + 2/40 s = 65 ms (the move's own: 3 s).
  EXPECT_LT(cycles, 100);
  EXPECT_EQ(sut.mode(), Mode::kHolding);
}

TEST_F(ControllerTest, JointMoveEndsOnTheJointTargetAndATcpMoveFollowsWithoutAJump) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  const Vec3 target_tcp(1.3, 0.1, 0.05);
  const Vec3 target = joints_at(target_tcp);
  Command c;
  c.kind = CommandKind::kMoveJoints;
  c.target = {target.x(), target.y(), target.z()};
  c.max_speed = 0.5;
  const auto seq = send(sut, c);
  run(sut, bus, 1);
  ASSERT_TRUE(reply_of(sut, seq).accepted) << reply_of(sut, seq).reason;
  EXPECT_EQ(sut.mode(), Mode::kMoving);
  int cycles = 0;
  while (sut.mode() == Mode::kMoving && cycles < 20000) {
    run(sut, bus, 1);
    ++cycles;
  }
  ASSERT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveDone, seq));
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(bus.last.theta_rad[j], target[j], 1e-12);
  EXPECT_LE(bus.max_step, 0.5 * 1e-3 * 1.001);  // joint speed limit per cycle
  move_to(sut, bus, Vec3(1.32, 0.1, 0.05), 0.3);
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_LE(bus.max_step, ControllerConfig{}.max_joint_speed_rad_s * 1e-3);
  // Outside the joint limits: refused.
  c.target = {10.0, 0.0, 0.0};
  const auto bad = send(sut, c);
  run(sut, bus, 1);
  EXPECT_FALSE(reply_of(sut, bad).accepted);
}

TEST_F(ControllerTest, JogMovesWhileRepeatedAndStopsAtItsTimeoutAndBeforeTheWorkspaceEdge) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  Command jog;
  jog.kind = CommandKind::kJog;
  jog.target = {0.0, 0.0, 0.1};
  jog.timeout_s = 0.1;
  for (int i = 0; i < 10; ++i) {  // 0.5 s of jogging, repeated every 50 ms
    const auto seq = send(sut, jog);
    run(sut, bus, 50);
    ASSERT_TRUE(reply_of(sut, seq).accepted);
    EXPECT_EQ(sut.mode(), Mode::kJogging);
  }
  const double z_moving = tcp_sent(bus).z();
  EXPECT_GT(z_moving, 0.035);  // ~0.1 m/s for ~0.45 s after the ramp
  run(sut, bus, 300);          // not repeated: the timeout (0.1 s) ends it
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  const double z_rest = tcp_sent(bus).z();
  EXPECT_LT(z_rest - z_moving, 0.1 * 0.1 + 0.1 * 0.1 / (2 * config.jog_accel_m_s2) + 1e-6);
  // Jogging up for long never takes the TCP past the workspace's top.
  jog.timeout_s = 1.0;
  jog.target = {0.0, 0.0, 0.25};
  for (int i = 0; i < 40; ++i) {
    send(sut, jog);
    run(sut, bus, 100);
    EXPECT_NE(sut.mode(), Mode::kFault) << sut.last_snapshot().fault_text;
  }
  EXPECT_LE(tcp_sent(bus).z(), geometry_.workspace.z_max_m + 1e-9);
  EXPECT_GT(tcp_sent(bus).z(), geometry_.workspace.z_max_m - 0.01);
  // Too fast: refused.
  jog.target = {0.0, 0.0, 5.0};
  const auto bad = send(sut, jog);
  run(sut, bus, 1);
  EXPECT_FALSE(reply_of(sut, bad).accepted);
}

TEST_F(ControllerTest, AStreamedCircleIsFollowedAndAStreamThatStopsEndsInAControlledStop) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  const auto start = send(sut, CommandKind::kStreamStart);
  run(sut, bus, 1);
  ASSERT_TRUE(reply_of(sut, start).accepted);
  EXPECT_EQ(sut.mode(), Mode::kStreaming);
  // A 5 cm circle at 100 Hz, starting at the TCP, speeding up smoothly.
  const Vec3 c0 = home_tcp() - Vec3(0.05, 0.0, 0.0);
  const auto circle = [&](double t) {
    const double w = 2.0;  // rad/s at full speed: 0.1 m/s
    const double phase = t < 1.0 ? 0.5 * w * t * t : w * (t - 0.5);
    return Vec3(c0.x() + 0.05 * std::cos(phase), c0.y() + 0.05 * std::sin(phase), 0.0);
  };
  double worst = 0.0;
  for (int k = 0; k <= 300; ++k) {  // 3 s of points, one every 10 ms
    const double t = 0.01 * k;
    const Vec3 p = circle(t);
    tau::loop::Setpoint sp{kClient, t, {p.x(), p.y(), p.z()}};
    ASSERT_TRUE(sut.setpoints().try_push(sp));
    run(sut, bus, 10);
    ASSERT_EQ(sut.mode(), Mode::kStreaming) << sut.last_snapshot().fault_text;
    // The setpoint follows the circle, 20 ms behind.
    if (k > 3) {
      const Vec3 at = tcp_sent(bus);
      worst = std::max(worst, std::abs((Vec3(at.x(), at.y(), 0) - Vec3(c0.x(), c0.y(), 0)).norm() - 0.05));
    }
  }
  EXPECT_LT(worst, 2e-5);  // chords of a 5 cm circle at 1 mm spacing: 2.5 µm sagitta
  // The cell stops sending without STREAM_STOP: the robot brakes and holds.
  int cycles = 0;
  while (sut.mode() != Mode::kHolding && cycles < 2000) {
    run(sut, bus, 1);
    ++cycles;
  }
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_LT(cycles, 200);  // delay 20 ms + 0.1 m/s / 2 m/s^2 = 50 ms
  bool starved = false;
  for (const auto& e : events(sut)) {
    starved = starved || (e.kind == tau::loop::EventKind::kStreamEnded &&
                          std::string(e.text).find("starved") != std::string::npos);
  }
  EXPECT_TRUE(starved);
  EXPECT_LE(bus.max_step, config.max_joint_speed_rad_s * 1e-3);
}

// Issue 24: a guest stalled for 1.5 s mid-stream (the loop and the cell both stop, then the
// cell sends its overdue points at once). The stream plays on, later by the stall less the
// catch-up, with no setpoint step above the catch-up's; a ring too small for that ends the
// stream in a controlled stop with the reason. A cell late by less than the delay is no
// fault at all.
TEST_F(ControllerTest, AStreamSurvivesAStallItsRingHoldsAndEndsSafelyWhenItCannot) {
  auto stream_through_a_stall = [&](int buffer_points, double max_rate_hz, double late_cell_s,
                                    double stall_s, std::string& ended) {
    FakeBus bus(joints_at(home_tcp()));
    ControllerConfig config;
    config.period_s = 0.004;
    config.stream_delay_s = 1.0;
    config.stream_max_rate_hz = max_rate_hz;
    config.stream_buffer_points = buffer_points;
    Controller sut(geometry_, nullptr, config);
    constexpr std::int64_t kPeriod = 4'000'000;
    auto cycle = [&](std::int64_t late_ns = 0) {
      now_ += kPeriod + late_ns;
      sut.step(now_, bus);
    };
    const auto start = send(sut, CommandKind::kEnable);
    for (int i = 0; i < 10; ++i) cycle();
    EXPECT_TRUE(reply_of(sut, start).accepted);
    const auto stream = send(sut, CommandKind::kStreamStart);
    cycle();
    EXPECT_TRUE(reply_of(sut, stream).accepted);
    // 8 s of a 2 cm/s line in +y at 50 points/s (every 5th cycle).
    const Vec3 p0 = home_tcp();
    double worst_step = 0.0;
    auto push = [&](int k) {
      const double t = 0.02 * k;
      const Vec3 p = p0 + Vec3(0.0, 0.02 * t, 0.0);
      EXPECT_TRUE(sut.setpoints().try_push({kClient, t, {p.x(), p.y(), p.z()}}));
    };
    int k = 0;
    for (int c = 0; c < 2000; ++c) {
      const auto before = bus.last.theta_rad;
      if (c == 500 && late_cell_s > 0.0) {  // the cell alone is late: its points come at once
        const int late_points = static_cast<int>(late_cell_s / 0.02);
        for (int i = 0; i < static_cast<int>(late_cell_s / 0.004); ++i) cycle();
        for (int i = 0; i < late_points; ++i) push(k++);
      }
      if (c == 1000 && stall_s > 0.0) {  // the whole guest stops: the loop and the cell
        cycle(static_cast<std::int64_t>(stall_s * 1e9));
        for (int i = 0; i < static_cast<int>(stall_s / 0.02); ++i) push(k++);
      }
      if (c % 5 == 0 && k <= 400) push(k++);
      cycle();
      if (sut.mode() != Mode::kStreaming) break;
      for (int i = 0; i < 3; ++i) worst_step = std::max(worst_step, std::abs(bus.last.theta_rad[i] - before[i]));
    }
    ended.clear();
    for (const auto& e : events(sut)) {
      if (e.kind == tau::loop::EventKind::kStreamEnded) ended = e.text;
    }
    for (int c = 0; c < 1000 && sut.mode() != Mode::kHolding; ++c) cycle();
    EXPECT_EQ(sut.mode(), Mode::kHolding) << sut.last_snapshot().fault_text;
    return worst_step;
  };
  std::string ended;
  // The ring sized for 250 points/s (377 points) holds the 1.5 s stall at 50 points/s.
  const double step = stream_through_a_stall(0, 250.0, 0.0, 1.5, ended);
  EXPECT_EQ(ended, "");  // still streaming at the end of the loop above: no stream event
  // 2 cm/s: 80 µm of TCP per 4 ms cycle; the stall makes up one more cycle, never the 1.5 s.
  const double one_cycle_rad = 0.02 * 0.004 / 0.3;  // at about 0.3 m from the joint axes
  EXPECT_LT(step, 3 * one_cycle_rad);
  // A cell 0.6 s late (within the 1 s delay): no fault, no stream end.
  (void)stream_through_a_stall(0, 250.0, 0.6, 0.0, ended);
  EXPECT_EQ(ended, "");
  // A ring sized for 50 points/s (77 points) cannot hold 1.5 s more: a controlled stop.
  (void)stream_through_a_stall(77, 50.0, 0.0, 1.5, ended);
  EXPECT_EQ(ended, "stream ended: more setpoints than it buffers");
}

TEST_F(ControllerTest, ABadStreamedSetpointEndsTheStreamWithAStop) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  send(sut, CommandKind::kStreamStart);
  run(sut, bus, 1);
  const Vec3 p = home_tcp();
  ASSERT_TRUE(sut.setpoints().try_push({kClient, 0.0, {p.x(), p.y(), p.z()}}));
  run(sut, bus, 10);
  // 10 cm in 10 ms: 10 m/s, far above the path limit.
  ASSERT_TRUE(sut.setpoints().try_push({kClient, 0.01, {p.x(), p.y() + 0.1, p.z()}}));
  run(sut, bus, 1);
  EXPECT_NE(sut.mode(), Mode::kStreaming);
  run(sut, bus, 100);
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_LT((tcp_sent(bus) - p).norm(), 1e-9);  // it never went there
}

TEST_F(ControllerTest, SpeedOverrideSlowsPausesAndResumesAMove) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  const Vec3 goal(1.35, 0.3, 0.0);
  const auto seq = send(sut, CommandKind::kMoveTo, goal, 0.2);
  run(sut, bus, 400);  // cruising at 0.2 m/s
  const auto speed_now = [&] {
    const Vec3 a = tcp_sent(bus);
    run(sut, bus, 1);
    return (tcp_sent(bus) - a).norm() / config.period_s;
  };
  EXPECT_NEAR(speed_now(), 0.2, 1e-6);
  Command ov;
  ov.kind = CommandKind::kSetOverride;
  ov.fraction = 0.5;
  send(sut, ov);
  run(sut, bus, 400);  // the factor ramps at 2/s: there after 0.25 s
  EXPECT_NEAR(speed_now(), 0.1, 1e-6);
  EXPECT_NEAR(sut.last_snapshot().speed_override, 0.5, 1e-12);
  ov.fraction = 0.0;
  send(sut, ov);
  run(sut, bus, 400);
  EXPECT_LT(speed_now(), 1e-12);  // paused on the path
  EXPECT_EQ(sut.mode(), Mode::kMoving);
  ov.fraction = 1.0;
  send(sut, ov);
  int cycles = 0;
  while (sut.mode() == Mode::kMoving && cycles < 20000) {
    run(sut, bus, 1);
    ++cycles;
  }
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveDone, seq));
  EXPECT_LT((tcp_sent(bus) - goal).norm(), 1e-9);
  ov.fraction = 1.5;
  const auto bad = send(sut, ov);
  run(sut, bus, 1);
  EXPECT_FALSE(reply_of(sut, bad).accepted);
}

TEST_F(ControllerTest, ALostCellLinkStopsTheRobotItWasMoving) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  const auto seq = send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.3, 0.0), 0.2);
  run(sut, bus, 300);
  Command lost;
  lost.kind = CommandKind::kLinkLost;
  lost.client_id = kClient + 1;  // not the owner: nothing happens
  ASSERT_TRUE(sut.commands().try_push(lost));
  run(sut, bus, 1);
  EXPECT_EQ(sut.mode(), Mode::kMoving);
  lost.client_id = kClient;
  ASSERT_TRUE(sut.commands().try_push(lost));
  run(sut, bus, 1);
  EXPECT_EQ(sut.mode(), Mode::kStopping);
  run(sut, bus, 500);
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kLinkLost, seq));
  Reply r;
  while (sut.replies().try_pop(r)) EXPECT_NE(r.seq, 0U) << "a reply to the internal command";
}

// The TCP setpoints the drives get, cycle by cycle, keep to the path limits including the jerk
// (third differences of the commanded TCP), through a move and a STOP in the middle of it.
TEST_F(ControllerTest, SetpointsKeepTheAccelerationAndJerkLimitsThroughMoveAndStop) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.default_limits = {0.3, 1.0, 20.0};
  config.stop_decel_m_s2 = 0.8;  // the stop has its own limits, here below the move's
  config.stop_jerk_m_s3 = 16.0;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  std::vector<Vec3> tcp;
  const auto record = [&](int cycles) {
    for (int i = 0; i < cycles; ++i) {
      run(sut, bus, 1);
      const Vec3 theta(bus.last.theta_rad[0], bus.last.theta_rad[1], bus.last.theta_rad[2]);
      const auto fk = tau::kin::nominal_fk(geometry_, theta);
      ASSERT_EQ(fk.status, tau::kin::Status::kOk);
      tcp.push_back(fk.tcp_m);
    }
  };
  send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.4, 0.05));
  record(900);  // accelerates (0.35 s), cruises
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  const std::size_t stop_at = tcp.size();
  send(sut, CommandKind::kStop);
  record(600);
  ASSERT_EQ(sut.mode(), Mode::kHolding);
  const double dt = config.period_s;
  double stop_a = 0.0;
  double stop_j = 0.0;
  for (std::size_t k = stop_at + 3; k < tcp.size(); ++k) {
    stop_a = std::max(stop_a, (tcp[k] - 2 * tcp[k - 1] + tcp[k - 2]).norm() / (dt * dt));
    stop_j = std::max(
        stop_j, (tcp[k] - 3 * tcp[k - 1] + 3 * tcp[k - 2] - tcp[k - 3]).norm() / (dt * dt * dt));
  }
  EXPECT_LE(stop_a, 0.8 * 1.001);
  EXPECT_GT(stop_a, 0.75);  // the stop decelerated at its own limit
  EXPECT_LE(stop_j, 16.0 * 1.01);
  double max_v = 0.0;
  double max_a = 0.0;
  double max_j = 0.0;
  for (std::size_t k = 3; k < tcp.size(); ++k) {
    max_v = std::max(max_v, (tcp[k] - tcp[k - 1]).norm() / dt);
    max_a = std::max(max_a, (tcp[k] - 2 * tcp[k - 1] + tcp[k - 2]).norm() / (dt * dt));
    max_j = std::max(
        max_j, (tcp[k] - 3 * tcp[k - 1] + 3 * tcp[k - 2] - tcp[k - 3]).norm() / (dt * dt * dt));
  }
  EXPECT_NEAR(max_v, 0.3, 0.003);  // cruised at the limit
  EXPECT_LE(max_a, 1.0 * 1.001);
  EXPECT_GT(max_a, 0.95);         // and reached the acceleration limit
  EXPECT_LE(max_j, 20.0 * 1.01);  // the trapezoid (no jerk limit) shows 500 m/s³ here
  EXPECT_LT((tcp.back() - tcp[tcp.size() - 2]).norm(), 1e-12);  // at rest
}

TEST_F(ControllerTest, DisableWhileMovingStopsFirst) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.3, 0.0), 0.2);
  run(sut, bus, 500);
  send(sut, CommandKind::kDisable);
  run(sut, bus, 1);
  EXPECT_EQ(sut.mode(), Mode::kStopping);
  EXPECT_TRUE(bus.last.enable);
  run(sut, bus, 2000);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_FALSE(bus.last.enable);
}

// Issue 11, defect 1: a latched fault the drive refuses to reset, then its cause cleared: a
// second FAULT_RESET must send a new reset edge and recover, without a restart.
TEST_F(ControllerTest, ALatchedFaultIsClearedByASecondResetOnceItsCauseIsGone) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.fault_reset_timeout_s = 0.05;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  latch_drive_fault(sut, bus);
  run(sut, bus, 10);  // past the next snapshot
  EXPECT_EQ(sut.last_snapshot().fault_code, 0x8611U);
  EXPECT_STREQ(sut.last_snapshot().fault_text, "following error (EMCY 0x8611)");
  EXPECT_FALSE(bus.last.enable);
  auto seq = send(sut, CommandKind::kEnable);
  run(sut, bus, 1);
  EXPECT_FALSE(reply_of(sut, seq).accepted);
  // Count the reset edges the bus is asked for.
  int edges = 0;
  const auto run_counting = [&](int cycles) {
    for (int i = 0; i < cycles; ++i) {
      run(sut, bus, 1);
      if (bus.last.fault_reset) ++edges;
    }
  };
  seq = send(sut, CommandKind::kFaultReset);
  run_counting(30);
  Reply none;
  EXPECT_FALSE(sut.replies().try_pop(none)) << "answered before the outcome was known";
  run_counting(40);  // past the reset timeout
  Reply r = reply_of(sut, seq);
  EXPECT_FALSE(r.accepted);
  EXPECT_STREQ(r.reason, "the fault is still present after the reset; clear its cause");
  EXPECT_EQ(r.fault_code, 0x8611U);  // the cause present now, for the cell to read
  EXPECT_STREQ(r.fault_text, "following error (EMCY 0x8611)");
  EXPECT_EQ(sut.mode(), Mode::kFault);
  EXPECT_EQ(edges, 1);
  bus.clear_on_reset = true;  // the cause is gone now
  run_counting(20);
  EXPECT_EQ(sut.mode(), Mode::kFault);  // no reset without a command
  seq = send(sut, CommandKind::kFaultReset);
  run_counting(5);
  EXPECT_EQ(edges, 2);
  EXPECT_TRUE(reply_of(sut, seq).accepted);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kFaultCleared, seq));
  enable(sut, bus);
}

// Issue 24: a reset that configures a drive again (it lost the master's heartbeat on a starved
// host, say) is answered when that is done and the fault is gone, however long the SDO
// configuration took; the reset timeout runs from there.
TEST_F(ControllerTest, AResetWaitsForTheDrivesReconfigurationBeforeItsOutcome) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.fault_reset_timeout_s = 0.05;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  latch_drive_fault(sut, bus);
  const auto seq = send(sut, CommandKind::kFaultReset);
  bus.recovering = true;
  run(sut, bus, 500);  // 0.5 s of reconfiguration: ten reset timeouts
  Reply none;
  EXPECT_FALSE(sut.replies().try_pop(none)) << "answered while the drive was still configured";
  bus.recovering = false;
  bus.fault = false;  // configured and Operational again: the cause is gone
  run(sut, bus, 5);
  EXPECT_TRUE(reply_of(sut, seq).accepted);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
}

// ---- safe torque off --------------------------------------------------------------------------

TEST_F(ControllerTest, EnableIsRefusedNamingTheDriveInStoAndWorksOnceItIsReleased) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  bus.sto_mask = 0b110;  // drives 2 and 3
  run(sut, bus, 3);
  EXPECT_EQ(sut.mode(), Mode::kDisabled) << "STO while disabled is no fault";
  auto seq = send(sut, CommandKind::kEnable);
  run(sut, bus, 1);
  const Reply refused = reply_of(sut, seq);
  EXPECT_FALSE(refused.accepted);
  EXPECT_STREQ(refused.reason, "drive 2: safe torque off (STO) is active");
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  bus.sto_mask = 0b100;
  run(sut, bus, 1);
  seq = send(sut, CommandKind::kEnable);
  run(sut, bus, 1);
  EXPECT_STREQ(reply_of(sut, seq).reason, "drive 3: safe torque off (STO) is active");
  bus.sto_mask = 0;  // released: no restart, no reset needed
  run(sut, bus, 1);
  enable(sut, bus);
}

TEST_F(ControllerTest, StoWhileMovingIsACategory0StopNamedStoThenResetAndEnableAgain) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  const auto move = send(sut, CommandKind::kMoveTo, Vec3(1.25, 0.3, -0.15), 0.5);
  run(sut, bus, 50);
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  bus.sto_mask = 0b001;
  bus.enabled = false;  // the drive dropped out of Operation enabled with its STO
  run(sut, bus, 1);
  EXPECT_EQ(sut.mode(), Mode::kFault);
  EXPECT_TRUE(bus.last.power_off) << "power removed at once";
  EXPECT_FALSE(bus.last.enable);
  bool fault_event = false;
  for (const auto& e : events(sut)) {
    if (e.kind == tau::loop::EventKind::kFault) {
      fault_event = true;
      EXPECT_EQ(e.code, tau::loop::kFaultSafeTorqueOff);
      EXPECT_STREQ(e.text, "drive 1: safe torque off (STO) is active");
    }
  }
  EXPECT_TRUE(fault_event);
  EXPECT_TRUE(saw_event(sut, tau::loop::EventKind::kMoveCancelled, move));
  run(sut, bus, 20);
  EXPECT_TRUE(bus.last.power_off) << "kept off while the fault is latched";
  // Released: FAULT_RESET, then ENABLE, without restarting anything.
  bus.sto_mask = 0;
  auto seq = send(sut, CommandKind::kFaultReset);
  run(sut, bus, 5);
  EXPECT_TRUE(reply_of(sut, seq).accepted);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_FALSE(bus.last.power_off);
  enable(sut, bus);
}

TEST_F(ControllerTest, StoWhileEnablingIsTheStoFaultNotAnEnableTimeout) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  send(sut, CommandKind::kEnable);
  run(sut, bus, 1);
  ASSERT_EQ(sut.mode(), Mode::kEnabling);
  bus.sto_mask = 0b010;
  run(sut, bus, 1);
  EXPECT_EQ(sut.mode(), Mode::kFault);
  bool named = false;
  for (const auto& e : events(sut)) {
    named = named ||
            (e.kind == tau::loop::EventKind::kFault && e.code == tau::loop::kFaultSafeTorqueOff);
  }
  EXPECT_TRUE(named);
}

TEST_F(ControllerTest, LostFeedbackAndFollowingErrorAreFaults) {
  {
    FakeBus bus(joints_at(home_tcp()));
    ControllerConfig config;
    config.feedback_loss_cycles = 4;
    Controller sut(geometry_, nullptr, config);
    enable(sut, bus);
    bus.silent = true;
    run(sut, bus, 3);
    EXPECT_EQ(sut.mode(), Mode::kHolding);
    run(sut, bus, 1);
    EXPECT_EQ(sut.mode(), Mode::kFault);
    run(sut, bus, 10);
    EXPECT_EQ(sut.last_snapshot().fault_code, tau::loop::kFaultFeedbackLost);
    EXPECT_TRUE(bus.last.power_off) << "a fault is a category 0 stop: power off at once";
  }
  {
    FakeBus bus(joints_at(home_tcp()));
    Controller sut(geometry_, nullptr, ControllerConfig{});
    enable(sut, bus);
    bus.offset = 0.03;  // the drive is 30 mrad away from its setpoint (window 20 mrad)
    run(sut, bus, 10);
    EXPECT_EQ(sut.mode(), Mode::kFault);
    EXPECT_EQ(sut.last_snapshot().fault_code, tau::loop::kFaultFollowingError);
  }
}

// A zero offset wrong by more than the loop tolerates (issue 28 item 5): the drives report
// joints no motion could have left the robot at; ENABLE is refused with them, nothing enabled.
TEST_F(ControllerTest, EnableIsRefusedWithTheActualJointsWhenAZeroOffsetIsWrong) {
  const Vec3 home = joints_at(home_tcp());
  constexpr double kDeg = std::numbers::pi / 180.0;
  struct Case {
    Vec3 actual;
    const char* reason;
  };
  const Case cases[] = {
      // arm 2 read 40 deg off: theta2 - theta1 beyond the relative limit (25 deg)
      {home + Vec3(0.0, 40.0 * kDeg, 0.0),
       "actual joints outside the joint limits: check [drives] zero_offset_counts"},
      // every arm 175 deg off: beyond the absolute limit (170 deg)
      {home + Vec3::Constant(175.0 * kDeg),
       "actual joints outside the joint limits: check [drives] zero_offset_counts"},
      // every arm 160 deg off: within the limits, but the TCP at azimuth 160 deg (max 150)
      {home + Vec3::Constant(160.0 * kDeg),
       "actual TCP outside the workspace: check [drives] zero_offset_counts"},
  };
  for (const Case& c : cases) {
    FakeBus bus(c.actual);
    Controller sut(geometry_, nullptr, ControllerConfig{});
    run(sut, bus, 3);
    const auto seq = send(sut, CommandKind::kEnable);
    run(sut, bus, 10);
    const Reply r = reply_of(sut, seq);
    EXPECT_FALSE(r.accepted);
    EXPECT_STREQ(r.reason, c.reason);
    ASSERT_TRUE(r.has_joints);
    for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(r.joint_actual_rad[i], c.actual[i]);
    EXPECT_EQ(sut.mode(), Mode::kDisabled);
    EXPECT_FALSE(bus.last.enable);
    EXPECT_FALSE(bus.enabled);
    // The offset corrected (the controller restarted): the same robot enables.
    bus.actual = home;
    run(sut, bus, 1);
    enable(sut, bus);
  }
}

// Every pose a motion may end at passes: at the edge of the limits and of the workspace, with
// the actual joints a following window's worth away from where the motion ended.
TEST_F(ControllerTest, EnableAcceptsPosesAtTheEdgeOfTheLimitsAndTheWorkspace) {
  const tau::kin::Workspace& ws = geometry_.workspace;
  const double w = ControllerConfig{}.following_window_rad * 0.9;
  const Vec3 edges[] = {
      joints_at(Vec3(ws.radius_max_m, 0.0, 0.0)) + Vec3(w, -w, w),
      joints_at(Vec3(ws.radius_min_m, 0.0, ws.z_max_m)) + Vec3(-w, w, -w),
      joints_at(
          tau::kin::Workspace::to_cartesian(ws.radius_max_m, ws.azimuth_max_rad, ws.z_min_m)) +
          Vec3::Constant(w),
  };
  for (const Vec3& theta : edges) {
    FakeBus bus(theta);
    Controller sut(geometry_, nullptr, ControllerConfig{});
    run(sut, bus, 3);
    enable(sut, bus);
  }
}

// ENABLE before the drives' first valid feedback cannot check it: the drives are not asked to
// enable until the feedback is valid and passes, and a wrong offset then is a fault.
TEST_F(ControllerTest, AWrongOffsetSeenOnlyWhileEnablingIsAFault) {
  FakeBus bus(joints_at(home_tcp()) + Vec3(0.0, 0.7, 0.0));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  bus.silent = true;
  run(sut, bus, 2);
  const auto seq = send(sut, CommandKind::kEnable);
  run(sut, bus, 1);
  EXPECT_TRUE(reply_of(sut, seq).accepted);
  run(sut, bus, 1);  // 4 cycles without feedback (a fault at 5)
  EXPECT_EQ(sut.mode(), Mode::kEnabling);
  EXPECT_FALSE(bus.last.enable) << "no power before the joints are known";
  bus.silent = false;
  run(sut, bus, 1);
  EXPECT_FALSE(bus.enabled);
  run(sut, bus, 10);
  EXPECT_FALSE(bus.enabled);
  EXPECT_EQ(sut.mode(), Mode::kFault);
  EXPECT_EQ(sut.last_snapshot().fault_code, tau::loop::kFaultIkFailed);
  EXPECT_STREQ(sut.last_snapshot().fault_text,
               "actual joints outside the joint limits: check [drives] zero_offset_counts");
  EXPECT_FALSE(bus.last.enable);
}

TEST_F(ControllerTest, EnableTimesOutWhenDrivesNeverEnable) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.enable_timeout_s = 0.05;
  Controller sut(geometry_, nullptr, config);
  bus.silent = false;
  bus.clear_on_reset = true;
  bus.fault = false;
  // A drive that never reports enabled: keep resetting its counter.
  send(sut, CommandKind::kEnable);
  for (int i = 0; i < 60; ++i) {
    bus.enable_counter = -1000;
    run(sut, bus, 1);
  }
  EXPECT_EQ(sut.mode(), Mode::kFault);
  EXPECT_EQ(sut.last_snapshot().fault_code, tau::loop::kFaultEnableTimeout);
}

TEST_F(ControllerTest, CompensatedMovePutsTheRealRobotOnTheGoal) {
  tau::kin::Geometry real = geometry_;
  real.add_error("link1.L", 0.001);
  real.add_error("arm2.off", 0.0005);
  real.add_error("link4.uy", -0.0007);
  // A table over a small box around the move (the full-workspace table is tested in
  // tests/comp).
  tau::comp::GridSpec spec;
  spec.r_min_m = 1.30;
  spec.r_max_m = 1.36;
  spec.phi_min_rad = -0.05;
  spec.phi_max_rad = 0.10;
  spec.z_min_m = -0.04;
  spec.z_max_m = 0.04;
  spec.spacing_m = 0.02;
  const tau::comp::Table table = tau::comp::Table::build(
      spec, tau::kin::geometry_hash(real),
      [&](const Eigen::Vector3d& x) { return tau::comp::exact_correction(real, x); });
  Vec3 theta0;
  ASSERT_EQ(tau::comp::compensated_ik(table, real, Vec3(1.33, 0.0, 0.0), theta0),
            tau::comp::CompStatus::kOk);
  FakeBus bus(theta0);
  Controller sut(real, &table, ControllerConfig{});
  enable(sut, bus);
  const Vec3 goal(1.34, 0.1, 0.03);
  move_to(sut, bus, goal, 0.3);
  ASSERT_EQ(sut.mode(), Mode::kHolding);
  const auto fk = tau::kin::full_fk(real, bus.actual);
  ASSERT_EQ(fk.status, tau::kin::Status::kOk);
  EXPECT_LT((fk.tcp_m - goal).norm(), 0.05e-6);  // the real robot's TCP, to 0.05 µm
  // Without compensation the same robot misses by about a millimetre.
  const auto fk_nominal = tau::kin::full_fk(real, tau::kin::nominal_ik(real, goal).theta_rad);
  EXPECT_GT((fk_nominal.tcp_m - goal).norm(), 100e-6);
  // A table for another geometry is refused.
  EXPECT_THROW(Controller(geometry_, &table, ControllerConfig{}), std::invalid_argument);
}

TEST_F(ControllerTest, RejectsBadConfiguration) {
  ControllerConfig c;
  c.period_s = 0.1;
  EXPECT_THROW(Controller(geometry_, nullptr, c), std::invalid_argument);
  c = ControllerConfig{};
  c.default_limits.max_speed_m_s = 2.0;  // above the maximum 1.0
  EXPECT_THROW(Controller(geometry_, nullptr, c), std::invalid_argument);
  c = ControllerConfig{};
  c.following_window_rad = 0.0;
  EXPECT_THROW(Controller(geometry_, nullptr, c), std::invalid_argument);
}

// A cell tells from a snapshot that it comes after its own command: per client the last seq the
// loop has taken (accepted or not), whatever other clients send; the most recent first, the
// least recent forgotten when more clients than kSnapshotClients command.
TEST_F(ControllerTest, TheSnapshotNamesEachClientsLastTakenCommand) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  const auto enable_seq = seq_;
  EXPECT_EQ(tau::loop::taken_seq(sut.last_snapshot(), kClient), enable_seq);
  // Another client with larger seqs (a later start): this client's entry stays its own.
  Command other;
  other.client_id = kClient + 1;
  other.kind = CommandKind::kStop;
  other.seq = 1'000'000;
  ASSERT_TRUE(sut.commands().try_push(other));
  const auto rejected = send(sut, CommandKind::kMoveTo, Vec3(9.0, 0.0, 0.0));  // unreachable
  run(sut, bus, 10);
  EXPECT_FALSE(reply_of(sut, rejected).accepted);
  const auto& s = sut.last_snapshot();
  EXPECT_EQ(tau::loop::taken_seq(s, kClient), rejected);  // a rejected command is taken too
  EXPECT_EQ(tau::loop::taken_seq(s, kClient + 1), 1'000'000U);
  EXPECT_EQ(s.taken[0].client_id, kClient);
  EXPECT_EQ(s.taken[1].client_id, kClient + 1);
  EXPECT_EQ(s.taken[2].client_id, 0U);
  EXPECT_EQ(tau::loop::taken_seq(s, kClient + 2), 0U);
  EXPECT_EQ(tau::loop::taken_seq(s, 0), 0U);
  // A command in the ring, not yet taken, is not named.
  const auto pending = send(sut, CommandKind::kStop);
  EXPECT_EQ(tau::loop::taken_seq(sut.last_snapshot(), kClient), rejected);
  run(sut, bus, 10);
  EXPECT_EQ(tau::loop::taken_seq(sut.last_snapshot(), kClient), pending);
  // kSnapshotClients other clients after it: kClient, the least recent, is forgotten; each
  // client once, the most recent first.
  for (std::uint32_t i = 0; i < tau::loop::kSnapshotClients; ++i) {
    other.client_id = 100 + i;
    other.seq = 7 + i;
    ASSERT_TRUE(sut.commands().try_push(other));
    run(sut, bus, 1);
  }
  run(sut, bus, 10);
  const auto& full = sut.last_snapshot();
  EXPECT_EQ(tau::loop::taken_seq(full, kClient), 0U);
  for (std::uint32_t i = 0; i < tau::loop::kSnapshotClients; ++i) {
    EXPECT_EQ(full.taken[i].client_id, 100 + tau::loop::kSnapshotClients - 1 - i);
    EXPECT_EQ(full.taken[i].seq, 7 + tau::loop::kSnapshotClients - 1 - i);
  }
}

TEST_F(ControllerTest, CyclesDoNotAllocate) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  send(sut, CommandKind::kEnable);
  send(sut, CommandKind::kMoveTo, Vec3(1.3, 0.2, 0.1), 0.5);  // rejected: still enabling
  tau::test::AllocationCounter counter;
  run(sut, bus, 10);
  Command c;
  c.client_id = kClient;
  c.seq = 99;
  c.kind = CommandKind::kMoveTo;
  c.target = {1.3, 0.2, 0.1};
  (void)sut.commands().try_push(c);
  c.seq = 100;
  c.target = {1.3, 0.0, 0.0};
  (void)sut.commands().try_push(c);  // queued
  run(sut, bus, 6000);  // both moves, then holding
  c.seq = 101;
  c.kind = CommandKind::kJog;
  c.target = {0.0, 0.05, 0.0};
  c.timeout_s = 0.2;
  (void)sut.commands().try_push(c);
  run(sut, bus, 600);  // jog, its timeout, holding
  c.seq = 102;
  c.kind = CommandKind::kStreamStart;
  (void)sut.commands().try_push(c);
  run(sut, bus, 1);
  const Vec3 p = tcp_sent(bus);
  for (int k = 0; k < 50; ++k) {
    (void)sut.setpoints().try_push({kClient, 0.01 * k, {p.x(), p.y() + 1e-4 * k, p.z()}});
    run(sut, bus, 10);
  }
  run(sut, bus, 300);  // starved: braked, holding
  c.seq = 103;
  c.kind = CommandKind::kDisable;
  (void)sut.commands().try_push(c);
  run(sut, bus, 10);
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_GT(sut.cycles(), 7000U);
}

}  // namespace

namespace {

// Issue 11, defect 2: the loop takes a command only when its reply has room, so a cell that
// does not read replies fast enough gets every one of them late, none lost; the commands wait
// in their ring (the middleware answers "busy" when that is full).
TEST_F(ControllerTest, NoReplyIsLostWhenTheReplyRingFills) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.snapshot_every = 1;
  Controller sut(geometry_, nullptr, config);
  std::size_t sent = 0;
  Command c;
  c.client_id = kClient;
  c.kind = CommandKind::kStop;
  // Nobody pops replies; push until the command ring refuses.
  for (int i = 0; i < 1000; ++i) {
    c.seq = ++seq_;
    if (!sut.commands().try_push(c)) break;
    ++sent;
    run(sut, bus, 1);
  }
  EXPECT_EQ(sut.last_snapshot().replies_dropped, 0U);
  EXPECT_GT(sent, tau::loop::ReplyRing::capacity());
  Reply r;
  std::size_t answered = 0;
  std::uint64_t last = 0;
  for (int round = 0; round < 100 && answered < sent; ++round) {
    while (sut.replies().try_pop(r)) {
      EXPECT_EQ(r.seq, last + 1) << "replies out of order or missing";
      last = r.seq;
      ++answered;
    }
    run(sut, bus, 1);
  }
  EXPECT_EQ(answered, sent);
  EXPECT_EQ(sut.last_snapshot().replies_dropped, 0U);
}

}  // namespace

// ---- stop categories (tau/loop/stops.hpp, README "Stop categories") ---------------------------
namespace {

using tau::loop::EventKind;
using tau::loop::StopCategory;
using tau::loop::StopCause;

class StopCategoryTest : public ControllerTest {
 protected:
  // The TCP speed of the setpoints over the next `cycles` cycles; `allocations` counts what the
  // loop allocated meanwhile.
  std::vector<double> speeds(Controller& sut, FakeBus& bus, int cycles,
                             std::size_t* allocations = nullptr) {
    std::vector<double> out;
    out.reserve(static_cast<std::size_t>(cycles));
    tau::test::AllocationCounter counter;
    Vec3 before = tcp_sent(bus);
    for (int i = 0; i < cycles; ++i) {
      run(sut, bus, 1);
      const Vec3 now = tcp_sent(bus);
      out.push_back((now - before).norm() / (kPeriodNs * 1e-9));
      before = now;
    }
    if (allocations != nullptr) *allocations = counter.count();
    return out;
  }
  const tau::loop::Event* last_event(Controller& sut, EventKind kind) {
    events(sut);
    for (auto it = events_.rbegin(); it != events_.rend(); ++it) {
      if (it->kind == kind) return &*it;
    }
    return nullptr;
  }
  void lose_link(Controller& sut) {
    Command lost;
    lost.kind = CommandKind::kLinkLost;
    lost.client_id = kClient;
    ASSERT_TRUE(sut.commands().try_push(lost));
  }
  // Moving at 0.2 m/s in the middle of a long move.
  void cruise(Controller& sut, FakeBus& bus) {
    enable(sut, bus);
    send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.3, 0.0), 0.2);
    run(sut, bus, 500);
    ASSERT_EQ(sut.mode(), Mode::kMoving);
    ASSERT_EQ(sut.last_snapshot().stop_category, tau::loop::kNoStop);
  }
  // The speeds slow down to rest without a jump: a controlled stop on the path.
  static void expect_decelerating(const std::vector<double>& v) {
    ASSERT_GT(v.size(), 20U);
    EXPECT_GT(v.front(), 0.15) << "still at speed when the stop began";
    EXPECT_LT(v.back(), 1e-6) << "at rest in the end";
    // 2 m/s² (the stop deceleration) at 1 kHz: at most 2 mm/s less per cycle, plus rounding.
    for (std::size_t i = 1; i < v.size(); ++i) EXPECT_LT(v[i - 1] - v[i], 0.0025) << i;
  }
};

TEST(StopTable, KeysAreUniqueAndTheConfigurableOnesAreChecked) {
  for (std::size_t i = 0; i < tau::loop::kStopRules.size(); ++i) {
    for (std::size_t j = i + 1; j < tau::loop::kStopRules.size(); ++j) {
      EXPECT_STRNE(tau::loop::kStopRules[i].key, tau::loop::kStopRules[j].key);
    }
    StopCause found{};
    ASSERT_TRUE(tau::loop::find_stop_cause(tau::loop::kStopRules[i].key, found));
    EXPECT_EQ(found, tau::loop::kStopRules[i].cause);
  }
  StopCause none{};
  EXPECT_FALSE(tau::loop::find_stop_cause("heartbeat", none));
  tau::loop::StopCategories stops;
  EXPECT_NO_THROW(tau::loop::validate(stops));
  stops.set(StopCause::kLinkLost, StopCategory::k1);
  stops.set(StopCause::kOverrunBurst, StopCategory::k0);
  EXPECT_NO_THROW(tau::loop::validate(stops));
  try {
    stops.set(StopCause::kDriveFault, StopCategory::k2);
    tau::loop::validate(stops);
    ADD_FAILURE() << "a drive fault set to category 2 was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "[stops] drive_fault = 2: must be 0 (a drive in fault has no power stage the "
                 "path could rely on)");
  }
  stops = {};
  stops.set(StopCause::kLinkLost, StopCategory::k0);
  EXPECT_THROW(tau::loop::validate(stops), std::invalid_argument) << "link loss: 1 or 2";
  stops = {};
  stops.set(StopCause::kStop, StopCategory::k1);
  EXPECT_THROW(tau::loop::validate(stops), std::invalid_argument) << "STOP holds: 2 only";
}

TEST_F(StopCategoryTest, AFaultIsCategory0PowerOffAtOnceWithoutAPath) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  cruise(sut, bus);
  const auto theta_before = bus.last.theta_rad;
  bus.fault = true;
  run(sut, bus, 1);
  EXPECT_EQ(sut.mode(), Mode::kFault);
  EXPECT_TRUE(bus.last.power_off) << "Disable voltage in the cycle the fault came";
  EXPECT_FALSE(bus.last.enable);
  // No stopping path: the setpoint is the drives' actual position, not a step further on.
  const Vec3 moved = Vec3(bus.last.theta_rad[0], bus.last.theta_rad[1], bus.last.theta_rad[2]) -
                     Vec3(theta_before[0], theta_before[1], theta_before[2]);
  EXPECT_LT(moved.norm(), 1e-12);
  run(sut, bus, 10);
  EXPECT_EQ(sut.last_snapshot().stop_category, 0);
  const tau::loop::Event* fault = last_event(sut, EventKind::kFault);
  ASSERT_NE(fault, nullptr);
  EXPECT_EQ(fault->stop_category, 0);
}

TEST_F(StopCategoryTest, ALostLinkIsCategory2ByDefaultAnd1WhenConfigured) {
  for (const StopCategory category : {StopCategory::k2, StopCategory::k1}) {
    SCOPED_TRACE(static_cast<int>(category));
    FakeBus bus(joints_at(home_tcp()));
    ControllerConfig config;
    if (category == StopCategory::k1) config.stops.set(StopCause::kLinkLost, category);
    Controller sut(geometry_, nullptr, config);
    events_.clear();
    cruise(sut, bus);
    lose_link(sut);
    std::size_t allocations = 1;
    const std::vector<double> v = speeds(sut, bus, 400, &allocations);
    EXPECT_EQ(allocations, 0U) << "the stop allocated";
    expect_decelerating(v);
    const tau::loop::Event* lost = last_event(sut, EventKind::kLinkLost);
    ASSERT_NE(lost, nullptr);
    EXPECT_EQ(lost->stop_category, static_cast<int>(category));
    EXPECT_EQ(sut.last_snapshot().stop_category, static_cast<int>(category));
    if (category == StopCategory::k2) {
      EXPECT_EQ(sut.mode(), Mode::kHolding);
      EXPECT_TRUE(bus.last.enable) << "power kept";
    } else {
      EXPECT_EQ(sut.mode(), Mode::kDisabled);
      EXPECT_FALSE(bus.last.enable) << "power removed once at rest";
      EXPECT_FALSE(bus.last.power_off) << "by the normal way down, not Disable voltage";
    }
  }
}

TEST_F(StopCategoryTest, ShutdownStopsOnThePathThenRemovesPower) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  cruise(sut, bus);
  Command c;  // client 0: the service's own
  c.kind = CommandKind::kShutdown;
  ASSERT_TRUE(sut.commands().try_push(c));
  expect_decelerating(speeds(sut, bus, 400));
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  const tau::loop::Event* stop = last_event(sut, EventKind::kStop);
  ASSERT_NE(stop, nullptr);
  EXPECT_EQ(stop->stop_category, 1);
  Reply r;
  while (sut.replies().try_pop(r)) EXPECT_NE(r.seq, 0U) << "a reply to the service's own command";
  // From a client (a faulty mapping could make one) it is refused, with its reply.
  c.client_id = kClient;
  const auto seq = send(sut, c);
  run(sut, bus, 1);
  const Reply refused = reply_of(sut, seq);
  EXPECT_FALSE(refused.accepted);
  EXPECT_STREQ(refused.reason, "not a cell command: the service's own stop");
}

TEST_F(StopCategoryTest, StopHoldsDisableRemovesPowerAndANewMoveClearsTheCategory) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  cruise(sut, bus);
  send(sut, CommandKind::kStop);
  expect_decelerating(speeds(sut, bus, 400));
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  EXPECT_EQ(sut.last_snapshot().stop_category, 2);
  send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.0, 0.05), 0.2);
  run(sut, bus, 10);
  EXPECT_EQ(sut.last_snapshot().stop_category, tau::loop::kNoStop);
  send(sut, CommandKind::kDisable);
  run(sut, bus, 2000);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_EQ(sut.last_snapshot().stop_category, 1);
}

TEST_F(StopCategoryTest, AnOverrunBurstStopsWithItsCategoryAndNotBelowTheThreshold) {
  // Cycles of 2 periods are late (1.5 periods is the mark); overrun_burst of them in 64 stop.
  const auto late_cycles = [&](Controller& sut, FakeBus& bus, int n) {
    for (int i = 0; i < n; ++i) {
      now_ += 2 * kPeriodNs;
      sut.step(now_, bus);
    }
  };
  {
    FakeBus bus(joints_at(home_tcp()));
    ControllerConfig config;
    config.overrun_burst = 4;
    Controller sut(geometry_, nullptr, config);
    cruise(sut, bus);
    late_cycles(sut, bus, 3);
    run(sut, bus, 70);  // three late ones, then they age out of the 64
    late_cycles(sut, bus, 3);
    EXPECT_EQ(sut.mode(), Mode::kMoving) << "3 of 64 late: below the burst";
    late_cycles(sut, bus, 1);
    EXPECT_EQ(sut.mode(), Mode::kStopping) << "4 of 64: a burst";
    run(sut, bus, 1000);
    EXPECT_EQ(sut.mode(), Mode::kDisabled) << "category 1 by default: power off at rest";
    const tau::loop::Event* stop = last_event(sut, EventKind::kStop);
    ASSERT_NE(stop, nullptr);
    EXPECT_EQ(stop->stop_category, 1);
  }
  {
    FakeBus bus(joints_at(home_tcp()));
    ControllerConfig config;
    config.overrun_burst = 4;
    config.stops.set(StopCause::kOverrunBurst, StopCategory::k0);
    Controller sut(geometry_, nullptr, config);
    cruise(sut, bus);
    late_cycles(sut, bus, 4);
    EXPECT_EQ(sut.mode(), Mode::kFault);
    EXPECT_TRUE(bus.last.power_off);
    run(sut, bus, 10);
    EXPECT_EQ(sut.last_snapshot().fault_code, tau::loop::kFaultOverrunBurst);
  }
  {
    FakeBus bus(joints_at(home_tcp()));
    ControllerConfig config;
    config.overrun_burst = 0;  // not supervised
    Controller sut(geometry_, nullptr, config);
    cruise(sut, bus);
    late_cycles(sut, bus, 64);
    EXPECT_EQ(sut.mode(), Mode::kMoving);
  }
}

TEST_F(StopCategoryTest, AStarvedStreamBrakesAndWithCategory1RemovesPower) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.stops.set(StopCause::kStaleStream, StopCategory::k1);
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  send(sut, CommandKind::kStreamStart);
  run(sut, bus, 1);
  const Vec3 p = tcp_sent(bus);
  for (int k = 0; k < 50; ++k) {
    ASSERT_TRUE(sut.setpoints().try_push({kClient, 0.01 * k, {p.x(), p.y() + 1e-3 * k, p.z()}}));
    run(sut, bus, 10);
  }
  run(sut, bus, 600);  // no more points: starved, braked
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  const tau::loop::Event* ended = last_event(sut, EventKind::kStreamEnded);
  ASSERT_NE(ended, nullptr);
  EXPECT_EQ(ended->stop_category, 1);
}

}  // namespace
