// The control loop's logic against an in-process drive bus (pure logic; the CAN path is tested
// over vcan in tests/e2e).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "support/alloc_counter.hpp"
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
class FakeBus : public tau::loop::DriveBus {
 public:
  explicit FakeBus(const Vec3& theta0) : actual_(theta0) {}

  void read_feedback(std::int64_t now_ns, DriveFeedback& out) noexcept override {
    read_now_ns_ = now_ns;
    out.theta_rad = {actual_.x() + offset_, actual_.y(), actual_.z()};
    out.valid = !silent_;
    out.enabled = enabled_;
    out.fault = fault_;
    out.fault_code = fault_ ? 0x8611 : 0;
    out.fault_text = fault_ ? "following error (EMCY 0x8611)" : "";
    out.statusword = {static_cast<std::uint16_t>(enabled_ ? 0x1237 : 0x0250), 0, 0};
  }
  void write_request(std::int64_t now_ns, const DriveRequest& r) noexcept override {
    write_now_ns_ = now_ns;
    last_ = r;
    ++writes_;
    if (fault_) {
      if (r.fault_reset && clear_on_reset_) fault_ = false;
      enabled_ = false;
      enable_counter_ = 0;
      return;
    }
    if (r.enable && !r.quick_stop) {
      if (++enable_counter_ >= 3) enabled_ = true;
    } else {
      enabled_ = false;
      enable_counter_ = 0;
    }
    if (enabled_) {
      const Vec3 next(r.theta_rad[0], r.theta_rad[1], r.theta_rad[2]);
      max_step_ = std::max(max_step_, (next - actual_).cwiseAbs().maxCoeff());
      actual_ = next;
    }
  }

  Vec3 actual_;
  DriveRequest last_{};
  bool enabled_ = false;
  bool fault_ = false;
  bool silent_ = false;
  bool clear_on_reset_ = true;
  double offset_ = 0.0;
  int enable_counter_ = 0;
  int writes_ = 0;
  double max_step_ = 0.0;
  std::int64_t read_now_ns_ = 0;   ///< time handed to the last read_feedback()
  std::int64_t write_now_ns_ = 0;  ///< time handed to the last write_request()
};

class ControllerTest : public ::testing::Test {
 protected:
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
    c.seq = ++seq_;
    c.kind = kind;
    c.target_m = {target.x(), target.y(), target.z()};
    c.max_speed_m_s = speed;
    EXPECT_TRUE(sut.commands().try_push(c));
    return c.seq;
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
  EXPECT_EQ(bus.read_now_ns_, 1'234'000'000);
  EXPECT_EQ(bus.write_now_ns_, 1'234'000'000);
}

TEST_F(ControllerTest, EnablingHoldsTheActualPositionWithoutAJump) {
  const Vec3 theta0 = joints_at(Vec3(1.3, 0.2, -0.05));
  FakeBus bus(theta0);
  Controller sut(geometry_, nullptr, ControllerConfig{});
  run(sut, bus, 3);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_FALSE(bus.last_.enable);
  enable(sut, bus);
  EXPECT_TRUE(bus.last_.enable);
  EXPECT_EQ(bus.max_step_, 0.0);  // every setpoint equalled the actual position
  for (int i = 0; i < 3; ++i) EXPECT_EQ(bus.last_.theta_rad[i], theta0[i]);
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
  const auto fk = tau::kin::nominal_fk(geometry_, bus.actual_);
  ASSERT_EQ(fk.status, tau::kin::Status::kOk);
  EXPECT_LT((fk.tcp_m - goal).norm(), 1e-9);
  EXPECT_LE(bus.max_step_, config.max_joint_speed_rad_s * config.period_s * 1.5);
  // Holding keeps the last setpoint.
  const auto held = bus.last_.theta_rad;
  run(sut, bus, 50);
  EXPECT_EQ(bus.last_.theta_rad, held);
}

TEST_F(ControllerTest, AnOverrunDelaysThePathInsteadOfJumpingTheSetpoints) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.3, 0.0), 0.3);
  run(sut, bus, 300);  // cruising
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  const auto before = bus.last_.theta_rad;
  now_ += 80 * kPeriodNs;  // the loop was not scheduled for 80 ms
  run(sut, bus, 1);
  double step = 0.0;
  for (int i = 0; i < 3; ++i) step = std::max(step, std::abs(bus.last_.theta_rad[i] - before[i]));
  // One period of cruising at 0.3 m/s moves a joint by about 0.3 mrad: 80 periods would be ~18.
  EXPECT_LT(step, 0.5e-3);
  EXPECT_GT(step, 0.0);
  EXPECT_EQ(sut.mode(), Mode::kMoving);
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
      {Vec3(1.3, 0.0, 0.0), -1.0, "speed and acceleration must be finite and positive"},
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

