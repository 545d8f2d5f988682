// The DDS <-> loop mapping of the middleware thread (pure; the DDS path itself is tested over
// Cyclone DDS loopback in tests/dds and tests/e2e).
#include "tau/service/middleware.hpp"

#include <gtest/gtest.h>

#include <cstring>

namespace {

using tau::loop::CommandKind;
using tau::loop::Mode;

TEST(Middleware, CommandsMapKindByKindAndUnknownKindsAreFlagged) {
  const struct {
    tau_msg_CommandKind idl;
    CommandKind loop;
  } kinds[] = {{tau_msg_COMMAND_ENABLE, CommandKind::kEnable},
               {tau_msg_COMMAND_DISABLE, CommandKind::kDisable},
               {tau_msg_COMMAND_MOVE_TO, CommandKind::kMoveTo},
               {tau_msg_COMMAND_STOP, CommandKind::kStop},
               {tau_msg_COMMAND_FAULT_RESET, CommandKind::kFaultReset}};
  for (const auto& k : kinds) {
    tau_msg_Command m{};
    m.seq = 42;
    m.kind = k.idl;
    m.target_m[0] = 1.2;
    m.target_m[2] = -0.1;
    m.max_speed_m_s = 0.3;
    m.max_accel_m_s2 = 2.0;
    bool known = false;
    const tau::loop::Command c = tau::service::to_loop(m, known);
    EXPECT_TRUE(known);
    EXPECT_EQ(c.kind, k.loop);
    EXPECT_EQ(c.seq, 42U);
    EXPECT_EQ(c.target_m[0], 1.2);
    EXPECT_EQ(c.target_m[2], -0.1);
    EXPECT_EQ(c.max_speed_m_s, 0.3);
    EXPECT_EQ(c.max_accel_m_s2, 2.0);
  }
  tau_msg_Command bad{};
  // A kind from a newer cell controller: a value this build's IDL does not name.
  const int unknown_kind = 17;
  static_assert(sizeof bad.kind == sizeof unknown_kind);
  std::memcpy(&bad.kind, &unknown_kind, sizeof unknown_kind);
  bool known = true;
  (void)tau::service::to_loop(bad, known);
  EXPECT_FALSE(known);
}

TEST(Middleware, StateCarriesModeTimingAndDroppedReplies) {
  tau::loop::Snapshot s;
  s.cycle = 1234;
  s.stamp_ns = 99;
  s.mode = Mode::kStopping;
  s.tcp_command_m = {1.0, 2.0, 3.0};
  s.joint_actual_rad = {0.1, 0.2, 0.3};
  s.statusword = {0x1237, 0x0637, 0x0250};
  s.fault_code = 0xF0000002;
  s.fault_text = "following error";
  s.last_command_seq = 7;
  s.replies_dropped = 3;
  const tau_msg_RobotState m = tau::service::to_dds(s, {5, 120000});
  EXPECT_EQ(m.cycle, 1234U);
  EXPECT_EQ(m.stamp_ns, 99);
  EXPECT_EQ(m.mode, tau_msg_MODE_STOPPING);
  EXPECT_EQ(m.tcp_command_m[2], 3.0);
  EXPECT_EQ(m.joint_actual_rad[1], 0.2);
  EXPECT_EQ(m.drive_state[1], 0x0637);
  EXPECT_EQ(m.fault_code, 0xF0000002U);
  EXPECT_STREQ(m.fault_text, "following error");
  EXPECT_EQ(m.last_command_seq, 7U);
  EXPECT_EQ(m.replies_dropped, 3U);
  EXPECT_EQ(m.overruns, 5U);
  EXPECT_EQ(m.max_latency_ns, 120000);
}

}  // namespace
