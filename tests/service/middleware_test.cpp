// The DDS <-> loop mapping of the middleware thread (pure; the DDS path itself is tested over
// Cyclone DDS loopback in tests/dds and tests/e2e).
#include "tau/service/middleware.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <numbers>

namespace {

using tau::loop::CommandKind;
using tau::loop::Mode;

TEST(Middleware, CommandsMapKindByKindAndUnknownKindsAreFlagged) {
  const struct {
    std::int32_t idl;
    CommandKind loop;
  } kinds[] = {{tau_msg_COMMAND_ENABLE, CommandKind::kEnable},
               {tau_msg_COMMAND_DISABLE, CommandKind::kDisable},
               {tau_msg_COMMAND_MOVE_TO, CommandKind::kMoveTo},
               {tau_msg_COMMAND_STOP, CommandKind::kStop},
               {tau_msg_COMMAND_FAULT_RESET, CommandKind::kFaultReset},
               {tau_msg_COMMAND_MOVE_JOINTS, CommandKind::kMoveJoints},
               {tau_msg_COMMAND_JOG, CommandKind::kJog},
               {tau_msg_COMMAND_STREAM_START, CommandKind::kStreamStart},
               {tau_msg_COMMAND_STREAM_STOP, CommandKind::kStreamStop},
               {tau_msg_COMMAND_SET_OVERRIDE, CommandKind::kSetOverride},
               {tau_msg_COMMAND_CANCEL, CommandKind::kCancel}};
  for (const auto& k : kinds) {
    tau_msg_Command m{};
    m.client_id = 7;
    m.seq = 42;
    m.kind = k.idl;
    m.target[0] = 1.2;
    m.target[2] = -0.1;
    m.max_speed = 0.3;
    m.max_accel = 2.0;
    m.timeout_s = 0.2;
    m.fraction = 0.5;
    m.ref_seq = 41;
    bool known = false;
    const tau::loop::Command c = tau::service::to_loop(m, known);
    EXPECT_TRUE(known);
    EXPECT_EQ(c.kind, k.loop);
    EXPECT_EQ(c.client_id, 7U);
    EXPECT_EQ(c.seq, 42U);
    EXPECT_EQ(c.target[0], 1.2);
    EXPECT_EQ(c.target[2], -0.1);
    EXPECT_EQ(c.max_speed, 0.3);
    EXPECT_EQ(c.max_accel, 2.0);
    EXPECT_EQ(c.timeout_s, 0.2);
    EXPECT_EQ(c.fraction, 0.5);
    EXPECT_EQ(c.ref_seq, 41U);
  }
  for (const std::int32_t unknown : {11, 99, -1}) {  // a newer cell controller's kinds
    tau_msg_Command bad{};
    bad.kind = unknown;
    bool known = true;
    (void)tau::service::to_loop(bad, known);
    EXPECT_FALSE(known) << unknown;
  }
}

TEST(Middleware, StateCarriesModeTimingMotionAndDroppedReplies) {
  tau::loop::Snapshot s;
  s.cycle = 1234;
  s.stamp_ns = 99;
  s.mode = Mode::kStreaming;
  s.tcp_command_m = {1.0, 2.0, 3.0};
  s.joint_actual_rad = {0.1, 0.2, 0.3};
  s.statusword = {0x1237, 0x0637, 0x0250};
  s.fault_code = 0xF0000002;
  s.fault_text = "following error";
  s.last_command_seq = 7;
  s.motion_owner = 12;
  s.active_seq = 6;
  s.queue_length = 3;
  s.speed_override = 0.25;
  s.replies_dropped = 3;
  const tau_msg_RobotState m = tau::service::to_dds(s, {5, 120000});
  EXPECT_EQ(m.cycle, 1234U);
  EXPECT_EQ(m.stamp_ns, 99);
  EXPECT_EQ(m.mode, tau_msg_MODE_STREAMING);
  EXPECT_EQ(m.tcp_command_m[2], 3.0);
  EXPECT_EQ(m.joint_actual_rad[1], 0.2);
  EXPECT_EQ(m.drive_state[1], 0x0637);
  EXPECT_EQ(m.fault_code, 0xF0000002U);
  EXPECT_STREQ(m.fault_text, "following error");  // the loop's own: no node
  EXPECT_EQ(m.last_command_seq, 7U);
  EXPECT_EQ(m.motion_owner, 12U);
  EXPECT_EQ(m.active_seq, 6U);
  EXPECT_EQ(m.queue_length, 3U);
  EXPECT_EQ(m.speed_override, 0.25);
  EXPECT_EQ(m.replies_dropped, 3U);
  EXPECT_EQ(m.overruns, 5U);
  EXPECT_EQ(m.max_latency_ns, 120000);
}

TEST(Middleware, ADriveFaultNamesItsNode) {
  tau::loop::Snapshot s;
  s.fault_code = (3U << 24) | (0U << 16) | 0x2310;  // node 3, kFaultDrive, EMCY 0x2310
  s.fault_text = "drive in CiA 402 Fault";
  const tau_msg_RobotState m = tau::service::to_dds(s, {});
  EXPECT_STREQ(m.fault_text, "node 3: drive in CiA 402 Fault");
  EXPECT_EQ(tau::service::describe_fault(0xFF000000U, "CAN bus fault"), "CAN bus fault");
  EXPECT_EQ(tau::service::describe_fault(0xF0000001U, "enable timeout"), "enable timeout");
}

TEST(Middleware, ARepliesTextNamesTheFaultStillPresentOrTheActualJoints) {
  tau::loop::Reply r;
  r.reason = "the fault is still present after the reset; clear its cause";
  r.fault_code = (2U << 24) | 0x8611;
  r.fault_text = "following error";
  EXPECT_EQ(tau::service::reply_text(r),
            "the fault is still present after the reset; clear its cause (node 2: following "
            "error)");
  tau::loop::Reply e;
  e.reason = "actual joints outside the joint limits: check [drives] zero_offset_counts";
  e.has_joints = true;
  e.joint_actual_rad = {0.0, std::numbers::pi / 4.0, -3.0 * std::numbers::pi};
  const std::string text = tau::service::reply_text(e);
  EXPECT_EQ(text,
            "actual joints outside the joint limits: check [drives] zero_offset_counts (joints "
            "0.0, 45.0, -540.0 deg)");
  EXPECT_LT(text.size(), 120U) << "fits the reply's string<120>";
}

}  // namespace
