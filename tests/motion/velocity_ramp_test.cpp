#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <random>

#include "support/alloc_counter.hpp"
#include "tau/motion/velocity_ramp.hpp"

namespace {

using tau::motion::Vec3;
using tau::motion::VelocityLimits;
using tau::motion::VelocityRamp;

constexpr double kDt = 0.001;

// One step, checked: |Δv| within max_accel·dt, Δv along the error before the step (no
// sideways component), position continuous (moved by at most the larger speed times dt).
void checked_step(VelocityRamp& sut, double dt) {
  const Vec3 v0 = sut.velocity();
  const Vec3 p0 = sut.position();
  const Vec3 error = sut.target() - v0;
  sut.step(dt);
  const Vec3 dv = sut.velocity() - v0;
  ASSERT_LE(dv.norm(), sut.limits().max_accel_m_s2 * dt * (1 + 1e-12));
  if (error.norm() > 0.0) {
    ASSERT_LE(dv.cross(error.normalized()).norm(), 1e-15);
    ASSERT_GE(dv.dot(error), 0.0);
  }
  ASSERT_LE((sut.position() - p0).norm(),
            std::max(v0.norm(), sut.velocity().norm()) * dt * (1 + 1e-12) + 1e-18);
}

TEST(VelocityRamp, RampsUpToTheTargetWithinTheAccelerationAndHoldsIt) {
  VelocityRamp sut;
  ASSERT_TRUE(sut.set_limits(VelocityLimits{0.5, 2.0}));
  ASSERT_TRUE(sut.reset(Vec3(1.3, 0.0, 0.2)));
  const Vec3 target(0.2, 0.1, -0.05);
  ASSERT_TRUE(sut.set_target(target));
  const double t_reach = target.norm() / 2.0;  // 0.115 s
  int steps = 0;
  while (sut.velocity() != target && steps < 10000) {
    checked_step(sut, kDt);
    ++steps;
  }
  EXPECT_EQ(steps, static_cast<int>(std::ceil(t_reach / kDt)));
  EXPECT_EQ(sut.velocity(), target);  // exactly
  // The exact integral: a ramp for t_reach, then the target.
  const double t = steps * kDt;
  const Vec3 expected = Vec3(1.3, 0.0, 0.2) + target * (t - t_reach / 2.0);
  EXPECT_LT((sut.position() - expected).norm(), 1e-14);
  for (int i = 0; i < 100; ++i) checked_step(sut, kDt);
  EXPECT_EQ(sut.velocity(), target);
  EXPECT_LT((sut.position() - (expected + target * 0.1)).norm(), 1e-14);
  EXPECT_FALSE(sut.at_rest());
}

TEST(VelocityRamp, TargetIsClampedToTheSpeedLimitAlongItsDirection) {
  VelocityRamp sut;
  ASSERT_TRUE(sut.set_limits(VelocityLimits{0.25, 1.0}));
  ASSERT_TRUE(sut.set_target(Vec3(3.0, 0.0, 4.0)));
  EXPECT_NEAR(sut.target().norm(), 0.25, 1e-15);
  EXPECT_LT((sut.target() - Vec3(0.15, 0.0, 0.2)).norm(), 1e-15);
  for (int i = 0; i < 1000; ++i) {
    checked_step(sut, kDt);
    ASSERT_LE(sut.velocity().norm(), 0.25 * (1 + 1e-12));
  }
  // A lower speed limit clamps the target at once; the velocity follows within max_accel.
  ASSERT_TRUE(sut.set_limits(VelocityLimits{0.1, 1.0}));
  EXPECT_NEAR(sut.target().norm(), 0.1, 1e-15);
  for (int i = 0; i < 200; ++i) checked_step(sut, kDt);
  EXPECT_NEAR(sut.velocity().norm(), 0.1, 1e-15);
}

TEST(VelocityRamp, BrakesToExactlyZeroAtThePredictedStoppingPoint) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  std::uniform_real_distribution<double> jitter(0.8e-3, 1.2e-3);
  for (int k = 0; k < 50; ++k) {
    VelocityRamp sut;
    ASSERT_TRUE(sut.set_limits(VelocityLimits{0.5, 1.5}));
    const Vec3 v0(u(rng), u(rng), u(rng));
    ASSERT_TRUE(sut.reset(Vec3(1.2, 0.1, 0.3), v0));  // the target is zero now
    EXPECT_TRUE(sut.target().isZero(0.0));
    EXPECT_NEAR(sut.stopping_distance(), v0.squaredNorm() / 3.0, 1e-15);
    const Vec3 predicted = sut.stopping_point();
    double speed = v0.norm();
    int steps = 0;
    while (!sut.at_rest() && steps < 100000) {
      checked_step(sut, k % 2 ? jitter(rng) : kDt);  // uneven cycles on odd k
      ASSERT_LE(sut.velocity().norm(), speed);       // never speeds up while braking
      speed = sut.velocity().norm();
      // The remaining stopping point is the same all the way down.
      ASSERT_LT((sut.stopping_point() - predicted).norm(), 1e-14);
      ++steps;
    }
    EXPECT_TRUE(sut.velocity().isZero(0.0));
    EXPECT_LE(steps, static_cast<int>(std::ceil(v0.norm() / (1.5 * 0.8e-3))));
    EXPECT_LT((sut.position() - predicted).norm(), 1e-14) << k;
    // At rest it stays there.
    const Vec3 p = sut.position();
    for (int i = 0; i < 10; ++i) sut.step(kDt);
    EXPECT_EQ(sut.position(), p);
    EXPECT_TRUE(sut.at_rest());
  }
}

