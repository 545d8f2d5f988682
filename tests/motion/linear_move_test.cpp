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

// Samples a profile finely and checks it against its limits: speed, acceleration and jerk
// (from finite differences of the sampled acceleration), continuity, rest at both ends.
void expect_within_limits(const LinearMove& sut, const PathLimits& l, const char* what) {
  const double dt = 1e-5;
  const double tol = 1e-9;
  double prev_a = 0.0;
  double prev_s = 0.0;
  double worst_jerk = 0.0;
  double worst_accel = 0.0;
  for (double t = 0.0; t <= sut.duration_s() + 2 * dt; t += dt) {
    const double v = sut.speed(t);
    const double a = sut.acceleration(t);
    const double s = sut.distance(t);
    ASSERT_LE(v, l.max_speed_m_s * (1 + tol)) << what << " t=" << t;
    ASSERT_GE(s, prev_s - 1e-15) << what << " moves backwards at t=" << t;
    worst_accel = std::max(worst_accel, std::abs(a));
    worst_jerk = std::max(worst_jerk, std::abs(a - prev_a) / dt);
    // Speed is the derivative of the distance (central difference, O(dt²·jerk)).
    if (t > dt) {
      EXPECT_NEAR((sut.distance(t + dt) - sut.distance(t - dt)) / (2 * dt), v, 1e-7)
          << what << " t=" << t;
    }
    prev_a = a;
    prev_s = s;
  }
  EXPECT_LE(worst_accel, l.max_accel_m_s2 * (1 + tol)) << what;
  EXPECT_LE(worst_jerk, l.max_jerk_m_s3 * (1 + 1e-6)) << what;
  EXPECT_EQ(sut.speed(sut.duration_s()), 0.0) << what;
  EXPECT_EQ(sut.acceleration(sut.duration_s()), 0.0) << what;
}

TEST(LinearMove, JerkLimitedLongMoveReachesAllLimitsAndEndsAtTheGoal) {
  LinearMove sut;
  const Vec3 a(1.3, -0.3, 0.0), b(1.3, 0.3, 0.0);
  const PathLimits l{0.25, 1.0, 20.0};
  ASSERT_EQ(sut.plan(a, b, l), PlanStatus::kOk);
  // Ramp to 0.25 m/s: jerk phases of a/j = 0.05 s, a hold of v/a − a/j = 0.2 s; 0.3 s, and it
  // covers v·T/2 = 0.0375 m. Cruise (0.6 − 0.075) / 0.25 = 2.1 s.
  EXPECT_NEAR(sut.duration_s(), 0.3 + 2.1 + 0.3, 1e-12);
  EXPECT_NEAR(sut.acceleration(0.025), 0.5, 1e-12);  // jerk phase: a = j·t
  EXPECT_NEAR(sut.acceleration(0.1), 1.0, 1e-12);    // hold
  EXPECT_NEAR(sut.speed(1.0), 0.25, 1e-12);          // cruise
  EXPECT_NEAR(sut.acceleration(2.55), -1.0, 1e-12);  // decelerating
  EXPECT_LT((sut.end_position() - b).norm(), 1e-12);
  expect_within_limits(sut, l, "long");
}

TEST(LinearMove, JerkLimitedShortMovesLowerSpeedThenAcceleration) {
  // 40 mm: the acceleration limit is reached, the speed limit is not.
  // 2 mm: neither; the profile is four jerk phases.
  for (const double length : {0.04, 0.002, 1e-6}) {
    LinearMove sut;
    const PathLimits l{0.5, 2.0, 20.0};
    ASSERT_EQ(sut.plan(Vec3(1.3, 0, 0), Vec3(1.3, length, 0), l), PlanStatus::kOk);
    EXPECT_NEAR(sut.distance(sut.duration_s()), length, 1e-15);
    double peak = 0.0;
    for (int i = 0; i <= 1000; ++i) peak = std::max(peak, sut.speed(sut.duration_s() * i / 1000));
    EXPECT_LT(peak, 0.5);
    expect_within_limits(sut, l, "short");
  }
  // 2 mm at a = 2, j = 20: v = (L² j / 4)^(1/3), duration 4·sqrt(v/j).
  LinearMove sut;
  ASSERT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(0.002, 0, 0), PathLimits{0.5, 2.0, 20.0}), PlanStatus::kOk);
  const double v = std::cbrt(0.002 * 0.002 * 20.0 / 4.0);
  EXPECT_NEAR(sut.duration_s(), 4.0 * std::sqrt(v / 20.0), 1e-12);
}

