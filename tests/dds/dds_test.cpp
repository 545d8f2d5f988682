// The DDS bridge over real Cyclone DDS on loopback (CYCLONEDDS_URI set by ctest).
#include "tau-cell/endpoint.hpp"
#include "tau/dds/dds.hpp"

#include <dds/dds.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace {

using tau::dds::BridgeConfig;
using tau::cell::CellEndpoint;
using tau::dds::RobotEndpoint;

BridgeConfig unique_config(const char* test, std::uint32_t robot_id = 1) {
  BridgeConfig c;
  c.robot_id = robot_id;
  c.topic_prefix = std::string("tautest_") + test + "_" + std::to_string(::getpid());
  return c;
}

// Takes a command, waiting up to timeout_ms.
std::optional<tau::dds::ReceivedCommand> take(RobotEndpoint& robot, int timeout_ms) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  tau::dds::ReceivedCommand in;
  for (;;) {
    if (robot.take_command(in)) return in;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                          deadline - std::chrono::steady_clock::now())
                          .count();
    if (left <= 0) return std::nullopt;
    robot.wait(static_cast<int>(left));
  }
}

TEST(DdsBridge, CommandReachesRobotAndTheReplyReachesOnlyItsClient) {
  const BridgeConfig config = unique_config("roundtrip");
  RobotEndpoint robot(config);
  CellEndpoint cell(config);
  CellEndpoint bystander(config);
  ASSERT_TRUE(cell.wait_for_robot(5000)) << "discovery on loopback did not complete";
  ASSERT_TRUE(bystander.wait_for_robot(5000));
  ASSERT_NE(cell.client_id(), bystander.client_id());

  tau_msg_Command cmd{};
  cmd.kind = tau_msg_COMMAND_MOVE_TO;
  cmd.target[0] = 1.3;
  cmd.target[1] = -0.1;
  cmd.target[2] = 0.05;
  cmd.max_speed = 0.25;
  const std::uint64_t seq = cell.send(cmd);

  const auto got = take(robot, 5000);
  ASSERT_TRUE(got.has_value());
  const tau_msg_Command& c = got->command;
  EXPECT_EQ(c.seq, seq);
  EXPECT_EQ(c.robot_id, config.robot_id);
  EXPECT_EQ(c.client_id, cell.client_id());
  EXPECT_EQ(c.protocol_version, tau_msg_PROTOCOL_VERSION);
  EXPECT_EQ(c.kind, tau_msg_COMMAND_MOVE_TO);
  EXPECT_DOUBLE_EQ(c.target[0], 1.3);
  EXPECT_DOUBLE_EQ(c.target[1], -0.1);
  EXPECT_DOUBLE_EQ(c.target[2], 0.05);
  EXPECT_DOUBLE_EQ(c.max_speed, 0.25);

  ASSERT_TRUE(robot.wait_reply_route(got->command.client_id, got->writer, 5000))
      << "the robot's reply writer never matched the sender's reply reader";
  ASSERT_TRUE(robot.reply(c.client_id, seq, false, false,
                          "target outside the workspace: radius 1.80 m > 1.50 m"));
  const auto reply = cell.wait_reply(seq, 5000);
  ASSERT_TRUE(reply.has_value());
  EXPECT_FALSE(reply->accepted);
  EXPECT_FALSE(reply->busy);
  EXPECT_EQ(reply->client_id, cell.client_id());
  EXPECT_STREQ(reply->reason, "target outside the workspace: radius 1.80 m > 1.50 m");
  // The other client does not see it.
  EXPECT_FALSE(bystander.next_reply(300).has_value());
}

TEST(DdsBridge, AnUnknownCommandKindArrivesSoItCanBeRejected) {
  const BridgeConfig config = unique_config("unknown_kind");
  RobotEndpoint robot(config);
  CellEndpoint cell(config);
  ASSERT_TRUE(cell.wait_for_robot(5000));
  tau_msg_Command cmd{};
  cmd.kind = 99;  // a newer cell's kind
  const std::uint64_t seq = cell.send(cmd);
  const auto got = take(robot, 5000);
  ASSERT_TRUE(got.has_value()) << "the sample was dropped by the reader";
  EXPECT_EQ(got->command.seq, seq);
  EXPECT_EQ(got->command.kind, 99);
}