TEST_F(ControllerTest, MoveWhileMovingIsRejectedAndStopEndsOnThePath) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  const Vec3 goal(1.35, 0.3, 0.0);
  send(sut, CommandKind::kMoveTo, goal, 0.2);
  run(sut, bus, 500);
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  auto seq = send(sut, CommandKind::kMoveTo, Vec3(1.3, 0, 0));
  run(sut, bus, 1);
  EXPECT_FALSE(reply_of(sut, seq).accepted);
  seq = send(sut, CommandKind::kStop);
  run(sut, bus, 1);
  EXPECT_TRUE(reply_of(sut, seq).accepted);
  EXPECT_EQ(sut.mode(), Mode::kStopping);
  run(sut, bus, 2000);
  EXPECT_EQ(sut.mode(), Mode::kHolding);
  const auto fk = tau::kin::nominal_fk(geometry_, bus.actual_);
  EXPECT_LT(fk.tcp_m.y(), goal.y() - 0.05);  // stopped well before the goal
  EXPECT_NEAR(fk.tcp_m.x(), 1.35, 1e-9);     // on the line
  EXPECT_NEAR(fk.tcp_m.z(), 0.0, 1e-9);
}

// The TCP setpoints the drives get, cycle by cycle, keep to the path limits including the jerk
// (third differences of the commanded TCP), through a move and a STOP in the middle of it.
TEST_F(ControllerTest, SetpointsKeepTheAccelerationAndJerkLimitsThroughMoveAndStop) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.default_limits = {0.3, 1.0, 20.0};
  Controller sut(geometry_, nullptr, config);
  enable(sut, bus);
  std::vector<Vec3> tcp;
  const auto record = [&](int cycles) {
    for (int i = 0; i < cycles; ++i) {
      run(sut, bus, 1);
      const Vec3 theta(bus.last_.theta_rad[0], bus.last_.theta_rad[1], bus.last_.theta_rad[2]);
      const auto fk = tau::kin::nominal_fk(geometry_, theta);
      ASSERT_EQ(fk.status, tau::kin::Status::kOk);
      tcp.push_back(fk.tcp_m);
    }
  };
  send(sut, CommandKind::kMoveTo, Vec3(1.35, 0.4, 0.05));
  record(900);  // accelerates (0.35 s), cruises
  ASSERT_EQ(sut.mode(), Mode::kMoving);
  send(sut, CommandKind::kStop);
  record(600);
  ASSERT_EQ(sut.mode(), Mode::kHolding);
  const double dt = config.period_s;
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
  EXPECT_TRUE(bus.last_.enable);
  run(sut, bus, 2000);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_FALSE(bus.last_.enable);
}

TEST_F(ControllerTest, DriveFaultLatchesUntilResetAndClears) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  enable(sut, bus);
  bus.fault_ = true;
  bus.clear_on_reset_ = false;
  run(sut, bus, 1);
  EXPECT_EQ(sut.mode(), Mode::kFault);
  run(sut, bus, 10);  // past the next snapshot
  EXPECT_EQ(sut.last_snapshot().fault_code, 0x8611U);
  EXPECT_STREQ(sut.last_snapshot().fault_text, "following error (EMCY 0x8611)");
  EXPECT_FALSE(bus.last_.enable);
  auto seq = send(sut, CommandKind::kEnable);
  run(sut, bus, 1);
  EXPECT_FALSE(reply_of(sut, seq).accepted);
  seq = send(sut, CommandKind::kFaultReset);
  run(sut, bus, 5);
  EXPECT_TRUE(reply_of(sut, seq).accepted);
  EXPECT_TRUE(bus.last_.fault_reset);
  EXPECT_EQ(sut.mode(), Mode::kFault);  // the drive has not cleared yet
  bus.clear_on_reset_ = true;
  run(sut, bus, 3);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  enable(sut, bus);
}

