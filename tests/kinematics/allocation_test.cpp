#include <gtest/gtest.h>

#include "rt_calls.hpp"
#include "support/alloc_counter.hpp"

namespace {

using namespace tau::kin;

TEST(RealTime, NoFunctionOnTheControlPathAllocates) {
  Geometry geo = reference_geometry();  // loading allocates: before the counter
  geo.add_error("link1.L", 1e-3);
  geo.add_error("arm2.brx", 5e-4);
  geo.add_error("tcp.y", -2e-4);
  test::RtRun run;
  std::size_t allocations = 0;
  {
    const tau::test::AllocationCounter sut;
    run = test::exercise_rt_functions(geo, 200);
    allocations = sut.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(run.failures, 0);
  EXPECT_TRUE(std::isfinite(run.checksum));
}

TEST(RealTime, TheCounterSeesAnAllocation) {
  const tau::test::AllocationCounter sut;
  double* p = new double[63];
  asm volatile("" : : "g"(p) : "memory");  // keep the compiler from eliding the pair
  const std::size_t counted = sut.count();
  delete[] p;
  EXPECT_GE(counted, 1u);
}

}  // namespace
