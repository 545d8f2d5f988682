#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "support/alloc_counter.hpp"
#include "tau/motion/stream_interpolator.hpp"

namespace {

using tau::motion::StreamConfig;
using tau::motion::StreamInterpolator;
using tau::motion::Vec3;
using Push = StreamInterpolator::PushStatus;
using Sample = StreamInterpolator::SampleStatus;

// A circle of 50 mm radius at 0.25 m/s (5 rad/s) in a horizontal plane, as the sender means it.
constexpr double kRadius = 0.05;
constexpr double kOmega = 5.0;
Vec3 circle(double t) {
  return Vec3(1.3 + kRadius * std::cos(kOmega * t), kRadius * std::sin(kOmega * t), 0.2);
}

// The sender's polyline at sender time tau: the points it sent at i·period, interpolated.
Vec3 polyline(double tau, double period) {
  const double i0 = std::floor(tau / period);
  const double t0 = i0 * period;
  const double t1 = (i0 + 1.0) * period;
  const double u = (tau - t0) / (t1 - t0);
  return circle(t0) + u * (circle(t1) - circle(t0));
}

// A stream and a 1 kHz loop. The sender stamps point i with i·period on its clock, which runs
// (1 + drift) times as fast as the loop's; the point arrives at loop time
// offset + i·period/(1 + drift) + jitter. The loop pushes what has arrived, starts playback at
// the first arrival, and samples.
struct StreamRun {
  double period_s = 0.01;
  double delay_s = 0.02;
  double drift = 0.0;
  double jitter_s = 0.0;
  double duration_s = 10.0;
  double stop_after_s = 1e300;  // the sender stops (sender time)
  StreamConfig config{};
  unsigned seed = 1;

  // Results.
  int starved = 0;
  int waiting_after_first_play = 0;
  int refused = 0;
  int max_size = 0;
  double min_lead_s = 1e300;
  double max_lead_s = -1e300;
  double min_rate = 1e300;
  double max_rate = -1e300;
  double max_rate_step = 0.0;
  double max_polyline_error = 0.0;  // sample vs the sender's polyline at the playback time
  double max_circle_error = 0.0;    // sample vs the circle at the playback time
  double final_rate = 1.0;
  double final_lead_s = 0.0;
  double first_arrival_s = 0.0;
  double final_tau_s = 0.0;

