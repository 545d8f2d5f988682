#include "tau/loop/command_checks.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "tau/kin/nominal.hpp"

namespace {

using tau::loop::Command;
using tau::loop::CommandKind;
using tau::loop::ControllerConfig;
using tau::loop::Move;
using tau::loop::Vec3;

class CommandChecks : public ::testing::Test {
 protected:
  const tau::kin::Geometry& g_ = tau::kin::reference_geometry();
  tau::loop::Arm arm_{g_, nullptr};
  ControllerConfig c_{};
  static Command move_to(const Vec3& target, double speed = 0.0, double accel = 0.0) {
    Command cmd;
    cmd.client_id = 3;
    cmd.seq = 42;
    cmd.kind = CommandKind::kMoveTo;
    cmd.target = {target.x(), target.y(), target.z()};
    cmd.max_speed = speed;
    cmd.max_accel = accel;
    return cmd;
  }
  static std::string text(const char* why) { return why == nullptr ? "ok" : why; }
};

TEST_F(CommandChecks, LimitsTakeTheDefaultsForZeroAndFillTheMove) {
  Move m;
  ASSERT_EQ(tau::loop::check_limits(c_, move_to(Vec3(1.4, 0.1, 0.0)), m), nullptr);
  EXPECT_EQ(m.client_id, 3U);
  EXPECT_EQ(m.seq, 42U);
  EXPECT_FALSE(m.joint_space);
  EXPECT_EQ(m.goal, Vec3(1.4, 0.1, 0.0));
  EXPECT_EQ(m.limits.max_speed_m_s, c_.default_limits.max_speed_m_s);
  EXPECT_EQ(m.limits.max_accel_m_s2, c_.default_limits.max_accel_m_s2);
  EXPECT_EQ(m.limits.max_jerk_m_s3, c_.default_limits.max_jerk_m_s3);
}

TEST_F(CommandChecks, LimitsRefuseOutOfRangeSpeedAndAcceleration) {
  Move m;
  const Vec3 p(1.4, 0.1, 0.0);
  EXPECT_EQ(text(tau::loop::check_limits(c_, move_to(p, -1.0), m)),
            "speed and acceleration must be finite and positive (0 = default)");
  EXPECT_EQ(text(tau::loop::check_limits(c_, move_to(p, std::nan("")), m)),
            "speed and acceleration must be finite and positive (0 = default)");
  EXPECT_EQ(text(tau::loop::check_limits(c_, move_to(p, c_.min_speed_m_s / 2), m)),
            "speed or acceleration below the configured minimum");
  EXPECT_EQ(text(tau::loop::check_limits(c_, move_to(p, 0.0, c_.max_limits.max_accel_m_s2 * 2), m)),
            "speed or acceleration above the configured maximum");
  Command joints = move_to(p, c_.max_joint_speed_rad_s * 1.01);
  joints.kind = CommandKind::kMoveJoints;
  EXPECT_EQ(text(tau::loop::check_limits(c_, joints, m)),
            "speed or acceleration above the configured maximum");
}

TEST_F(CommandChecks, PathRefusesTargetsOutsideTheWorkspaceAndPathsThroughTheColumn) {
  Move m;
  const Vec3 home(1.35, 0.0, 0.0);
  ASSERT_EQ(tau::loop::check_limits(c_, move_to(Vec3(1.45, 0.3, 0.1)), m), nullptr);
  EXPECT_EQ(tau::loop::check_path(c_, arm_, m, home), nullptr);
  m.goal = Vec3(g_.workspace.radius_max_m + 0.1, 0.0, 0.0);
  EXPECT_EQ(text(tau::loop::check_path(c_, arm_, m, home)), "target outside the workspace");
  m.goal = Vec3(std::nan(""), 0.0, 0.0);
  EXPECT_EQ(text(tau::loop::check_path(c_, arm_, m, home)), "target is not a finite position");
  // A chord between two reachable points near the inner radius passes inside it.
  const auto& w = g_.workspace;
  const double az = 0.9 * std::min(w.azimuth_max_rad, -w.azimuth_min_rad);
  const double r = w.radius_min_m * 1.02;
  ASSERT_LT(r * std::cos(az), w.radius_min_m);
  const double z = 0.5 * (w.z_min_m + w.z_max_m);
  m.goal = Vec3(r * std::cos(az), r * std::sin(az), z);
  EXPECT_EQ(text(tau::loop::check_path(c_, arm_, m, Vec3(r * std::cos(az), -r * std::sin(az), z))),
            "straight path leaves the workspace");
}

TEST_F(CommandChecks, PathRefusesAMoveLongerThanTheConfiguredMaximum) {
  c_.max_move_duration_s = 0.1;
  Move m;
  ASSERT_EQ(tau::loop::check_limits(c_, move_to(Vec3(1.45, 0.3, 0.1)), m), nullptr);
  EXPECT_EQ(text(tau::loop::check_path(c_, arm_, m, Vec3(1.35, 0.0, 0.0))),
            "move would take longer than the configured maximum duration");
}

TEST_F(CommandChecks, JointPathsStayOnTheBranchOfTheTcpMoves) {
  const Vec3 from = tau::kin::nominal_ik(g_, Vec3(1.35, 0.0, 0.0)).theta_rad;
  const Vec3 to = tau::kin::nominal_ik(g_, Vec3(1.4, 0.2, 0.05)).theta_rad;
  Command cmd = move_to(to);
  cmd.kind = CommandKind::kMoveJoints;
  Move m;
  ASSERT_EQ(tau::loop::check_limits(c_, cmd, m), nullptr);
  EXPECT_TRUE(m.joint_space);
  EXPECT_EQ(tau::loop::check_path(c_, arm_, m, from), nullptr);
  m.goal = Vec3(to.x() + 10.0, to.y(), to.z());
  EXPECT_EQ(text(tau::loop::check_path(c_, arm_, m, from)),
            "joint target outside the joint limits");
}

TEST_F(CommandChecks, JogAndOverride) {
  Command jog;
  jog.kind = CommandKind::kJog;
  jog.target = {0.1, 0.0, 0.0};
  jog.timeout_s = 0.5;
  EXPECT_EQ(tau::loop::check_jog(c_, jog), nullptr);
  jog.target = {c_.jog_max_speed_m_s * 2, 0.0, 0.0};
  EXPECT_EQ(text(tau::loop::check_jog(c_, jog)), "jog speed above the configured maximum");
  jog.target = {0.1, 0.0, 0.0};
  jog.timeout_s = c_.jog_max_timeout_s * 2;
  EXPECT_EQ(text(tau::loop::check_jog(c_, jog)),
            "jog timeout must be positive and at most the configured maximum");
  jog.timeout_s = std::nan("");
  EXPECT_EQ(text(tau::loop::check_jog(c_, jog)), "jog velocity and timeout must be finite");

  Command ov;
  ov.kind = CommandKind::kSetOverride;
  for (const double ok : {0.0, 0.5, 1.0}) {
    ov.fraction = ok;
    EXPECT_EQ(tau::loop::check_override(ov), nullptr) << ok;
  }
  for (const double bad : {-0.1, 1.1, std::nan("")}) {
    ov.fraction = bad;
    EXPECT_EQ(text(tau::loop::check_override(ov)), "speed override must be 0..1") << bad;
  }
}

}  // namespace