TEST_F(ControllerTest, LostFeedbackAndFollowingErrorAreFaults) {
  {
    FakeBus bus(joints_at(home_tcp()));
    ControllerConfig config;
    config.feedback_loss_cycles = 4;
    Controller sut(geometry_, nullptr, config);
    enable(sut, bus);
    bus.silent_ = true;
    run(sut, bus, 3);
    EXPECT_EQ(sut.mode(), Mode::kHolding);
    run(sut, bus, 1);
    EXPECT_EQ(sut.mode(), Mode::kFault);
    run(sut, bus, 10);
    EXPECT_EQ(sut.last_snapshot().fault_code, tau::loop::kFaultFeedbackLost);
    EXPECT_TRUE(bus.last_.quick_stop);
  }
  {
    FakeBus bus(joints_at(home_tcp()));
    Controller sut(geometry_, nullptr, ControllerConfig{});
    enable(sut, bus);
    bus.offset_ = 0.03;  // the drive is 30 mrad away from its setpoint (window 20 mrad)
    run(sut, bus, 10);
    EXPECT_EQ(sut.mode(), Mode::kFault);
    EXPECT_EQ(sut.last_snapshot().fault_code, tau::loop::kFaultFollowingError);
  }
}

TEST_F(ControllerTest, EnableTimesOutWhenDrivesNeverEnable) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.enable_timeout_s = 0.05;
  Controller sut(geometry_, nullptr, config);
  bus.silent_ = false;
  bus.clear_on_reset_ = true;
  bus.fault_ = false;
  // A drive that never reports enabled: keep resetting its counter.
  send(sut, CommandKind::kEnable);
  for (int i = 0; i < 60; ++i) {
    bus.enable_counter_ = -1000;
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
  const auto fk = tau::kin::full_fk(real, bus.actual_);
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

TEST_F(ControllerTest, CyclesDoNotAllocate) {
  FakeBus bus(joints_at(home_tcp()));
  Controller sut(geometry_, nullptr, ControllerConfig{});
  send(sut, CommandKind::kEnable);
  send(sut, CommandKind::kMoveTo, Vec3(1.3, 0.2, 0.1), 0.5);  // rejected: still enabling
  tau::test::AllocationCounter counter;
  run(sut, bus, 10);
  Command c;
  c.seq = 99;
  c.kind = CommandKind::kMoveTo;
  c.target_m = {1.3, 0.2, 0.1};
  (void)sut.commands().try_push(c);
  run(sut, bus, 3000);  // the whole move, then holding
  c.kind = CommandKind::kDisable;
  (void)sut.commands().try_push(c);
  run(sut, bus, 10);
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_EQ(sut.mode(), Mode::kDisabled);
  EXPECT_GT(sut.cycles(), 3000U);
}

}  // namespace

namespace {

// A reply the reply ring cannot take is counted and published with the state, never silently
// lost: the cell can tell that a command's answer went missing.
TEST_F(ControllerTest, DroppedRepliesAreCountedInTheState) {
  FakeBus bus(joints_at(home_tcp()));
  ControllerConfig config;
  config.snapshot_every = 1;
  Controller sut(geometry_, nullptr, config);
  const std::size_t capacity = tau::loop::ReplyRing::capacity();
  // Nobody pops replies: fill the ring, then two more commands are answered into a full ring.
  for (std::size_t i = 0; i < capacity + 2; ++i) {
    send(sut, CommandKind::kStop);  // rejected while disabled, but every command is answered
    run(sut, bus, 1);
  }
  EXPECT_EQ(sut.last_snapshot().replies_dropped, 2U);
  Reply r;
  std::size_t kept = 0;
  while (sut.replies().try_pop(r)) ++kept;
  EXPECT_EQ(kept, capacity);
}

}  // namespace
