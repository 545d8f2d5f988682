// Decoding of SocketCAN error frames (linux/can/error.h) and the controller-state tracking.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "tau/can/socketcan.hpp"

namespace {

using namespace tau::can;

can_frame error_frame(canid_t classes, unsigned crtl = 0, unsigned tec = 0, unsigned rec = 0) {
  can_frame f{};
  f.can_id = CAN_ERR_FLAG | classes;
  f.len = CAN_ERR_DLC;
  f.data[1] = static_cast<__u8>(crtl);
  f.data[6] = static_cast<__u8>(tec);
  f.data[7] = static_cast<__u8>(rec);
  return f;
}

TEST(ErrorFrame, RejectsDataFrames) {
  can_frame f{};
  f.can_id = 0x181;
  f.len = 8;
  ErrorFrame e{};
  EXPECT_FALSE(decode_error_frame(f, e));
  can_frame short_err = error_frame(CAN_ERR_BUSOFF);
  short_err.len = 4;
  EXPECT_FALSE(decode_error_frame(short_err, e));
}

TEST(ErrorFrame, ControllerStatesDecodeAndTrack) {
  ErrorFrame e{};
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_WARNING), e));
  EXPECT_TRUE(e.warning);
  EXPECT_FALSE(e.passive);
  ControllerState s = next_state(ControllerState::kErrorActive, e);
  EXPECT_EQ(s, ControllerState::kErrorWarning);

  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_PASSIVE), e));
  EXPECT_TRUE(e.passive);
  s = next_state(s, e);
  EXPECT_EQ(s, ControllerState::kErrorPassive);

  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_BUSOFF), e));
  EXPECT_TRUE(e.bus_off);
  s = next_state(s, e);
  EXPECT_EQ(s, ControllerState::kBusOff);

  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_ACK), e));  // no-ACK keeps bus-off
  EXPECT_TRUE(e.no_ack);
  EXPECT_EQ(next_state(s, e), ControllerState::kBusOff);

  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_RESTARTED), e));
  EXPECT_TRUE(e.restarted);
  s = next_state(s, e);
  EXPECT_EQ(s, ControllerState::kErrorActive);

  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE), e));
  EXPECT_TRUE(e.back_to_active);
  EXPECT_EQ(next_state(ControllerState::kErrorPassive, e), ControllerState::kErrorActive);
}

TEST(ErrorFrame, CountersGiveTheStateWhenValid) {
  ErrorFrame e{};
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CNT, 0, 100, 3), e));
  EXPECT_TRUE(e.counters_valid);
  EXPECT_EQ(e.tx_error_count, 100);
  EXPECT_EQ(e.rx_error_count, 3);
  EXPECT_EQ(next_state(ControllerState::kErrorActive, e), ControllerState::kErrorWarning);
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CNT, 0, 5, 130), e));
  EXPECT_EQ(next_state(ControllerState::kErrorActive, e), ControllerState::kErrorPassive);
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_CNT, 0, 5, 3), e));
  EXPECT_EQ(next_state(ControllerState::kErrorPassive, e), ControllerState::kErrorActive);
}

TEST(ErrorFrame, LostArbitrationDoesNotChangeState) {
  ErrorFrame e{};
  ASSERT_TRUE(decode_error_frame(error_frame(CAN_ERR_LOSTARB), e));
  EXPECT_TRUE(e.lost_arbitration);
  EXPECT_EQ(next_state(ControllerState::kErrorActive, e), ControllerState::kErrorActive);
}

TEST(ErrorFrame, DescribeNamesEveryCondition) {
  ErrorFrame e{};
  ASSERT_TRUE(decode_error_frame(
      error_frame(CAN_ERR_BUSOFF | CAN_ERR_ACK | CAN_ERR_CRTL | CAN_ERR_CNT,
                  CAN_ERR_CRTL_TX_PASSIVE, 255, 17),
      e));
  char text[128];
  const std::size_t n = describe(e, text, sizeof text);
  const std::string s(text, n);
  EXPECT_NE(s.find("bus-off"), std::string::npos) << s;
  EXPECT_NE(s.find("no ACK"), std::string::npos) << s;
  EXPECT_NE(s.find("error-passive"), std::string::npos) << s;
  EXPECT_NE(s.find("TEC 255 REC 17"), std::string::npos) << s;
  char tiny[8];
  const std::size_t m = describe(e, tiny, sizeof tiny);
  EXPECT_LT(m, sizeof tiny);
  EXPECT_EQ(std::strlen(tiny), m);
}

}  // namespace
