// The allocation counter must see what it claims to see, or every zero-allocation test that
// relies on it proves nothing.
#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"

namespace {

using tau::test::AllocationCounter;

TEST(AllocationCounter, CountsOperatorNew) {
  AllocationCounter sut;
  auto p = std::make_unique<int>(42);
  EXPECT_EQ(sut.count(), 1U);
  EXPECT_EQ(*p, 42);
}

TEST(AllocationCounter, CountsContainerGrowth) {
  std::vector<double> v;
  AllocationCounter sut;
  for (int i = 0; i < 100; ++i) v.push_back(i);
  EXPECT_GE(sut.count(), 1U);
}

TEST(AllocationCounter, CountsMallocWhenHooked) {
  if (!AllocationCounter::malloc_hooked()) {
    // Under ASan the sanitizer owns malloc; the operator new tests above still run.
    EXPECT_FALSE(AllocationCounter::malloc_hooked());
    return;
  }
  AllocationCounter sut;
  void* p = std::malloc(64);
  ASSERT_NE(p, nullptr);
  std::free(p);
  EXPECT_EQ(sut.count(), 1U);
  EXPECT_EQ(sut.frees(), 1U);
}

TEST(AllocationCounter, ZeroForPureArithmetic) {
  double acc = 0.0;
  AllocationCounter sut;
  for (int i = 0; i < 1000; ++i) acc += 1.0 / (1.0 + i);
  EXPECT_EQ(sut.count(), 0U);
  EXPECT_GT(acc, 7.0);
}

TEST(AllocationCounter, NestedCountersBothCount) {
  AllocationCounter outer;
  {
    AllocationCounter inner;
    std::string s(100, 'x');
    EXPECT_EQ(inner.count(), 1U);
  }
  EXPECT_GE(outer.count(), 1U);
}

}  // namespace
