#include <gtest/gtest.h>

#include <cmath>
#include <limits>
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

// Samples the stop from t_stop to the end: the deceleration never above max_decel, the jerk
// never above max_jerk (finite differences, skipped for an unlimited jerk), the speed never
// rising once the acceleration is not positive, at rest at the end.
void expect_stop_within(const LinearMove& sut, double t_stop, double max_decel, double max_jerk,
                        const char* what) {
  const int n = 4000;
  const double span = sut.duration_s() - t_stop;
  if (!(span > 0.0)) return;
  const double dt = span / n;
  double prev_v = sut.speed(t_stop);
  double prev_a = sut.acceleration(t_stop);
  for (int i = 1; i <= n + 2; ++i) {
    const double t = t_stop + dt * i;
    const double v = sut.speed(t);
    const double a = sut.acceleration(t);
    ASSERT_GE(a, -max_decel * (1 + 1e-12)) << what << " t=" << t;
    if (std::isfinite(max_jerk)) {
      ASSERT_LE(std::abs(a - prev_a), max_jerk * dt * (1 + 1e-6) + 1e-12 * max_decel)
          << what << " t=" << t;
    }
    if (prev_a <= 0.0) {
      ASSERT_LE(v, prev_v) << what << " t=" << t;
    }
    prev_v = v;
    prev_a = a;
  }
  EXPECT_EQ(sut.speed(sut.duration_s()), 0.0) << what;
  EXPECT_EQ(sut.acceleration(sut.duration_s()), 0.0) << what;
}

TEST(LinearMove, StopWithGivenLimitsIgnoresATinyPlannedAcceleration) {
  // Moves planned with absurdly low limits (1e-300) take 1e150 s and more; a stop with the
  // controller's limits must end within v/d + d/j (plus a/j to release a positive
  // acceleration), whatever phase the plan is in, its own deceleration included.
  const Vec3 a(0.2, 0.0, 0.0), b(0.2, 1.0, 0.0);
  for (const PathLimits& l : {PathLimits{0.5, 1e-300}, PathLimits{0.5, 1e-300, 20.0},
                              PathLimits{1e-300, 0.5, 20.0}, PathLimits{1e-300, 0.5},
                              PathLimits{0.5, 1.0, 1e-300}}) {
    LinearMove plan;
    ASSERT_EQ(plan.plan(a, b, l), PlanStatus::kOk);
    for (const double stop_decel : {2.0, 0.05}) {
      for (const double stop_jerk : {50.0, std::numeric_limits<double>::infinity()}) {
        // At fixed times (seconds into a 1e150 s acceleration) and at fractions of the plan.
        for (const double f : {0.0, -1e-3, -1.0, -10.0, -1e3, 1e-160, 0.01, 0.3, 0.5, 0.7, 0.9,
                               0.999}) {
          const double t_stop = f < 0.0 ? -f : f * plan.duration_s();
          LinearMove sut = plan;
          const double s0 = sut.distance(t_stop);
          const double v0 = sut.speed(t_stop);
          const double a0 = sut.acceleration(t_stop);
          sut.stop(t_stop, stop_decel, stop_jerk);
          const double release = a0 > 0.0 ? a0 / stop_jerk : 0.0;
          const double bound = release + v0 / stop_decel + stop_decel / stop_jerk;
          // Beyond t_stop only what the resolution of t_stop (1e134 s at 1e150 s) hides.
          const double resolution = 4.0 * std::numeric_limits<double>::epsilon() * t_stop;
          EXPECT_LE(sut.duration_s() - t_stop, bound * (1 + 1e-9) + resolution)
              << "f=" << f << " a=" << l.max_accel_m_s2 << " v=" << l.max_speed_m_s;
          EXPECT_EQ(sut.distance(t_stop), s0);
          EXPECT_LE(sut.distance(sut.duration_s()), (b - a).norm());
          EXPECT_NEAR(sut.distance(sut.duration_s()), s0, v0 * bound * (1 + 1e-9) + 1e-15);
          expect_stop_within(sut, t_stop, std::max(stop_decel, std::abs(a0)), stop_jerk, "tiny");
        }
      }
    }
  }
  // 1e-300 m/s² with no jerk limit, stopped at t = 1 s with 2 m/s² and 50 m/s³ (v = 1e-300):
  // 2·sqrt(v/j) to rest.
  LinearMove sut;
  ASSERT_EQ(sut.plan(a, b, PathLimits{0.5, 1e-300}), PlanStatus::kOk);
  sut.stop(1.0, 2.0, 50.0);
  EXPECT_LE(sut.duration_s(), 1.0 + 2.0 / 50.0);
  EXPECT_EQ(sut.speed(sut.duration_s()), 0.0);
}

