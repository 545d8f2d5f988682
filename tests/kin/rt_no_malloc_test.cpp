// The real-time functions against tau_kin_rtcheck: the library compiled with
// EIGEN_RUNTIME_NO_MALLOC and assertions on, so a heap allocation inside Eigen aborts.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include "rt_calls.hpp"
#include "support/alloc_counter.hpp"

#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "this test must be built with EIGEN_RUNTIME_NO_MALLOC"
#endif

namespace {

using namespace tau::kin;

TEST(KinRealTimeNoMalloc, EigenNeverAllocatesOnTheControlPath) {
  Geometry geo = reference_geometry();
  geo.add_error("link4.uy", 7e-4);
  geo.add_error("arm1.off", 1e-3);
  test::RtRun run;
  std::size_t allocations = 0;
  {
    const tau::test::AllocationCounter counter;
    Eigen::internal::set_is_malloc_allowed(false);
    run = test::exercise_rt_functions(geo, 50);
    Eigen::internal::set_is_malloc_allowed(true);
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(run.failures, 0);
  EXPECT_TRUE(std::isfinite(run.checksum));
}

TEST(KinRealTimeNoMallocDeathTest, TheEigenCheckIsLive) {
  // Proves the guard above can fail: a dynamic Eigen matrix aborts while malloc is forbidden.
  EXPECT_DEATH(
      {
        Eigen::internal::set_is_malloc_allowed(false);
        Eigen::MatrixXd m(8, 8);
        m.setZero();
      },
      "heap allocation is forbidden");
}

}  // namespace
