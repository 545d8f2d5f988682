#include "tau/loop/stream_follower.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace {

using tau::loop::Setpoint;
using tau::loop::StreamFollower;
using tau::loop::Vec3;
using Sample = tau::motion::StreamInterpolator::SampleStatus;

class StreamFollowerTest : public ::testing::Test {
 protected:
  const tau::kin::Geometry& g_ = tau::kin::reference_geometry();
  tau::loop::Arm arm_{g_, nullptr};
  tau::loop::ControllerConfig c_{};
  const Vec3 tcp_{1.35, 0.0, 0.0};
  StreamFollower stream_{tau::loop::stream_buffer_points(c_)};

  static Setpoint point(double t, const Vec3& p) { return Setpoint{1, t, {p.x(), p.y(), p.z()}}; }
  std::string accept(double t, const Vec3& p, double clock_s = 10.0) {
    const char* why = stream_.accept(point(t, p), c_, arm_, tcp_, clock_s);
    return why == nullptr ? "ok" : why;
  }
};

TEST_F(StreamFollowerTest, PlaysTheAcceptedPointsOneDelayLater) {
  stream_.begin();
  // 10 mm/s along x, a point every 4 ms.
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(accept(0.004 * i, tcp_ + Vec3(0.00004 * i, 0, 0)), "ok") << i;
  }
  EXPECT_EQ(stream_.points(), 5);
  Vec3 p;
  EXPECT_EQ(stream_.sample(10.0 + c_.stream_delay_s - 0.001, p), Sample::kWaiting);
  EXPECT_NEAR(p.x(), tcp_.x(), 1e-9);  // before the first point's play time: the first point
  EXPECT_EQ(stream_.sample(10.0 + c_.stream_delay_s + 0.008, p), Sample::kOk);
  EXPECT_NEAR(p.x(), tcp_.x() + 0.00008, 1e-7);
}

TEST_F(StreamFollowerTest, RefusesPointsThatBreakItsRules) {
  stream_.begin();
  EXPECT_EQ(accept(0.0, tcp_ + Vec3(0.01, 0, 0)),
            "stream ended: the first setpoint is not at the TCP");
  stream_.begin();
  EXPECT_EQ(accept(0.0, Vec3(std::nan(""), 0, 0)), "stream ended: a setpoint is not finite");
  EXPECT_EQ(accept(0.0, Vec3(g_.workspace.radius_max_m + 0.1, 0, 0)),
            "stream ended: a setpoint is outside the workspace or unreachable");
  ASSERT_EQ(accept(0.0, tcp_), "ok");
  EXPECT_EQ(accept(0.0, tcp_), "stream ended: setpoint times must increase");
  EXPECT_EQ(accept(0.004, tcp_ + Vec3(0.1, 0, 0)),
            "stream ended: a setpoint is faster than the path speed limit");
  ASSERT_EQ(accept(0.004, tcp_ + Vec3(0.0004, 0, 0)), "ok");  // 0.1 m/s
  // From 0.1 m/s to 0.9 m/s in 4 ms: 200 m/s², above the stream's 20 m/s².
  EXPECT_EQ(accept(0.008, tcp_ + Vec3(0.0004 + 0.0036, 0, 0)),
            "stream ended: a setpoint exceeds the stream acceleration limit");
}

TEST_F(StreamFollowerTest, EndsWhenItsRingIsFull) {
  StreamFollower small(4);
  small.begin();
  int accepted = 0;
  const char* why = nullptr;
  for (int i = 0; i < 10 && why == nullptr; ++i) {
    why = small.accept(point(0.004 * i, tcp_), c_, arm_, tcp_, 0.0);
    if (why == nullptr) ++accepted;
  }
  EXPECT_EQ(accepted, 4);
  ASSERT_NE(why, nullptr);
  EXPECT_EQ(std::string(why), "stream ended: more setpoints than it buffers");
}

TEST_F(StreamFollowerTest, BeginForgetsTheLastStream) {
  stream_.begin();
  ASSERT_EQ(accept(0.0, tcp_), "ok");
  stream_.request_end();
  EXPECT_TRUE(stream_.ending());
  stream_.begin();
  EXPECT_FALSE(stream_.ending());
  EXPECT_EQ(stream_.points(), 0);
  Vec3 p;
  EXPECT_NE(stream_.sample(100.0, p), Sample::kOk);
  EXPECT_EQ(accept(0.0, tcp_), "ok");  // times start again
}

}  // namespace
