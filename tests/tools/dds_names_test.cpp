#include <gtest/gtest.h>

#include <cstring>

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
  // A mode from a newer controller: a value this build's IDL does not name.
  tau_msg_RobotMode newer{};
  const int raw = 17;
  static_assert(sizeof newer == sizeof raw);
  std::memcpy(&newer, &raw, sizeof raw);
  EXPECT_STREQ(tau::dds::mode_name(newer), "unknown");
}

TEST(DdsNames, NamesRoundTripAndTheListNamesThemAll) {
  std::string all;
  for (const tau_msg_RobotMode mode : tau::dds::kRobotModes) {
    const auto sut = tau::dds::mode_from_name(tau::dds::mode_name(mode));
    ASSERT_TRUE(sut.has_value());
    EXPECT_EQ(*sut, mode);
    all += (all.empty() ? "" : ", ") + std::string(tau::dds::mode_name(mode));
  }
  EXPECT_EQ(all, tau::dds::mode_names());
  EXPECT_FALSE(tau::dds::mode_from_name("running").has_value());
  EXPECT_FALSE(tau::dds::mode_from_name("unknown").has_value());
}

}  // namespace
