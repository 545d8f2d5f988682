#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "support/alloc_counter.hpp"
#include "tau/motion/linear_move.hpp"

namespace {

using tau::motion::LinearMove;
using tau::motion::PathLimits;
using tau::motion::PlanStatus;
using tau::motion::Vec3;

TEST(LinearMove, LongMoveIsTrapezoidalAndEndsAtTheGoal) {
  LinearMove sut;
  const Vec3 a(1.3, -0.2, 0.0), b(1.3, 0.3, 0.1);
  ASSERT_EQ(sut.plan(a, b, PathLimits{0.2, 1.0}), PlanStatus::kOk);
  const double length = (b - a).norm();
  // 0.2 s to accelerate (0.02 m), cruise, 0.2 s to stop.
  EXPECT_NEAR(sut.duration_s(), 0.4 + (length - 0.04) / 0.2, 1e-12);
  EXPECT_NEAR(sut.speed(0.1), 0.1, 1e-12);
  EXPECT_NEAR(sut.speed(sut.duration_s() / 2), 0.2, 1e-12);
  EXPECT_LT((sut.position(sut.duration_s()) - b).norm(), 1e-12);
  EXPECT_LT((sut.position(-1.0) - a).norm(), 1e-15);
  EXPECT_LT((sut.position(1e9) - b).norm(), 1e-12);
}

TEST(LinearMove, ShortMoveIsTriangularAndNeverExceedsTheLimits) {
  LinearMove sut;
  const Vec3 a(1.3, 0.0, 0.0), b(1.301, 0.0, 0.0);  // 1 mm
  ASSERT_EQ(sut.plan(a, b, PathLimits{0.5, 2.0}), PlanStatus::kOk);
  EXPECT_NEAR(sut.duration_s(), 2.0 * std::sqrt(0.001 / 2.0), 1e-12);
  double prev_v = 0.0;
  const double dt = 1e-4;
  for (double t = 0; t <= sut.duration_s(); t += dt) {
    const double v = sut.speed(t);
    EXPECT_LE(v, std::sqrt(0.001 * 2.0) + 1e-12);
    EXPECT_LE(std::abs(v - prev_v), 2.0 * dt + 1e-9);
    prev_v = v;
  }
  EXPECT_LT((sut.end_position() - b).norm(), 1e-12);
}

TEST(LinearMove, PathStaysOnTheLineAndIsMonotonic) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 50; ++k) {
    const Vec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    LinearMove sut;
    ASSERT_EQ(sut.plan(a, b, PathLimits{0.3, 1.5}), PlanStatus::kOk);
    double prev = -1.0;
    for (int i = 0; i <= 200; ++i) {
      const double t = sut.duration_s() * i / 200.0;
      const Vec3 p = sut.position(t);
      const double along = (p - a).dot((b - a).normalized());
      EXPECT_LT(((p - a) - along * (b - a).normalized()).norm(), 1e-12);
      EXPECT_GE(along, prev - 1e-15);
      prev = along;
    }
  }
}

TEST(LinearMove, StopDeceleratesToRestOnThePathBeforeTheGoal) {
  LinearMove sut;
  const Vec3 a(1.2, 0.0, 0.0), b(1.2, 0.5, 0.0);
  ASSERT_EQ(sut.plan(a, b, PathLimits{0.25, 1.0}), PlanStatus::kOk);
  const double t_stop = 1.0;  // cruising at 0.25 m/s
  const double s_at_stop = sut.distance(t_stop);
  sut.stop(t_stop);
  EXPECT_NEAR(sut.duration_s(), t_stop + 0.25, 1e-12);
  EXPECT_NEAR(sut.distance(sut.duration_s()), s_at_stop + 0.25 * 0.25 / 2.0, 1e-12);
  EXPECT_NEAR(sut.speed(t_stop + 0.125), 0.125, 1e-12);
  EXPECT_LT(sut.end_position().y(), b.y());
  EXPECT_NEAR(sut.end_position().x(), 1.2, 1e-15);
  // Continuous position across the stop.
  EXPECT_NEAR(sut.distance(t_stop - 1e-9), sut.distance(t_stop + 1e-9), 1e-9);
}

TEST(LinearMove, StopWhileAcceleratingAndAfterTheEnd) {
  LinearMove sut;
  ASSERT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{0.5, 1.0}), PlanStatus::kOk);
  sut.stop(0.2);  // v = 0.2
  EXPECT_NEAR(sut.duration_s(), 0.4, 1e-12);
  EXPECT_NEAR(sut.end_position().x(), 0.02 + 0.02, 1e-12);
  const double end = sut.duration_s();
  sut.stop(end + 1.0);  // at rest: no effect
  EXPECT_DOUBLE_EQ(sut.duration_s(), end);
}

TEST(LinearMove, RejectsBadInput) {
  LinearMove sut;
  EXPECT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{0.0, 1.0}),
            PlanStatus::kInvalidLimits);
  EXPECT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{0.1, -1.0}),
            PlanStatus::kInvalidLimits);
  EXPECT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{NAN, 1.0}),
            PlanStatus::kInvalidLimits);
  EXPECT_EQ(sut.plan(Vec3(0, NAN, 0), Vec3(1, 0, 0), PathLimits{}), PlanStatus::kNonFinite);
  ASSERT_EQ(sut.plan(Vec3(1, 2, 3), Vec3(1, 2, 3), PathLimits{}), PlanStatus::kOk);
  EXPECT_EQ(sut.duration_s(), 0.0);
  EXPECT_EQ(sut.position(0.5), Vec3(1, 2, 3));
}

TEST(LinearMove, PlanAndSampleDoNotAllocate) {
  LinearMove sut;
  tau::test::AllocationCounter counter;
  double acc = 0.0;
  for (int i = 0; i < 1000; ++i) {
    (void)sut.plan(Vec3(1.2, 0, 0), Vec3(1.3, 0.1 * i / 1000.0, 0), PathLimits{});
    acc += sut.position(0.01 * i).sum();
    if (i % 100 == 0) sut.stop(0.05);
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
