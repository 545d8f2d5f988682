#include "tau/loop/histogram.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "support/alloc_counter.hpp"

namespace {

using tau::loop::DurationHistogram;

TEST(DurationHistogram, QuantilesToTheMicrosecondAndOutliersInTheirOwnBucket) {
  DurationHistogram sut;
  EXPECT_EQ(sut.quantile_ns(0.5), 0);
  tau::test::AllocationCounter counter;
  for (int i = 0; i < 99; ++i) sut.record(50'300);  // 50.3 us
  sut.record(9'000'000);                            // one 9 ms outlier
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_EQ(sut.count(), 100U);
  EXPECT_EQ(sut.quantile_ns(0.5), 51'000);  // the bucket's upper bound
  EXPECT_EQ(sut.quantile_ns(0.99), 51'000);
  EXPECT_EQ(sut.quantile_ns(1.0), 9'000'000);  // its bucket's bound, capped by the maximum
  EXPECT_EQ(sut.max_ns(), 9'000'000);
  EXPECT_EQ(sut.bucket(50), 99U);  // [50, 51) us
  EXPECT_EQ(sut.bucket(51), 0U);
  const std::size_t nine_ms = DurationHistogram::index_of_us(9000);
  EXPECT_EQ(sut.bucket(nine_ms), 1U);                          // not in the overflow
  EXPECT_EQ(sut.bucket(DurationHistogram::kBuckets), 0U);      // the overflow is empty
  EXPECT_EQ(sut.bucket(DurationHistogram::kBuckets + 1), 0U);  // past the end: none, no UB
  sut.record(-5);  // a clock step backwards counts as 0
  EXPECT_EQ(sut.count(), 101U);
  EXPECT_EQ(sut.bucket(0), 1U);
  sut.clear();
  EXPECT_EQ(sut.count(), 0U);
  EXPECT_EQ(sut.max_ns(), 0);
}

TEST(DurationHistogram, PercentilesOfASpread) {
  DurationHistogram sut;
  for (int us = 1; us <= 1000; ++us) sut.record(us * 1000 - 1);
  EXPECT_EQ(sut.quantile_ns(0.5), 500'000);
  EXPECT_EQ(sut.quantile_ns(0.99), 990'000);
  EXPECT_EQ(sut.quantile_ns(1.0), 999'999);
}

// The buckets tile [0, kRangeUs) without gap or overlap, 1 us wide below 1024 us and at most
// 1/64 of their lower bound above.
TEST(DurationHistogram, BucketsTileTheRange) {
  EXPECT_EQ(DurationHistogram::kBuckets, 2048U);
  EXPECT_EQ(DurationHistogram::kRangeNs, 67'108'864'000);
  EXPECT_EQ(DurationHistogram::lower_us(0), 0);
  for (std::size_t i = 0; i < DurationHistogram::kBuckets; ++i) {
    const std::int64_t lo = DurationHistogram::lower_us(i);
    const std::int64_t hi = DurationHistogram::upper_us(i);
    ASSERT_LT(lo, hi) << "bucket " << i;
    if (i + 1 < DurationHistogram::kBuckets) {
      ASSERT_EQ(hi, DurationHistogram::lower_us(i + 1)) << "bucket " << i;
    }
    if (i < DurationHistogram::kLinearBuckets) {
      ASSERT_EQ(hi - lo, 1) << "bucket " << i;
    } else {
      ASSERT_LE((hi - lo) * 64, lo) << "bucket " << i;
    }
    ASSERT_EQ(DurationHistogram::index_of_us(static_cast<std::uint64_t>(lo)), i);
    ASSERT_EQ(DurationHistogram::index_of_us(static_cast<std::uint64_t>(hi - 1)), i);
  }
  EXPECT_EQ(DurationHistogram::upper_us(DurationHistogram::kBuckets - 1),
            DurationHistogram::kRangeUs);
  EXPECT_EQ(DurationHistogram::index_of_us(DurationHistogram::kRangeUs),
            DurationHistogram::kBuckets);
  EXPECT_EQ(DurationHistogram::index_of_us(UINT64_MAX), DurationHistogram::kBuckets);
}

// A guest stalled for about a second per cycle (a run printed "compute time p50 1195851 us",
// the overflow's maximum posing as the median): the percentiles are real, within 1.6 %.
TEST(DurationHistogram, SecondsLongCyclesHaveRealPercentiles) {
  DurationHistogram sut;
  for (int i = 0; i < 40; ++i) sut.record(50'000);                        // 50 us
  for (int i = 0; i < 60; ++i) sut.record(1'000'000'000 + i * 5'000'000);  // 1.0 .. 1.295 s
  sut.record(1'195'851'000);
  const DurationHistogram::Quantile p50 = sut.quantile(0.5);
  EXPECT_FALSE(p50.at_least);
  // The exact median of the 101 samples is the 51st: 1.05 s.
  EXPECT_GE(p50.ns, 1'050'000'000);
  EXPECT_LE(p50.ns, 1'050'000'000 + 1'050'000'000 / 64);
  const DurationHistogram::Quantile p99 = sut.quantile(0.99);
  EXPECT_FALSE(p99.at_least);
  EXPECT_GE(p99.ns, 1'290'000'000);
  EXPECT_LE(p99.ns, 1'295'000'000);  // capped by the maximum
  EXPECT_EQ(sut.quantile(0.1).ns, 51'000);
}

// Past 67 s the percentile is only known to be at least the range: it says so, and gives the
// range, not the largest value.
TEST(DurationHistogram, TheOverflowIsALowerBoundNeverAValue) {
  DurationHistogram sut;
  for (int i = 0; i < 10; ++i) sut.record(100'000);
  for (int i = 0; i < 90; ++i) sut.record(120'000'000'000);  // 120 s
  EXPECT_EQ(sut.bucket(DurationHistogram::kBuckets), 90U);
  const DurationHistogram::Quantile p50 = sut.quantile(0.5);
  EXPECT_TRUE(p50.at_least);
  EXPECT_EQ(p50.ns, DurationHistogram::kRangeNs);
  EXPECT_EQ(sut.quantile_ns(0.99), DurationHistogram::kRangeNs);
  EXPECT_EQ(sut.max_ns(), 120'000'000'000);
  const DurationHistogram::Quantile p05 = sut.quantile(0.05);
  EXPECT_FALSE(p05.at_least);
  EXPECT_EQ(p05.ns, 101'000);  // its bucket's upper bound
}

// Seeded random durations spread log-uniformly over 1 us .. 30 s: every percentile read off
// the buckets is at or above the exact one and within its bucket's width (1 us, or 1/64).
TEST(DurationHistogram, PercentilesAgreeWithSortingOverSixDecades) {
  std::mt19937_64 rng(24);
  std::uniform_real_distribution<double> log_us(0.0, std::log10(30e6));
  DurationHistogram sut;
  std::vector<std::int64_t> values;
  for (int i = 0; i < 20000; ++i) {
    const auto ns = static_cast<std::int64_t>(std::pow(10.0, log_us(rng)) * 1000.0);
    values.push_back(ns);
    sut.record(ns);
  }
  std::sort(values.begin(), values.end());
  for (const double q : {0.01, 0.1, 0.5, 0.9, 0.99, 0.999, 1.0}) {
    const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(values.size())));
    const std::int64_t exact = values[std::max<std::size_t>(rank, 1) - 1];
    const DurationHistogram::Quantile got = sut.quantile(q);
    EXPECT_FALSE(got.at_least) << q;
    EXPECT_GE(got.ns, exact) << "q " << q;
    EXPECT_LE(got.ns, exact + std::max<std::int64_t>(1000, exact / 64)) << "q " << q;
  }
}

TEST(DurationHistogram, RecordingNeverAllocates) {
  auto sut = std::make_unique<DurationHistogram>();
  tau::test::AllocationCounter counter;
  for (std::int64_t ns = 1; ns < 200'000'000'000; ns = ns * 3 + 7) sut->record(ns);
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_GT(sut->bucket(DurationHistogram::kBuckets), 0U);
}

}  // namespace
