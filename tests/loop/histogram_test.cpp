#include "tau/loop/histogram.hpp"

#include <gtest/gtest.h>

#include "support/alloc_counter.hpp"

namespace {

using tau::loop::DurationHistogram;

TEST(DurationHistogram, QuantilesToTheMicrosecondAndTheOverflowKeepsItsMaximum) {
  DurationHistogram h;
  EXPECT_EQ(h.quantile_ns(0.5), 0);
  tau::test::AllocationCounter counter;
  for (int i = 0; i < 99; ++i) h.record(50'300);  // 50.3 us
  h.record(9'000'000);                            // one 9 ms outlier, past the buckets
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_EQ(h.count(), 100U);
  EXPECT_EQ(h.quantile_ns(0.5), 51'000);   // the bucket's upper bound
  EXPECT_EQ(h.quantile_ns(0.99), 51'000);
  EXPECT_EQ(h.quantile_ns(1.0), 9'000'000);
  EXPECT_EQ(h.max_ns(), 9'000'000);
  EXPECT_EQ(h.bucket(50), 99U);  // [50, 51) us
  EXPECT_EQ(h.bucket(51), 0U);
  EXPECT_EQ(h.bucket(DurationHistogram::kBuckets), 1U);  // the overflow
  EXPECT_EQ(h.bucket(DurationHistogram::kBuckets + 1), 0U);  // past the end: none, no UB
  h.record(-5);  // a clock step backwards counts as 0
  EXPECT_EQ(h.count(), 101U);
  h.clear();
  EXPECT_EQ(h.count(), 0U);
  EXPECT_EQ(h.max_ns(), 0);
}

TEST(DurationHistogram, PercentilesOfASpread) {
  DurationHistogram h;
  for (int us = 1; us <= 1000; ++us) h.record(us * 1000 - 1);
  EXPECT_EQ(h.quantile_ns(0.5), 500'000);
  EXPECT_EQ(h.quantile_ns(0.99), 990'000);
  EXPECT_EQ(h.quantile_ns(1.0), 999'999);
}

}  // namespace