TEST(LinearMove, StopWithGivenLimitsReplacesASlowerPlannedDeceleration) {
  // Planned at 0.1 m/s² and 2 m/s³: 0.25 m/s is shed in 2.55 s. Stopped inside that
  // deceleration with 1 m/s² and 20 m/s³: replaced, continuous, within the given limits.
  const PathLimits l{0.25, 0.1, 2.0};
  const Vec3 a(1.2, 0.0, 0.0), b(1.2, 0.9, 0.0);
  LinearMove plan;
  ASSERT_EQ(plan.plan(a, b, l), PlanStatus::kOk);
  const double t_decel = plan.duration_s() - 2.55;  // the planned deceleration starts
  ASSERT_NEAR(plan.speed(t_decel), 0.25, 1e-12);
  for (const double into : {0.0, 0.02, 0.05, 1.0, 2.5, 2.53}) {
    const double t_stop = t_decel + into;
    LinearMove sut = plan;
    const double s0 = sut.distance(t_stop);
    const double v0 = sut.speed(t_stop);
    const double a0 = sut.acceleration(t_stop);
    ASSERT_LE(a0, 0.0);
    sut.stop(t_stop, 1.0, 20.0);
    EXPECT_LT(sut.duration_s(), plan.duration_s()) << into;
    EXPECT_LE(sut.duration_s() - t_stop, v0 / 1.0 + 1.0 / 20.0 + 1e-12) << into;
    EXPECT_NEAR(sut.distance(t_stop), s0, 1e-15);
    EXPECT_NEAR(sut.speed(t_stop + 1e-9), v0, 1e-9);
    EXPECT_NEAR(sut.acceleration(t_stop + 1e-9), a0, 1e-7);
    EXPECT_LE(sut.distance(sut.duration_s()), plan.distance(plan.duration_s()));
    expect_within_limits(sut, PathLimits{0.25, 1.0, 20.0}, "replaced");
    expect_stop_within(sut, t_stop, 1.0, 20.0, "replaced");
    // The same stop again, or one with the planned limits: nothing changes.
    const double end = sut.duration_s();
    sut.stop(t_stop + 0.001, 1.0, 20.0);
    EXPECT_EQ(sut.duration_s(), end);
    sut.stop(t_stop + 0.002);
    EXPECT_EQ(sut.duration_s(), end);
  }
  // From cruise (2.55 s to 3.6 s) at 0.25 m/s with a = 0: jerk 0.05 s, hold 0.2 s, jerk 0.05 s.
  LinearMove sut = plan;
  ASSERT_NEAR(sut.speed(3.0), 0.25, 1e-12);
  sut.stop(3.0, 1.0, 20.0);
  EXPECT_NEAR(sut.duration_s(), 3.0 + 0.25 + 0.05, 1e-12);
  EXPECT_NEAR(sut.acceleration(3.1), -1.0, 1e-12);
  // A stop with the planned limits during the planned deceleration has no effect.
  sut = plan;
  sut.stop(t_decel + 1.0);
  EXPECT_EQ(sut.duration_s(), plan.duration_s());
}

TEST(LinearMove, StopWithLowerLimitsThanPlanned) {
  const PathLimits l{0.25, 2.0, 40.0};
  const Vec3 a(1.2, 0.0, 0.0), b(1.2, 0.5, 0.0);
  LinearMove plan;
  ASSERT_EQ(plan.plan(a, b, l), PlanStatus::kOk);
  // Cruising: the given 0.5 m/s² and 10 m/s³, not the planned 2 and 40.
  LinearMove sut = plan;
  const double s1 = sut.distance(1.0);
  sut.stop(1.0, 0.5, 10.0);
  EXPECT_NEAR(sut.duration_s(), 1.0 + 0.25 / 0.5 + 0.5 / 10.0, 1e-12);
  EXPECT_NEAR(sut.distance(sut.duration_s()), s1 + 0.5 * 0.25 * (0.5 + 0.05), 1e-12);
  EXPECT_NEAR(sut.acceleration(1.3), -0.5, 1e-12);
  expect_stop_within(sut, 1.0, 0.5, 10.0, "lower");
  // While accelerating: the acceleration is brought to zero at the given jerk first.
  sut = plan;
  const double a_peak_t = 0.1;  // inside the hold at 2 m/s²
  ASSERT_NEAR(sut.acceleration(a_peak_t), 2.0, 1e-12);
  sut.stop(a_peak_t, 0.5, 10.0);
  EXPECT_NEAR(sut.acceleration(a_peak_t + 0.1), 1.0, 1e-12);
  EXPECT_NEAR(sut.acceleration(a_peak_t + 0.2), 0.0, 1e-12);
  expect_stop_within(sut, a_peak_t + 0.2, 0.5, 10.0, "lower, accelerating");
  // Late in the cruise the lower limits would carry the TCP past the goal: the move goes on to
  // its goal with its planned deceleration instead.
  const double t_decel = plan.duration_s() - (0.25 / 2.0 + 2.0 / 40.0);
  sut = plan;
  sut.stop(t_decel - 0.01, 0.5, 10.0);
  EXPECT_EQ(sut.duration_s(), plan.duration_s());
  EXPECT_LT((sut.end_position() - b).norm(), 1e-12);
  // During the planned (faster) deceleration: no effect.
  sut = plan;
  sut.stop(t_decel + 0.05, 0.5, 10.0);
  EXPECT_EQ(sut.duration_s(), plan.duration_s());
}