TEST(LinearMove, JerkLimitedStopFromEveryPhaseComesToRestSmoothly) {
  const PathLimits l{0.25, 1.0, 20.0};
  const Vec3 a(1.2, 0.0, 0.0), b(1.2, 0.5, 0.0);
  LinearMove plan;
  ASSERT_EQ(plan.plan(a, b, l), PlanStatus::kOk);
  // Inside each acceleration phase, on a phase boundary, cruising, and while decelerating.
  for (const double t_stop : {0.0, 0.02, 0.05, 0.15, 0.25, 0.28, 0.3, 1.0, 2.1, 2.2}) {
    LinearMove sut = plan;
    const double s0 = sut.distance(t_stop);
    const double v0 = sut.speed(t_stop);
    const double a0 = sut.acceleration(t_stop);
    sut.stop(t_stop);
    // The past is unchanged and the state is continuous at the stop.
    EXPECT_NEAR(sut.distance(t_stop), s0, 1e-15);
    EXPECT_NEAR(sut.speed(t_stop + 1e-9), v0, 1e-7);
    EXPECT_NEAR(sut.acceleration(t_stop + 1e-9), a0, 1e-6);
    EXPECT_LE(sut.duration_s(), plan.duration_s() + 1e-12);
    EXPECT_LE(sut.distance(sut.duration_s()), (b - a).norm() + 1e-15);
    expect_within_limits(sut, l, "stop");
    // A second stop changes nothing.
    const double end = sut.duration_s();
    sut.stop(t_stop + 0.01);
    EXPECT_EQ(sut.duration_s(), end);
  }
  // Stopping while cruising: −j for a/j, hold, +j: the same 0.3 s and 0.0375 m as the ramp.
  LinearMove sut = plan;
  const double s_cruise = sut.distance(1.0);
  sut.stop(1.0);
  EXPECT_NEAR(sut.duration_s(), 1.3, 1e-12);
  EXPECT_NEAR(sut.distance(sut.duration_s()), s_cruise + 0.0375, 1e-12);
}

TEST(LinearMove, ExtremeLimitsStayOnTheLineAndWithinItsLength) {
  // Ratios a/j of 1e300 used to overflow the peak-speed formula (a 0.5 m/s cruise planned on a
  // 1 m line with a 1e-300 jerk), and sqrt(dv·j) underflowed to a zero acceleration.
  const double length = 1.0;
  for (const PathLimits& l : {PathLimits{0.5, 1.0, 1e-300}, PathLimits{0.5, 1e-300, 20.0},
                              PathLimits{1e-300, 0.5, 20.0}, PathLimits{0.5, 1e-300},
                              PathLimits{0.5, 1e-300, 1e-300}}) {
    LinearMove sut;
    ASSERT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(length, 0, 0), l), PlanStatus::kOk);
    ASSERT_TRUE(std::isfinite(sut.duration_s()));
    double prev_s = 0.0;
    double peak = 0.0;
    double integral = 0.0;  // of the speed, trapezoidal
    double prev_v = 0.0;
    for (int i = 0; i <= 2000; ++i) {
      const double t = sut.duration_s() * i / 2000.0;
      const double v = sut.speed(t);
      if (i > 0) integral += 0.5 * (v + prev_v) * sut.duration_s() / 2000.0;
      prev_v = v;
      ASSERT_LE(v, l.max_speed_m_s * (1 + 1e-12)) << l.max_accel_m_s2 << " " << l.max_jerk_m_s3;
      ASSERT_LE(std::abs(sut.acceleration(t)), l.max_accel_m_s2 * (1 + 1e-12));
      ASSERT_GE(sut.distance(t), prev_s);
      prev_s = sut.distance(t);
      peak = std::max(peak, v);
    }
    // The profile itself covers the line (not clamped at the goal): the distance integrates
    // the mid-move speed, and the move ends exactly at the goal.
    EXPECT_GT(peak, 0.0);
    EXPECT_NEAR(integral, length, 1e-3);
    EXPECT_NEAR(sut.distance(sut.duration_s() * (1 - 1e-9)), length, 1e-6);
    EXPECT_NEAR(sut.end_position().x(), length, 1e-12);
  }
  // 1 m with a = 1, j = 1e-300: four jerk phases, v = (L²·j/4)^(1/3), duration 4·sqrt(v/j).
  LinearMove sut;
  ASSERT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{0.5, 1.0, 1e-300}), PlanStatus::kOk);
  const double v = std::cbrt(0.25e-300);
  EXPECT_NEAR(sut.speed(sut.duration_s() / 2) / v, 1.0, 1e-12);
  EXPECT_NEAR(sut.duration_s() / (4.0 * std::sqrt(v / 1e-300)), 1.0, 1e-12);
}

TEST(LinearMove, RejectsBadInput) {
  LinearMove sut;
  EXPECT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{0.0, 1.0}),
            PlanStatus::kInvalidLimits);
  EXPECT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{0.1, -1.0}),
            PlanStatus::kInvalidLimits);
  EXPECT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{NAN, 1.0}),
            PlanStatus::kInvalidLimits);
  EXPECT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{0.1, 1.0, 0.0}),
            PlanStatus::kInvalidLimits);
  EXPECT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(1, 0, 0), PathLimits{0.1, 1.0, NAN}),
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
    (void)sut.plan(Vec3(1.2, 0, 0), Vec3(1.3, 0.1 * i / 1000.0, 0), PathLimits{0.25, 1.0, 20.0});
    acc += sut.position(0.01 * i).sum();
    if (i % 100 == 0) sut.stop(0.05);
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