  void run() {
    StreamInterpolator sut;
    ASSERT_TRUE(sut.set_config(config));
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> jitter(-jitter_s, jitter_s);
    const double offset = 0.5037;  // sender and loop epochs differ
    long next = 0;
    const auto arrival = [&](long i) {
      return offset + static_cast<double>(i) * period_s / (1.0 + drift) + jitter(rng);
    };
    double next_arrival = arrival(0);
    double prev_rate = 1.0;
    const long cycles = static_cast<long>(duration_s * 1000.0);
    for (long k = 0; k < cycles; ++k) {
      const double now = static_cast<double>(k) * 1e-3;
      while (next_arrival <= now && static_cast<double>(next) * period_s <= stop_after_s) {
        const double t = static_cast<double>(next) * period_s;
        if (sut.push(t, circle(t)) != Push::kOk) ++refused;
        if (!sut.started()) {
          ASSERT_TRUE(sut.start(now, delay_s));
          first_arrival_s = now;
        }
        next_arrival = arrival(++next);
      }
      if (!sut.started()) continue;
      Vec3 p;
      const Sample status = sut.sample(now, p);
      const double tau = sut.playback_time_s();
      if (status == Sample::kStarved) ++starved;
      if (status == Sample::kWaiting && now > first_arrival_s + delay_s + 0.002) {
        ++waiting_after_first_play;
      }
      if (status == Sample::kOk) {
        max_polyline_error = std::max(max_polyline_error, (p - polyline(tau, period_s)).norm());
        max_circle_error = std::max(max_circle_error, (p - circle(tau)).norm());
      }
      max_size = std::max(max_size, sut.size());
      if (status != Sample::kWaiting) {
        min_lead_s = std::min(min_lead_s, sut.lead_s());
        max_lead_s = std::max(max_lead_s, sut.lead_s());
      }
      min_rate = std::min(min_rate, sut.rate());
      max_rate = std::max(max_rate, sut.rate());
      max_rate_step = std::max(max_rate_step, std::abs(sut.rate() - prev_rate));
      prev_rate = sut.rate();
      final_tau_s = tau;
    }
    final_rate = sut.rate();
    final_lead_s = sut.lead_s();
  }
};

TEST(StreamInterpolator, CircleAt100HzReproducesTheCircleWithinTheChordError) {
  StreamRun run;
  run.jitter_s = 0.001;
  run.duration_s = 5.0;
  run.run();
  EXPECT_EQ(run.starved, 0);
  EXPECT_EQ(run.refused, 0);
  EXPECT_EQ(run.waiting_after_first_play, 0);
  // Linear interpolation of a circle: at most the sagitta R·(1 − cos(ω·T/2)) (16 µm here).
  const double sagitta = kRadius * (1.0 - std::cos(kOmega * run.period_s / 2.0));
  EXPECT_LE(run.max_circle_error, sagitta * (1 + 1e-6));
  EXPECT_GT(run.max_circle_error, 0.5 * sagitta);  // it is the interpolation, not a fit
  // Jittered arrivals do not bend the path: every sample lies on the sender's polyline.
  EXPECT_LE(run.max_polyline_error, 1e-13);
  // Playback runs 20 ms behind the first arrival: τ ≈ now − first arrival − delay.
  EXPECT_NEAR(run.final_tau_s, 4.999 - run.first_arrival_s - run.delay_s, 2e-3);
  EXPECT_LE(run.max_size, 5);
}

TEST(StreamInterpolator, SamplesAreContinuousAndPlayTheFirstPointAfterTheDelay) {
  StreamInterpolator sut;
  ASSERT_EQ(sut.push(10.0, circle(0.0)), Push::kOk);
  ASSERT_TRUE(sut.start(100.0, 0.02));
  Vec3 p;
  Vec3 prev = circle(0.0);
  double t_send = 10.01;
  for (int k = 1; k <= 1000; ++k) {
    const double now = 100.0 + k * 1e-3;
    if (now + 1e-9 >= 100.0 + (t_send - 10.0)) {  // points arrive in time, no jitter
      ASSERT_EQ(sut.push(t_send, circle(t_send - 10.0)), Push::kOk);
      t_send += 0.01;
    }
    const Sample s = sut.sample(now, p);
    if (now < 100.02 - 1e-9) {
      ASSERT_EQ(s, Sample::kWaiting) << k;
      ASSERT_EQ(p, circle(0.0));
    } else if (now > 100.02 + 1e-9) {  // (at 100.02 itself, either: rounding of the clock)
      ASSERT_EQ(s, Sample::kOk) << k;
    }
    // 0.25 m/s at 1 kHz: at most 0.25 mm per cycle (chords are shorter than arcs).
    ASSERT_LE((p - prev).norm(), 0.25e-3 * (1 + 1e-6)) << k;
    prev = p;
  }
}

class StreamDrift : public ::testing::TestWithParam<double> {};

TEST_P(StreamDrift, TenMinutesNeverStarveNorOverflowAndTheLeadStaysNearTheDelay) {
  // Three sending rates, each with a delay that covers its period and ±1 ms of jitter.
  struct Case {
    double period_s;
    double delay_s;
  };
  for (const Case c : {Case{0.01, 0.02}, Case{0.004, 0.01}, Case{0.02, 0.035}}) {
    StreamRun run;
    run.period_s = c.period_s;
    run.delay_s = c.delay_s;
    run.drift = GetParam();
    run.jitter_s = 0.001;
    run.duration_s = 600.0;
    run.seed = static_cast<unsigned>(c.period_s * 1e4);
    run.run();
    SCOPED_TRACE(::testing::Message() << "drift " << run.drift << " period " << c.period_s);
    EXPECT_EQ(run.starved, 0);
    EXPECT_EQ(run.refused, 0);
    EXPECT_EQ(run.waiting_after_first_play, 0);
    EXPECT_GT(run.min_lead_s, 0.0);
    // The lead settles within drift/gain (≤ 2 ms) of the delay, less a saw-tooth of a period,
    // plus the jitter; the ring holds a handful of points, far from its capacity.
    EXPECT_LT(run.max_lead_s, c.delay_s + 0.0045);
    EXPECT_NEAR(run.final_lead_s, c.delay_s - c.period_s / 2.0, c.period_s / 2.0 + 0.0035);
    EXPECT_LE(run.max_size, static_cast<int>((c.delay_s + 0.008) / c.period_s) + 3);
    // The rate tracked the drift, within its bounds, in steps of at most 1e-6.
    EXPECT_NEAR(run.final_rate, 1.0 + run.drift, 5e-5);
    EXPECT_GE(run.min_rate, 0.998);
    EXPECT_LE(run.max_rate, 1.002);
    EXPECT_LE(run.max_rate_step, 1e-6 * (1 + 1e-9));
    EXPECT_LE(run.max_polyline_error, 1e-13);
  }
}

INSTANTIATE_TEST_SUITE_P(Ppm, StreamDrift, ::testing::Values(300e-6, -300e-6, 500e-6, -500e-6));

TEST(StreamInterpolator, WithoutRateAdaptationTheDriftStarvesOrLagsTheStream) {
  // The same streams with r = 1: 300 ppm over 10 min is 180 ms of the sender's time.
  StreamConfig fixed;
  fixed.max_rate_deviation = 0.0;
  StreamRun slow;
  slow.drift = -300e-6;
  slow.jitter_s = 0.001;
  slow.duration_s = 600.0;
  slow.config = fixed;
  slow.run();
  EXPECT_GT(slow.starved, 0);
  StreamRun fast = slow;
  fast.drift = 300e-6;
  fast.run();
  EXPECT_GT(fast.max_lead_s, 0.15);  // 170 ms more latency than asked for
}

TEST(StreamInterpolator, JitterOnlyNudgesThePlaybackClock) {
  StreamRun clean;
  clean.duration_s = 60.0;
  clean.drift = 300e-6;
  clean.run();
  StreamRun jittered = clean;
  jittered.jitter_s = 0.001;
  jittered.run();
  // Both play the same polyline; the jitter only moves the measured lead a little.
  EXPECT_LE(jittered.max_polyline_error, 1e-13);
  EXPECT_NEAR(jittered.final_tau_s, clean.final_tau_s, 1e-3);
  EXPECT_LE(jittered.max_rate_step, 1e-6 * (1 + 1e-9));
}

TEST(StreamInterpolator, AStreamThatStopsHoldsTheLastPoint) {
  StreamRun run;
  run.duration_s = 3.0;
  run.stop_after_s = 1.0;  // the last point is 1.0 s of the sender's time
  run.run();
  EXPECT_GT(run.starved, 1000);
  EXPECT_EQ(run.final_tau_s, 1.0);  // waits at the last point, does not run ahead
  EXPECT_EQ(run.final_lead_s, 0.0);

  StreamInterpolator sut;
  ASSERT_EQ(sut.push(0.0, Vec3(1, 2, 3)), Push::kOk);
  ASSERT_EQ(sut.push(0.01, Vec3(1, 2, 4)), Push::kOk);
  ASSERT_TRUE(sut.start(0.0, 0.0));
  Vec3 p;
  EXPECT_EQ(sut.sample(0.005, p), Sample::kOk);
  EXPECT_NEAR(p.z(), 3.5, 1e-12);
  EXPECT_EQ(sut.sample(0.02, p), Sample::kStarved);
  EXPECT_EQ(p, Vec3(1, 2, 4));
  EXPECT_EQ(sut.size(), 1);
  EXPECT_EQ(sut.playback_time_s(), 0.01);
  // The stream resumes: playback continues from where it waited, without a jump.
  ASSERT_EQ(sut.push(0.02, Vec3(1, 2, 5)), Push::kOk);
  EXPECT_EQ(sut.sample(0.025, p), Sample::kOk);
  EXPECT_NEAR(p.z(), 4.5, 1e-6);
}

TEST(StreamInterpolator, RefusesBadPointsAndOverflow) {
  StreamInterpolator sut;
  Vec3 p(9, 9, 9);
  EXPECT_EQ(sut.sample(0.0, p), Sample::kNotStarted);
  EXPECT_EQ(p, Vec3(9, 9, 9));
  EXPECT_FALSE(sut.start(0.0, 0.02));  // nothing to play
  EXPECT_EQ(sut.push(NAN, Vec3(0, 0, 0)), Push::kNonFinite);
  EXPECT_EQ(sut.push(INFINITY, Vec3(0, 0, 0)), Push::kNonFinite);
  EXPECT_EQ(sut.push(0.0, Vec3(0, NAN, 0)), Push::kNonFinite);
  EXPECT_EQ(sut.push(1.0, Vec3(0, 0, 0)), Push::kOk);
  EXPECT_EQ(sut.push(1.0, Vec3(0, 0, 1)), Push::kNotIncreasing);
  EXPECT_EQ(sut.push(0.5, Vec3(0, 0, 1)), Push::kNotIncreasing);
  EXPECT_EQ(sut.size(), 1);
  for (int i = 1; i < StreamInterpolator::kDefaultCapacity; ++i) {
    ASSERT_EQ(sut.push(1.0 + 0.01 * i, Vec3(0, 0, i)), Push::kOk);
  }
  EXPECT_EQ(sut.push(5.0, Vec3(0, 0, 0)), Push::kFull);
  EXPECT_EQ(sut.size(), StreamInterpolator::kDefaultCapacity);
  EXPECT_FALSE(sut.start(0.0, -0.01));
  EXPECT_FALSE(sut.start(NAN, 0.01));
  EXPECT_FALSE(sut.start(0.0, INFINITY));
  EXPECT_FALSE(sut.started());
  // Playing drains the ring; points are dropped as playback passes them.
  ASSERT_TRUE(sut.start(0.0, 0.0));
  EXPECT_EQ(sut.sample(0.105, p), Sample::kOk);
  EXPECT_NEAR(p.z(), 10.5, 1e-9);
  EXPECT_EQ(sut.size(), StreamInterpolator::kDefaultCapacity - 10);
  EXPECT_EQ(sut.push(5.0, Vec3(0, 0, 0)), Push::kOk);
  // Time going backwards or NaN does not move playback.
  const double tau = sut.playback_time_s();
  EXPECT_EQ(sut.sample(0.05, p), Sample::kOk);
  EXPECT_EQ(sut.sample(NAN, p), Sample::kOk);
  EXPECT_EQ(sut.playback_time_s(), tau);
  sut.clear();
  EXPECT_EQ(sut.size(), 0);
  EXPECT_FALSE(sut.started());
  EXPECT_EQ(sut.lead_s(), 0.0);
  EXPECT_EQ(sut.push(0.0, Vec3(0, 0, 0)), Push::kOk);  // any time after clear()
  for (const StreamConfig& c :
       {StreamConfig{-0.001}, StreamConfig{0.2}, StreamConfig{0.002, NAN},
        StreamConfig{0.002, 0.1, 0.0}, StreamConfig{0.002, 0.1, 1.0, 0.0}}) {
    EXPECT_FALSE(sut.set_config(c));
  }
  EXPECT_EQ(sut.config().max_rate_deviation, StreamConfig{}.max_rate_deviation);
}

TEST(StreamInterpolator, PushAndSampleDoNotAllocate) {
  StreamInterpolator sut;
  ASSERT_EQ(sut.push(0.0, circle(0.0)), Push::kOk);
  ASSERT_TRUE(sut.start(0.0, 0.02));
  tau::test::AllocationCounter counter;
  Vec3 p;
  double acc = 0.0;
  for (int k = 1; k < 20000; ++k) {
    if (k % 10 == 0) (void)sut.push(k * 1e-3, circle(k * 1e-3));
    (void)sut.sample(k * 1e-3, p);
    acc += p.sum() + sut.lead_s();
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace

// Issue 24: the ring's size is the configuration's (sized from the stream delay and the
// highest cell rate), allocated once by the constructor; it wraps around correctly.
TEST(StreamInterpolatorCapacity, ARingOfTheConfiguredSizeHoldsThatManyAndWraps) {
  StreamInterpolator sut(377);
  EXPECT_EQ(sut.capacity(), 377);
  for (int i = 0; i < 377; ++i) ASSERT_EQ(sut.push(0.004 * i, Vec3(0, 0, i)), Push::kOk) << i;
  EXPECT_EQ(sut.push(0.004 * 377, Vec3(0, 0, 377)), Push::kFull);
  ASSERT_TRUE(sut.start(0.0, 0.0));
  Vec3 p;
  // Play 100 points' worth, then refill past the end of the storage: the ring wraps.
  EXPECT_EQ(sut.sample(0.4, p), Sample::kOk);
  EXPECT_NEAR(p.z(), 100.0, 1e-9);
  for (int i = 377; i < 477; ++i) ASSERT_EQ(sut.push(0.004 * i, Vec3(0, 0, i)), Push::kOk) << i;
  EXPECT_EQ(sut.size(), 377);
  EXPECT_EQ(sut.sample(1.802, p), Sample::kOk);
  EXPECT_NEAR(p.z(), 450.5, 1e-9);
  EXPECT_EQ(StreamInterpolator(1).capacity(), 2);
  EXPECT_EQ(StreamInterpolator(1 << 30).capacity(), StreamInterpolator::kMaxCapacity);
}