TEST(DdsBridge, ABurstOfCommandsIsTakenWithoutLossWhileTheRobotReadsSlowly) {
  BridgeConfig config = unique_config("burst");
  config.command_buffer = 64;  // far fewer than the burst: the writer must wait, not drop
  RobotEndpoint robot(config);
  CellEndpoint cell(config);
  ASSERT_TRUE(cell.wait_for_robot(5000));
  constexpr int kBurst = 1000;
  std::vector<std::uint64_t> sent;
  std::thread writer([&] {
    tau_msg_Command cmd{};
    cmd.kind = tau_msg_COMMAND_STOP;
    for (int i = 0; i < kBurst; ++i) sent.push_back(cell.send(cmd));
  });
  std::vector<std::uint64_t> got;
  while (static_cast<int>(got.size()) < kBurst) {
    const auto in = take(robot, 10000);
    if (!in) break;
    got.push_back(in->command.seq);
    if (got.size() % 50 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  writer.join();
  ASSERT_EQ(got.size(), static_cast<std::size_t>(kBurst));
  EXPECT_EQ(got, sent) << "commands lost or reordered";
}

// The fault campaign found it: a monitor (tau-cell record / events) never asks anything, so it
// never took the replies to the other clients; at 1024 (its reply history) it stopped
// receiving anything at all, state and events included.
TEST(DdsBridge, AMonitorThatNeverReadsRepliesKeepsReceivingStateAfterThousandsOfReplies) {
  const BridgeConfig config = unique_config("monitor_replies");
  RobotEndpoint robot(config);
  CellEndpoint cell(config);
  CellEndpoint monitor(config);
  ASSERT_TRUE(cell.wait_for_robot(5000));
  ASSERT_TRUE(monitor.wait_for_robot(5000));
  tau_msg_Command cmd{};
  cmd.kind = tau_msg_COMMAND_SET_OVERRIDE;
  cmd.fraction = 1.0;
  const std::uint64_t first = cell.send(cmd);
  const auto got = take(robot, 5000);
  ASSERT_TRUE(got.has_value());
  ASSERT_TRUE(robot.wait_reply_route(got->command.client_id, got->writer, 5000));
  ASSERT_TRUE(robot.reply(cell.client_id(), first, true, false, ""));
  ASSERT_TRUE(cell.wait_reply(first, 5000).has_value());
  constexpr int kReplies = 3000;  // well past the reply history of 1024
  for (int i = 0; i < kReplies; ++i) {
    // A reply the writer cannot take now (the reader has not acknowledged enough) is
    // written again, as the middleware does: false means later, never lost.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!robot.reply(cell.client_id(), first + 1 + static_cast<std::uint64_t>(i), true,
                        false, "")) {
      ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "reply " << i << " never taken";
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    if (i % 100 == 0) {  // the cell client takes its own, as tau-cell does
      while (cell.next_reply(0)) {
      }
    }
  }
  tau_msg_RobotState s{};
  s.cycle = 4242;
  robot.publish_state(s);
  bool seen = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!seen && std::chrono::steady_clock::now() < deadline) {
    const auto st = monitor.next_state(200);
    seen = st && st->cycle == 4242;
  }
  EXPECT_TRUE(seen) << "the monitor stopped receiving state after the replies to another client";
  EXPECT_FALSE(monitor.next_reply(100).has_value()) << "another client's reply reached the monitor";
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
  const auto got = take(robot, 5000);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->command.seq, mine_seq);
  EXPECT_EQ(robot.foreign_samples(), 1U);
}

TEST(DdsBridge, SetpointsAndHeartbeatsReachTheRobot) {
  const BridgeConfig config = unique_config("stream");
  RobotEndpoint robot(config);
  CellEndpoint cell(config);
  ASSERT_TRUE(cell.wait_for_robot(5000));
  // The best-effort heartbeat reader matches once discovery is through; send until one lands.
  tau_msg_CellHeartbeat hb{};
  bool heard = false;
  for (int i = 0; i < 200 && !heard; ++i) {
    cell.heartbeat();
    robot.wait(20);
    heard = robot.take_heartbeat(hb);
  }
  ASSERT_TRUE(heard);
  EXPECT_EQ(hb.client_id, cell.client_id());
  const double p[3] = {1.3, 0.0, 0.1};
  cell.send_setpoint(0.004, p);
  tau_msg_Setpoint sp{};
  for (int i = 0; i < 250 && !robot.take_setpoint(sp); ++i) robot.wait(20);
  EXPECT_EQ(sp.client_id, cell.client_id());
  EXPECT_DOUBLE_EQ(sp.t_s, 0.004);
  EXPECT_DOUBLE_EQ(sp.target_m[2], 0.1);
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
  EXPECT_EQ(got->protocol_version, tau_msg_PROTOCOL_VERSION);
  EXPECT_DOUBLE_EQ(got->tcp_actual_m[0], 1.35);
  EXPECT_EQ(got->drive_state[2], 0x1237);
  EXPECT_STREQ(got->fault_text, "none");
  EXPECT_EQ(got->robot_id, config.robot_id);
}

