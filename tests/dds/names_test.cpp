#include <gtest/gtest.h>

#include <cstdint>
#include <set>
#include <string>

#include "tau/dds/names.hpp"

namespace {

TEST(DdsNames, EveryModeHasItsLoopName) {
  EXPECT_STREQ(tau::dds::mode_name(tau_msg_MODE_DISABLED), "disabled");
  EXPECT_STREQ(tau::dds::mode_name(tau_msg_MODE_ENABLING), "enabling");
  EXPECT_STREQ(tau::dds::mode_name(tau_msg_MODE_HOLDING), "holding");
  EXPECT_STREQ(tau::dds::mode_name(tau_msg_MODE_MOVING), "moving");
  EXPECT_STREQ(tau::dds::mode_name(tau_msg_MODE_STOPPING), "stopping");
  EXPECT_STREQ(tau::dds::mode_name(tau_msg_MODE_FAULT), "fault");
  EXPECT_STREQ(tau::dds::mode_name(tau_msg_MODE_JOGGING), "jogging");
  EXPECT_STREQ(tau::dds::mode_name(tau_msg_MODE_STREAMING), "streaming");
  // Modes are longs on the wire: a newer controller's mode arrives and is "unknown".
  EXPECT_STREQ(tau::dds::mode_name(17), "unknown");
  EXPECT_STREQ(tau::dds::mode_name(-1), "unknown");
}

TEST(DdsNames, NamesRoundTripAndTheListNamesThemAll) {
  static_assert(tau::dds::kRobotModes.size() == 8);
  std::string all;
  std::int32_t expected = 0;
  for (const std::int32_t mode : tau::dds::kRobotModes) {
    EXPECT_EQ(mode, expected++);  // the IDL's order, 0..7
    const auto sut = tau::dds::mode_from_name(tau::dds::mode_name(mode));
    ASSERT_TRUE(sut.has_value());
    EXPECT_EQ(*sut, mode);
    all += (all.empty() ? "" : ", ") + std::string(tau::dds::mode_name(mode));
  }
  EXPECT_EQ(all, tau::dds::mode_names());
  EXPECT_FALSE(tau::dds::mode_from_name("running").has_value());
  EXPECT_FALSE(tau::dds::mode_from_name("unknown").has_value());
  EXPECT_FALSE(tau::dds::mode_from_name("Holding").has_value());
  EXPECT_FALSE(tau::dds::mode_from_name("").has_value());
}

TEST(DdsNames, CommandKinds) {
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_ENABLE), "enable");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_DISABLE), "disable");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_MOVE_TO), "move_to");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_STOP), "stop");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_FAULT_RESET), "fault_reset");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_MOVE_JOINTS), "move_joints");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_JOG), "jog");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_STREAM_START), "stream_start");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_STREAM_STOP), "stream_stop");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_SET_OVERRIDE), "set_override");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_CANCEL), "cancel");
  EXPECT_STREQ(tau::dds::command_name(tau_msg_COMMAND_DUMP), "dump");
  EXPECT_STREQ(tau::dds::command_name(12), "unknown");
  EXPECT_STREQ(tau::dds::command_name(99), "unknown");
  EXPECT_STREQ(tau::dds::command_name(-1), "unknown");
  // Every kind 0..11 has its own name.
  std::set<std::string> names;
  for (std::int32_t k = 0; k <= 11; ++k) names.insert(tau::dds::command_name(k));
  EXPECT_EQ(names.size(), 12U);
  EXPECT_EQ(names.count("unknown"), 0U);
}

TEST(DdsNames, EventKinds) {
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_MODE), "mode");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_FAULT), "fault");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_FAULT_CLEARED), "fault_cleared");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_REJECTED), "rejected");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_MOVE_DONE), "move_done");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_MOVE_CANCELLED), "move_cancelled");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_LINK_LOST), "link_lost");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_STREAM_ENDED), "stream_ended");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_STOP), "stop");
  EXPECT_STREQ(tau::dds::event_name(tau_msg_EVENT_RECORDING), "recording");
  EXPECT_STREQ(tau::dds::event_name(10), "unknown");
  EXPECT_STREQ(tau::dds::event_name(-3), "unknown");
  std::set<std::string> names;
  for (std::int32_t k = 0; k <= 9; ++k) names.insert(tau::dds::event_name(k));
  EXPECT_EQ(names.size(), 10U);
  EXPECT_EQ(names.count("unknown"), 0U);
}

}  // namespace
