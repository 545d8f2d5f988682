#include "tau/loop/fault_reset.hpp"

#include <gtest/gtest.h>

#include "tau/loop/cycle_clock.hpp"
#include "tau/loop/speed_override.hpp"

namespace {

using tau::loop::DriveFeedback;
using tau::loop::DriveRequest;
using tau::loop::FaultReset;
using Outcome = FaultReset::Outcome;

constexpr std::int64_t kMs = 1'000'000;

tau::loop::Command reset_command() {
  tau::loop::Command c;
  c.client_id = 7;
  c.seq = 99;
  c.kind = tau::loop::CommandKind::kFaultReset;
  return c;
}

TEST(FaultReset, SendsOneEdgeAndClearsWhenTheDrivesReportNoFault) {
  FaultReset reset(1.0);
  ASSERT_TRUE(reset.begin(reset_command(), 0));
  EXPECT_FALSE(reset.begin(reset_command(), 0));  // one at a time
  DriveFeedback fb;
  fb.fault = true;
  DriveRequest r;
  r.power_off = true;
  EXPECT_EQ(reset.step(1 * kMs, fb, r), Outcome::kRunning);
  EXPECT_TRUE(r.fault_reset);
  EXPECT_FALSE(r.power_off);
  r = DriveRequest{};
  EXPECT_EQ(reset.step(2 * kMs, fb, r), Outcome::kRunning);
  EXPECT_FALSE(r.fault_reset);  // one edge per command
  fb.fault = false;
  EXPECT_EQ(reset.step(3 * kMs, fb, r), Outcome::kCleared);
  EXPECT_FALSE(reset.pending());
  EXPECT_EQ(reset.command().client_id, 7U);
  EXPECT_EQ(reset.command().seq, 99U);
}

TEST(FaultReset, AFaultGoneBeforeTheEdgeIsOnlyClearedAfterIt) {
  FaultReset reset(1.0);
  ASSERT_TRUE(reset.begin(reset_command(), 0));
  DriveFeedback fb;  // no fault reported
  DriveRequest r;
  EXPECT_EQ(reset.step(1 * kMs, fb, r), Outcome::kRunning);  // the edge goes out first
  EXPECT_EQ(reset.step(2 * kMs, fb, r), Outcome::kCleared);
}

TEST(FaultReset, FailsAfterItsTimeoutWhichRunsFromTheEndOfTheDrivesRecovery) {
  FaultReset reset(0.1);
  ASSERT_TRUE(reset.begin(reset_command(), 0));
  DriveFeedback fb;
  fb.fault = true;
  fb.recovering = true;
  DriveRequest r;
  std::int64_t now = 0;
  for (int i = 0; i < 500; ++i) ASSERT_EQ(reset.step(now += kMs, fb, r), Outcome::kRunning) << i;
  fb.recovering = false;  // done at 0.5 s: 0.1 s more
  for (int i = 0; i < 99; ++i) ASSERT_EQ(reset.step(now += kMs, fb, r), Outcome::kRunning) << i;
  EXPECT_EQ(reset.step(now += kMs, fb, r), Outcome::kFailed);
  EXPECT_FALSE(reset.pending());
  EXPECT_TRUE(reset.begin(reset_command(), now));  // a new one may start
}

TEST(SpeedOverride, RampsToTheCellsValueAndAStopFreezesIt) {
  tau::loop::SpeedOverride o(2.0);  // 2 per second
  EXPECT_DOUBLE_EQ(o.factor(), 1.0);
  o.set(0.5, /*frozen=*/false);
  EXPECT_DOUBLE_EQ(o.target(), 0.5);
  for (int i = 0; i < 100; ++i) (void)o.step(0.001);  // 0.1 s: down by 0.2
  EXPECT_NEAR(o.factor(), 0.8, 1e-9);
  o.freeze();
  for (int i = 0; i < 100; ++i) (void)o.step(0.001);
  EXPECT_NEAR(o.factor(), 0.8, 1e-9);
  o.set(0.0, /*frozen=*/true);  // the cell's value is kept, not applied
  EXPECT_NEAR(o.factor(), 0.8, 1e-9);
  o.release();
  for (int i = 0; i < 500; ++i) (void)o.step(0.001);
  EXPECT_TRUE(o.paused());
  EXPECT_DOUBLE_EQ(o.target(), 0.0);
}

TEST(CycleClock, AdvancesTheMotionByTheMeasuredTimeWithinItsBounds) {
  tau::loop::CycleClock clock(0.004, 2.0);  // at most 3 periods a cycle
  clock.tick(1'000 * kMs);
  EXPECT_EQ(clock.cycle(), 1U);
  EXPECT_DOUBLE_EQ(clock.motion_dt_s(), 0.004);  // the first cycle: one period
  const double start = clock.motion_s();
  clock.tick(1'000 * kMs + 4 * kMs);
  EXPECT_DOUBLE_EQ(clock.motion_dt_s(), 0.004);
  clock.tick(1'000 * kMs + 10 * kMs);  // 6 ms late cycle: made up
  EXPECT_DOUBLE_EQ(clock.motion_dt_s(), 0.006);
  clock.tick(1'000 * kMs + 1010 * kMs);  // a 1 s stall: 3 periods, the rest is delay
  EXPECT_DOUBLE_EQ(clock.motion_dt_s(), 0.012);
  clock.tick(1'000 * kMs + 1010 * kMs);  // a clock that stood still: one period
  EXPECT_DOUBLE_EQ(clock.motion_dt_s(), 0.004);
  EXPECT_NEAR(clock.motion_s() - start, 0.004 + 0.006 + 0.012 + 0.004, 1e-9);
  EXPECT_EQ(clock.now_ns(), 1'000 * kMs + 1010 * kMs);
  EXPECT_EQ(clock.cycle(), 5U);
}

}  // namespace
