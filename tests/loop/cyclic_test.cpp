#include <gtest/gtest.h>

#include <cstdint>
#include <thread>
#include <vector>

#include "support/alloc_counter.hpp"
#include "tau/loop/cyclic.hpp"
#include "tau/loop/mailbox.hpp"
#include "tau/loop/rt_setup.hpp"

namespace {

using tau::loop::CyclicTimer;
using tau::loop::SpscRing;

// A deterministic clock: time moves only when the loop sleeps or the test says so.
struct FakeClock {
  std::int64_t* now;
  std::int64_t wake_delay_ns = 0;  // added on every wake-up (scheduling latency)
  std::int64_t now_ns() const noexcept { return *now; }
  void sleep_until_ns(std::int64_t t) const noexcept {
    if (t > *now) *now = t;
    *now += wake_delay_ns;
  }
};

constexpr std::int64_t kPeriod = 1'000'000;  // 1 kHz

TEST(CyclicTimer, DeadlinesAreExactMultiplesOfThePeriod) {
  std::int64_t now = 5'000;
  CyclicTimer<FakeClock> sut(kPeriod, FakeClock{&now});
  sut.start();
  for (int i = 1; i <= 10; ++i) {
    now += 200'000;  // the cycle's work
    EXPECT_EQ(sut.wait_next(), 5'000 + i * kPeriod);
  }
  EXPECT_EQ(sut.stats().cycles, 10U);
  EXPECT_EQ(sut.stats().overruns, 0U);
  EXPECT_EQ(sut.stats().max_compute_ns, 200'000);
}

TEST(CyclicTimer, MeasuresWakeUpLatency) {
  std::int64_t now = 0;
  CyclicTimer<FakeClock> sut(kPeriod, FakeClock{&now, 37'000});
  sut.start();
  for (int i = 0; i < 5; ++i) sut.wait_next();
  EXPECT_EQ(sut.stats().last_latency_ns, 37'000);
  EXPECT_EQ(sut.stats().max_latency_ns, 37'000);
  EXPECT_EQ(sut.stats().sum_latency_ns, 5 * 37'000);
}

TEST(CyclicTimer, OverrunIsCountedAndRephasedWithoutBurst) {
  std::int64_t now = 0;
  CyclicTimer<FakeClock> sut(kPeriod, FakeClock{&now});
  sut.start();
  sut.wait_next();                 // deadline 1 ms
  now += 3 * kPeriod + 250'000;    // the cycle took 3.25 periods
  const std::int64_t late_start = sut.wait_next();
  EXPECT_EQ(late_start, now);      // re-phased: starts now
  EXPECT_EQ(sut.stats().overruns, 1U);
  EXPECT_EQ(sut.stats().missed_periods, 2U);  // deadlines 2 ms and 3 ms were skipped
  // The next cycle is a whole period after the re-phased start, not an immediate catch-up.
  EXPECT_EQ(sut.wait_next(), late_start + kPeriod);
  EXPECT_EQ(sut.stats().overruns, 1U);
}

TEST(CyclicTimer, WaitNextDoesNotAllocate) {
  std::int64_t now = 0;
  CyclicTimer<FakeClock> sut(kPeriod, FakeClock{&now});
  sut.start();
  tau::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) sut.wait_next();
  EXPECT_EQ(counter.count(), 0U);
}

TEST(CyclicTimer, RealClockKeepsItsDeadlines) {
  // Correctness on the real clock: deadlines advance by one period, never go backwards, and
  // every cycle wakes at or after its deadline.
  CyclicTimer<> sut(2'000'000);
  sut.start();
  std::int64_t previous = 0;
  for (int i = 0; i < 20; ++i) {
    const std::int64_t deadline = sut.wait_next();
    EXPECT_GE(tau::loop::MonotonicClock::now_ns(), deadline);
    if (previous != 0) {
      EXPECT_GE(deadline - previous, 2'000'000);
    }
    previous = deadline;
  }
  EXPECT_EQ(sut.stats().cycles, 20U);
  EXPECT_GE(sut.stats().max_latency_ns, 0);
}

TEST(SpscRing, FullRingRefusesAndCounts) {
  SpscRing<int, 4> sut;
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(sut.try_push(i));
  EXPECT_FALSE(sut.try_push(99));
  EXPECT_EQ(sut.rejected(), 1U);
  int v = -1;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(sut.try_pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(sut.try_pop(v));
}

TEST(SpscRing, TwoThreadsLoseNothingAndKeepOrder) {
  struct Msg {
    std::uint64_t seq;
    double payload;
  };
  SpscRing<Msg, 64> sut;
  constexpr std::uint64_t kCount = 200'000;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kCount;) {
      if (sut.try_push(Msg{i, static_cast<double>(i) * 0.5})) ++i;
    }
  });
  std::uint64_t expected = 0;
  Msg m{};
  while (expected < kCount) {
    if (sut.try_pop(m)) {
      ASSERT_EQ(m.seq, expected);
      ASSERT_EQ(m.payload, static_cast<double>(expected) * 0.5);
      ++expected;
    }
  }
  producer.join();
  EXPECT_EQ(expected, kCount);
}

TEST(RtSetup, RejectsBadPriority) {
  tau::loop::RtOptions options;
  options.fifo_priority = 120;
  EXPECT_THROW(tau::loop::setup_realtime(options), std::invalid_argument);
}

TEST(RtSetup, ReportsEveryStepItTried) {
  tau::loop::RtOptions options;
  options.lock_memory = false;  // do not lock the test process
  options.prefault_stack_kib = 64;
  options.fifo_priority = 1;
  const auto report = tau::loop::setup_realtime(options);
  // malloc tuning, stack prefault and the priority each appear exactly once, applied or failed.
  EXPECT_EQ(report.applied.size() + report.failed.size(), 3U);
  sched_param param{};
  param.sched_priority = 0;
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &param);
}

}  // namespace
