// The DDS bridge over real Cyclone DDS on loopback (CYCLONEDDS_URI set by ctest).
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <string>

#include "tau/dds/dds.hpp"

namespace {

using tau::dds::BridgeConfig;
using tau::dds::CellEndpoint;
using tau::dds::RobotEndpoint;

BridgeConfig unique_config(const char* test, std::uint32_t robot_id = 1) {
  BridgeConfig c;
  c.robot_id = robot_id;
  c.topic_prefix = std::string("tautest_") + test + "_" + std::to_string(::getpid());
  return c;
}

TEST(DdsBridge, CommandReachesRobotAndReplyComesBack) {
  const BridgeConfig config = unique_config("roundtrip");
  RobotEndpoint robot(config);
  CellEndpoint cell(config);
  ASSERT_TRUE(cell.wait_for_robot(5000)) << "discovery on loopback did not complete";

  tau_msg_Command cmd{};
  cmd.kind = tau_msg_COMMAND_MOVE_TO;
  cmd.target_m[0] = 1.3;
  cmd.target_m[1] = -0.1;
  cmd.target_m[2] = 0.05;
  cmd.max_speed_m_s = 0.25;
  const std::uint64_t seq = cell.send(cmd);

  const auto got = robot.take_command(5000);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->seq, seq);
  EXPECT_EQ(got->robot_id, config.robot_id);
  EXPECT_EQ(got->kind, tau_msg_COMMAND_MOVE_TO);
  EXPECT_DOUBLE_EQ(got->target_m[0], 1.3);
  EXPECT_DOUBLE_EQ(got->target_m[1], -0.1);
  EXPECT_DOUBLE_EQ(got->target_m[2], 0.05);
  EXPECT_DOUBLE_EQ(got->max_speed_m_s, 0.25);

  robot.reply(seq, false, "target outside the workspace: radius 1.80 m > 1.50 m");
  const auto reply = cell.wait_reply(seq, 5000);
  ASSERT_TRUE(reply.has_value());
  EXPECT_FALSE(reply->accepted);
  EXPECT_STREQ(reply->reason, "target outside the workspace: radius 1.80 m > 1.50 m");
}

TEST(DdsBridge, CommandsForAnotherRobotAreDroppedAndCounted) {
  BridgeConfig robot_config = unique_config("foreign", 1);
  BridgeConfig other_config = robot_config;
  other_config.robot_id = 2;
  RobotEndpoint robot(robot_config);
  CellEndpoint other(other_config);
  CellEndpoint mine(robot_config);
  ASSERT_TRUE(other.wait_for_robot(5000));
  ASSERT_TRUE(mine.wait_for_robot(5000));

  tau_msg_Command cmd{};
  cmd.kind = tau_msg_COMMAND_ENABLE;
  other.send(cmd);
  const std::uint64_t mine_seq = mine.send(cmd);
  const auto got = robot.take_command(5000);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->seq, mine_seq);
  EXPECT_EQ(robot.foreign_commands(), 1U);
}

TEST(DdsBridge, StateIsPublishedToTheCell) {
  const BridgeConfig config = unique_config("state");
  RobotEndpoint robot(config);
  CellEndpoint cell(config);
  ASSERT_TRUE(cell.wait_for_robot(5000));
  tau_msg_RobotState s{};
  s.cycle = 4242;
  s.mode = tau_msg_MODE_HOLDING;
  s.tcp_actual_m[0] = 1.35;
  s.drive_state[2] = 0x1237;
  tau::dds::copy_bounded(s.fault_text, sizeof s.fault_text, "none");
  robot.publish_state(s);
  const auto got = cell.next_state(5000);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->cycle, 4242U);
  EXPECT_EQ(got->mode, tau_msg_MODE_HOLDING);
  EXPECT_DOUBLE_EQ(got->tcp_actual_m[0], 1.35);
  EXPECT_EQ(got->drive_state[2], 0x1237);
  EXPECT_STREQ(got->fault_text, "none");
  EXPECT_EQ(got->robot_id, config.robot_id);
}

TEST(DdsBridge, ALateCellGetsTheReplyAndTheLatestStateButOldCommandsAreNotReplayed) {
  const BridgeConfig config = unique_config("durability");
  RobotEndpoint robot(config);
  tau_msg_RobotState s{};
  s.cycle = 77;
  robot.publish_state(s);
  robot.reply(4242, true, "");  // written before any cell reader exists
  CellEndpoint cell(config);
  ASSERT_TRUE(cell.wait_for_robot(5000));
  const auto reply = cell.wait_reply(4242, 5000);
  ASSERT_TRUE(reply.has_value()) << "a reply must survive the discovery race";
  EXPECT_TRUE(reply->accepted);
  const auto state = cell.next_state(5000);
  ASSERT_TRUE(state.has_value());
  EXPECT_EQ(state->cycle, 77U);

  // A command sent while no controller runs is not acted on by one that starts later.
  const BridgeConfig other = unique_config("volatile");
  CellEndpoint early(other);
  tau_msg_Command cmd{};
  cmd.kind = tau_msg_COMMAND_ENABLE;
  early.send(cmd);
  RobotEndpoint late(other);
  ASSERT_TRUE(early.wait_for_robot(5000));
  EXPECT_FALSE(late.take_command(300).has_value());
}

TEST(DdsBridge, TakeTimesOutWithoutCommands) {
  RobotEndpoint robot(unique_config("timeout"));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(robot.take_command(200).has_value());
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                      std::chrono::steady_clock::now() - t0)
                      .count();
  EXPECT_GE(ms, 150);
  EXPECT_LT(ms, 5000);
}

TEST(DdsBridge, RejectsBadConfiguration) {
  BridgeConfig c;
  c.topic_prefix = "";
  EXPECT_THROW(RobotEndpoint{c}, tau::dds::DdsError);
  c.topic_prefix = "has space";
  EXPECT_THROW(CellEndpoint{c}, tau::dds::DdsError);
  c = BridgeConfig{};
  c.history_depth = 0;
  EXPECT_THROW(RobotEndpoint{c}, tau::dds::DdsError);
}

TEST(DdsBridge, BoundedStringsAreTruncatedNotOverrun) {
  char field[8];
  std::memset(field, 'x', sizeof field);
  tau::dds::copy_bounded(field, sizeof field, "0123456789");
  EXPECT_STREQ(field, "0123456");
  tau::dds::copy_bounded(field, sizeof field, "ab");
  EXPECT_STREQ(field, "ab");
}

}  // namespace