// A monitor endpoint (tau-cell state, wait, watch, record, events): readers only. It reads the
// state, events and diagnostics, never creates the command topics, and sends nothing.
TEST(DdsBridge, AMonitorReadsStateEventsAndDiagnosticsAndSendsNothing) {
  const BridgeConfig config = unique_config("monitor_role");
  RobotEndpoint robot(config);
  CellEndpoint monitor(config, tau::dds::Role::kMonitor);
  EXPECT_TRUE(monitor.monitor());
  ASSERT_TRUE(monitor.wait_for_robot(5000)) << "a monitor needs the state writer only";
  tau_msg_RobotState s{};
  s.cycle = 77;
  robot.publish_state(s);
  tau_msg_Event e{};
  e.kind = tau_msg_EVENT_FAULT;
  robot.publish_event(e);
  tau_msg_Diagnostics d{};
  d.cycles = 125;
  robot.publish_diagnostics(d);
  const auto state = monitor.next_state(5000);
  ASSERT_TRUE(state.has_value());
  EXPECT_EQ(state->cycle, 77U);
  const auto event = monitor.next_event(5000);
  ASSERT_TRUE(event.has_value());
  EXPECT_EQ(event->kind, tau_msg_EVENT_FAULT);
  const auto diagnostics = monitor.next_diagnostics(5000);
  ASSERT_TRUE(diagnostics.has_value());
  EXPECT_EQ(diagnostics->cycles, 125U);
  EXPECT_THROW((void)monitor.send(tau_msg_Command{}), tau::dds::DdsError);
  const double p[3] = {1.3, 0.0, 0.0};
  EXPECT_THROW(monitor.send_setpoint(0.0, p), tau::dds::DdsError);
  EXPECT_THROW((void)monitor.next_reply(0), tau::dds::DdsError);
  monitor.heartbeat();  // nothing to keep alive: no error, and nothing reaches the robot
  tau_msg_CellHeartbeat hb{};
  robot.wait(200);
  EXPECT_FALSE(robot.take_heartbeat(hb));
  tau::dds::ReceivedCommand in;
  EXPECT_FALSE(robot.take_command(in));
}

// A cell that supervises the robot asks for a deadline and a liveliness lease on the state; the
// robot's writer offers both, so the reader matches (it was refused as incompatible before).
TEST(DdsBridge, AStateReaderAskingForDeadlineAndLivelinessMatches) {
  const BridgeConfig config = unique_config("qos");
  RobotEndpoint robot(config);
  tau::dds::Participant cell(config);
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_deadline(q, DDS_SECS(1));
  dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, DDS_SECS(1));
  const dds_entity_t reader = dds_create_reader(cell.handle(), cell.state_topic(), q, nullptr);
  dds_delete_qos(q);
  ASSERT_GT(reader, 0);
  dds_subscription_matched_status_t st{};
  for (int i = 0; i < 500 && st.current_count == 0; ++i) {
    ASSERT_EQ(dds_get_subscription_matched_status(reader, &st), DDS_RETCODE_OK);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(st.current_count, 1U);
  dds_requested_incompatible_qos_status_t bad{};
  ASSERT_EQ(dds_get_requested_incompatible_qos_status(reader, &bad), DDS_RETCODE_OK);
  EXPECT_EQ(bad.total_count, 0U);
}

TEST(DdsBridge, ALateCellGetsStateAndEventsButNoOldRepliesOrCommands) {
  const BridgeConfig config = unique_config("durability");
  RobotEndpoint robot(config);
  tau_msg_RobotState s{};
  s.cycle = 77;
  robot.publish_state(s);
  tau_msg_Event e{};
  e.number = 1;
  e.kind = tau_msg_EVENT_FAULT;
  tau::dds::copy_bounded(e.text, sizeof e.text, "node 3: drive in CiA 402 Fault");
  robot.publish_event(e);
  for (std::uint64_t n = 2; n <= 5; ++n) {  // the recent events, not only the last one
    tau_msg_Event later{};
    later.number = n;
    later.kind = tau_msg_EVENT_MODE;
    robot.publish_event(later);
  }
  // To a client whose reply reader is not there (yet): not written into the void, but kept
  // for later by the caller (the middleware).
  EXPECT_FALSE(robot.reply(12345, 4242, true, false, ""));
  CellEndpoint cell(config);
  ASSERT_TRUE(cell.wait_for_robot(5000));
  const auto state = cell.next_state(5000);
  ASSERT_TRUE(state.has_value());
  EXPECT_EQ(state->cycle, 77U);
  const auto event = cell.next_event(5000);
  ASSERT_TRUE(event.has_value()) << "a late joiner must see the current fault";
  EXPECT_EQ(event->number, 1U);
  EXPECT_EQ(event->kind, tau_msg_EVENT_FAULT);
  EXPECT_STREQ(event->text, "node 3: drive in CiA 402 Fault");
  for (std::uint64_t n = 2; n <= 5; ++n) {
    const auto next = cell.next_event(5000);
    ASSERT_TRUE(next.has_value()) << "event " << n << " missing for the late joiner";
    EXPECT_EQ(next->number, n);
  }
  EXPECT_FALSE(cell.next_reply(300).has_value()) << "an old reply reached a new client";

  // A command sent while no controller runs is not acted on by one that starts later.
  const BridgeConfig other = unique_config("volatile");
  CellEndpoint early(other);
  tau_msg_Command cmd{};
  cmd.kind = tau_msg_COMMAND_ENABLE;
  early.send(cmd);
  RobotEndpoint late(other);
  ASSERT_TRUE(early.wait_for_robot(5000));
  EXPECT_FALSE(take(late, 300).has_value());
}

TEST(DdsBridge, WaitTimesOutWithoutInput) {
  RobotEndpoint robot(unique_config("timeout"));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(robot.wait(200));
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - t0)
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
  c.command_buffer = 0;
  EXPECT_THROW(RobotEndpoint{c}, tau::dds::DdsError);
  c = BridgeConfig{};
  c.link_timeout_ms = -1;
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