TEST(LinearMove, StopWithInvalidLimitsUsesThePlannedOnes) {
  const PathLimits l{0.25, 1.0, 20.0};
  LinearMove plan;
  ASSERT_EQ(plan.plan(Vec3(0, 0, 0), Vec3(0.5, 0, 0), l), PlanStatus::kOk);
  LinearMove reference = plan;
  reference.stop(1.0);
  const double inf = std::numeric_limits<double>::infinity();
  for (const double d : {0.0, -1.0, inf, -inf, double{NAN}}) {
    for (const double j : {0.0, -5.0, double{NAN}}) {
      LinearMove sut = plan;
      sut.stop(1.0, d, j);
      EXPECT_EQ(sut.duration_s(), reference.duration_s()) << d << " " << j;
      EXPECT_EQ(sut.end_position(), reference.end_position()) << d << " " << j;
    }
  }
  // Each limit on its own: a valid jerk with an invalid deceleration, and the reverse.
  LinearMove sut = plan;
  sut.stop(1.0, NAN, 10.0);  // 1 m/s², 10 m/s³: 0.1 + 0.25 + ... = v/d + d/j
  EXPECT_NEAR(sut.duration_s(), 1.0 + 0.25 + 0.1, 1e-12);
  sut = plan;
  sut.stop(1.0, 0.5, -1.0);  // 0.5 m/s², 20 m/s³
  EXPECT_NEAR(sut.duration_s(), 1.0 + 0.5 + 0.025, 1e-12);
  // An infinite jerk is valid: the deceleration steps.
  sut = plan;
  sut.stop(1.0, 0.5, inf);
  EXPECT_NEAR(sut.duration_s(), 1.5, 1e-12);
  EXPECT_NEAR(sut.acceleration(1.0 + 1e-12), -0.5, 1e-12);
  // NaN time, and a stop after the end: no effect.
  sut = plan;
  sut.stop(NAN, 1.0, 20.0);
  EXPECT_EQ(sut.duration_s(), plan.duration_s());
  sut.stop(plan.duration_s(), 1.0, 20.0);
  EXPECT_EQ(sut.duration_s(), plan.duration_s());
}

TEST(LinearMove, RepeatedFasterStopsStayContinuousAndBounded) {
  // Every stop with higher limits than the last replaces the deceleration under way until the
  // phases run out; the profile stays continuous and within the highest limits throughout.
  const PathLimits l{0.2, 0.05, 1.0};
  LinearMove sut;
  ASSERT_EQ(sut.plan(Vec3(0, 0, 0), Vec3(0, 0, 2.0), l), PlanStatus::kOk);
  double t = 5.0;  // cruising
  double decel = 0.05;
  double jerk = 1.0;
  double prev_end = sut.duration_s();
  int replaced = 0;
  for (int i = 0; i < 12; ++i) {
    const double s0 = sut.distance(t);
    const double v0 = sut.speed(t);
    const double a0 = sut.acceleration(t);
    sut.stop(t, decel, jerk);
    EXPECT_LE(sut.duration_s(), prev_end);
    if (sut.duration_s() < prev_end) ++replaced;
    EXPECT_NEAR(sut.distance(t), s0, 1e-12);
    EXPECT_NEAR(sut.speed(t + 1e-9), v0, 1e-8);
    EXPECT_NEAR(sut.acceleration(t + 1e-9), a0, 1e-7);
    expect_stop_within(sut, t, decel, jerk, "repeated");
    prev_end = sut.duration_s();
    t += 0.3 * (sut.duration_s() - t);
    decel *= 1.5;
    jerk *= 1.5;
  }
  EXPECT_GE(replaced, 4);   // two are guaranteed room
  EXPECT_LT(replaced, 12);  // the phases ran out: the deceleration under way was kept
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
    if (i % 100 == 50) sut.stop(0.05, 2.0, 30.0);
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
