#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "support/alloc_counter.hpp"
#include "tau/motion/time_scale.hpp"

namespace {

using tau::motion::TimeScale;

TEST(TimeScale, RampsAtTheRateAndThePathTimeIsTheIntegralOfTheFactor) {
  TimeScale sut;  // 2/s
  EXPECT_EQ(sut.factor(), 1.0);
  ASSERT_TRUE(sut.set_target(0.0));
  // 3 ms cycles do not divide the 0.5 s ramp: the target is reached inside a cycle.
  const double dt = 0.003;
  double tau = 0.0;
  double prev = sut.factor();
  int cycles = 0;
  for (; cycles < 400; ++cycles) {  // 1.2 s
    const double dtau = sut.step(dt);
    ASSERT_LE(std::abs(sut.factor() - prev), 2.0 * dt * (1 + 1e-12));
    ASSERT_LE(sut.factor(), prev);  // monotonic toward the target, never past it
    ASSERT_GE(sut.factor(), 0.0);
    // dτ is the mean of the factor over the cycle: between its ends.
    ASSERT_LE(dtau, std::max(prev, sut.factor()) * dt + 1e-18);
    ASSERT_GE(dtau, std::min(prev, sut.factor()) * dt - 1e-18);
    tau += dtau;
    prev = sut.factor();
  }
  EXPECT_EQ(sut.factor(), 0.0);   // exactly
  EXPECT_NEAR(tau, 0.25, 1e-12);  // ∫ (1 − 2t) over 0.5 s, then nothing
  // Back up to 0.6: 0.3 s, path time 0.09 s over it, then 0.6 per second.
  ASSERT_TRUE(sut.set_target(0.6));
  tau = 0.0;
  for (int i = 0; i < 1000; ++i) tau += sut.step(0.001);  // 1 s
  EXPECT_EQ(sut.factor(), 0.6);
  EXPECT_NEAR(tau, 0.09 + 0.6 * 0.7, 1e-12);
}

TEST(TimeScale, TargetChangesMidRampAndAtFullSpeed) {
  TimeScale sut(4.0);
  EXPECT_EQ(sut.max_rate(), 4.0);
  double tau = 0.0;
  for (int i = 0; i < 100; ++i) tau += sut.step(0.001);  // at 1: path time = loop time
  EXPECT_NEAR(tau, 0.1, 1e-15);
  ASSERT_TRUE(sut.set_target(0.2));
  for (int i = 0; i < 100; ++i) sut.step(0.001);  // halfway down: 0.6
  EXPECT_NEAR(sut.factor(), 0.6, 1e-12);
  ASSERT_TRUE(sut.set_target(1.0));  // turns around without a step
  double prev = sut.factor();
  for (int i = 0; i < 200; ++i) {
    sut.step(0.001);
    ASSERT_GE(sut.factor(), prev);
    ASSERT_LE(sut.factor() - prev, 4.0 * 0.001 * (1 + 1e-12));
    prev = sut.factor();
  }
  EXPECT_EQ(sut.factor(), 1.0);
}

TEST(TimeScale, ClampsAndRejects) {
  TimeScale sut;
  EXPECT_TRUE(sut.set_target(1.5));
  EXPECT_EQ(sut.target(), 1.0);
  EXPECT_TRUE(sut.set_target(-0.2));
  EXPECT_EQ(sut.target(), 0.0);
  EXPECT_TRUE(sut.set_target(std::numeric_limits<double>::infinity()));
  EXPECT_EQ(sut.target(), 1.0);
  EXPECT_TRUE(sut.set_target(0.3));
  EXPECT_FALSE(sut.set_target(NAN));
  EXPECT_EQ(sut.target(), 0.3);
  EXPECT_FALSE(sut.reset(NAN));
  EXPECT_EQ(sut.factor(), 1.0);
  EXPECT_TRUE(sut.reset(0.5));
  EXPECT_EQ(sut.factor(), 0.5);
  EXPECT_FALSE(sut.set_max_rate(0.0));
  EXPECT_FALSE(sut.set_max_rate(-1.0));
  EXPECT_FALSE(sut.set_max_rate(NAN));
  EXPECT_EQ(sut.max_rate(), 2.0);
  EXPECT_EQ(TimeScale(NAN).max_rate(), 2.0);
  for (const double dt : {0.0, -1.0, double{NAN}, std::numeric_limits<double>::infinity()}) {
    EXPECT_EQ(sut.step(dt), 0.0);
  }
  EXPECT_EQ(sut.factor(), 0.5);
  // An unlimited rate steps the factor.
  ASSERT_TRUE(sut.set_max_rate(std::numeric_limits<double>::infinity()));
  ASSERT_TRUE(sut.set_target(0.1));
  EXPECT_NEAR(sut.step(0.001), 0.1 * 0.001, 1e-18);
  EXPECT_EQ(sut.factor(), 0.1);
}

TEST(TimeScale, StepsDoNotAllocate) {
  TimeScale sut;
  tau::test::AllocationCounter counter;
  double tau = 0.0;
  for (int i = 0; i < 10000; ++i) {
    if (i % 700 == 0) (void)sut.set_target((i % 3) * 0.5);
    tau += sut.step(0.001);
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_GT(tau, 0.0);
}

}  // namespace