TEST(VelocityRamp, ChangingDirectionMidwayMovesStraightInVelocitySpace) {
  VelocityRamp sut;
  ASSERT_TRUE(sut.set_limits(VelocityLimits{0.25, 1.0}));
  ASSERT_TRUE(sut.reset(Vec3::Zero()));
  ASSERT_TRUE(sut.set_target(Vec3(0.2, 0.0, 0.0)));
  for (int i = 0; i < 100; ++i) checked_step(sut, kDt);  // halfway: v = (0.1, 0, 0)
  EXPECT_NEAR(sut.velocity().x(), 0.1, 1e-15);
  // Now a right angle: from (0.1, 0, 0) to (0, 0.2, 0) along the error, each component
  // monotonic, none beyond its target (no overshoot), reached exactly.
  const Vec3 target(0.0, 0.2, 0.0);
  ASSERT_TRUE(sut.set_target(target));
  double prev_x = sut.velocity().x();
  double prev_y = sut.velocity().y();
  int steps = 0;
  while (sut.velocity() != target && steps < 10000) {
    checked_step(sut, kDt);
    const Vec3 v = sut.velocity();
    ASSERT_LE(v.x(), prev_x);
    ASSERT_GE(v.x(), 0.0);
    ASSERT_GE(v.y(), prev_y);
    ASSERT_LE(v.y(), 0.2);
    ASSERT_EQ(v.z(), 0.0);
    prev_x = v.x();
    prev_y = v.y();
    ++steps;
  }
  EXPECT_EQ(steps, static_cast<int>(std::ceil(std::hypot(0.1, 0.2) / kDt)));
  EXPECT_EQ(sut.velocity(), target);
  // Reversal: through zero and out the other way without a sideways excursion.
  ASSERT_TRUE(sut.set_target(-target));
  for (int i = 0; i < 500; ++i) {
    checked_step(sut, kDt);
    ASSERT_EQ(sut.velocity().x(), 0.0);
  }
  EXPECT_EQ(sut.velocity(), -target);
}

TEST(VelocityRamp, RejectsInvalidInput) {
  VelocityRamp sut;
  ASSERT_TRUE(sut.reset(Vec3(1, 2, 3), Vec3(0.1, 0, 0)));
  ASSERT_TRUE(sut.set_target(Vec3(0.2, 0, 0)));
  EXPECT_FALSE(sut.set_target(Vec3(NAN, 0, 0)));
  EXPECT_FALSE(sut.set_target(Vec3(0, INFINITY, 0)));
  EXPECT_EQ(sut.target(), Vec3(0.2, 0, 0));
  EXPECT_FALSE(sut.reset(Vec3(NAN, 0, 0)));
  EXPECT_FALSE(sut.reset(Vec3(0, 0, 0), Vec3(0, 0, INFINITY)));
  EXPECT_EQ(sut.position(), Vec3(1, 2, 3));
  EXPECT_EQ(sut.velocity(), Vec3(0.1, 0, 0));
  for (const VelocityLimits& l : {VelocityLimits{0.0, 1.0}, VelocityLimits{0.1, -1.0},
                                  VelocityLimits{NAN, 1.0}, VelocityLimits{0.1, INFINITY}}) {
    EXPECT_FALSE(sut.set_limits(l));
  }
  EXPECT_EQ(sut.limits().max_speed_m_s, VelocityLimits{}.max_speed_m_s);
  for (const double dt : {0.0, -1e-3, double{NAN}, double{INFINITY}}) sut.step(dt);
  EXPECT_EQ(sut.position(), Vec3(1, 2, 3));
  EXPECT_EQ(sut.velocity(), Vec3(0.1, 0, 0));
  sut.stop();
  EXPECT_TRUE(sut.target().isZero(0.0));
}

TEST(VelocityRamp, StepsDoNotAllocate) {
  VelocityRamp sut;
  (void)sut.reset(Vec3(1.2, 0, 0));
  tau::test::AllocationCounter counter;
  double acc = 0.0;
  for (int i = 0; i < 10000; ++i) {
    if (i % 500 == 0) (void)sut.set_target(Vec3(0.1 * std::sin(i), 0.1 * std::cos(i), 0.05));
    if (i % 3000 == 0) sut.stop();
    sut.step(kDt);
    acc += sut.stopping_point().sum() + sut.stopping_distance();
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
