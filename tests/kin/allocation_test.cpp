#include <gtest/gtest.h>

#include <utility>

#include "rt_calls.hpp"
#include "support/alloc_counter.hpp"

namespace {

using namespace tau::kin;

// The control-path functions are noexcept (checked at compile time).
static_assert(noexcept(nominal_ik(std::declval<const Geometry&>(), std::declval<const Vec3&>())));
static_assert(noexcept(nominal_ik(std::declval<const Geometry&>(), std::declval<const Vec3&>(), std::declval<const Geometry&>().branches)));
static_assert(noexcept(nominal_fk(std::declval<const Geometry&>(), std::declval<const Vec3&>())));
static_assert(noexcept(nominal_fk(std::declval<const Geometry&>(), std::declval<const Vec3&>(), AssemblyMode::kPlateBelow)));
static_assert(noexcept(nominal_pose(std::declval<const Geometry&>(), std::declval<const Vec3&>(), std::declval<Pose&>())));
static_assert(noexcept(residuals(std::declval<const ParamVector&>(), std::declval<const Vec3&>(), std::declval<const Pose&>())));
static_assert(noexcept(jacobian_pose(std::declval<const ParamVector&>(), std::declval<const Vec3&>(), std::declval<const Pose&>())));
static_assert(noexcept(jacobian_params(std::declval<const ParamVector&>(), std::declval<const Vec3&>(), std::declval<const Pose&>())));
static_assert(noexcept(jacobian_joints(std::declval<const ParamVector&>(), std::declval<const Vec3&>(), std::declval<const Pose&>())));
static_assert(noexcept(sensitivity(std::declval<const ParamVector&>(), std::declval<const Vec3&>(), std::declval<const Pose&>(), std::declval<Mat6xP&>(), std::declval<Mat3xP&>())));
static_assert(noexcept(joint_jacobian(std::declval<const ParamVector&>(), std::declval<const Vec3&>(), std::declval<const Pose&>(), std::declval<Mat3&>())));
static_assert(noexcept(full_fk(std::declval<const ParamVector&>(), std::declval<const Vec3&>(), std::declval<const Pose&>())));
static_assert(noexcept(full_fk(std::declval<const Geometry&>(), std::declval<const Vec3&>())));
static_assert(noexcept(full_ik(std::declval<const Geometry&>(), std::declval<const Vec3&>())));
static_assert(noexcept(full_ik(std::declval<const ParamVector&>(), std::declval<const Vec3&>(), std::declval<const Vec3&>(), std::declval<const Pose&>())));
static_assert(noexcept(jacobian_approximation(std::declval<const Geometry&>(), std::declval<const Vec3&>())));
static_assert(noexcept(tcp_of_pose(std::declval<const ParamVector&>(), 0.0, std::declval<const Pose&>())));
static_assert(noexcept(std::declval<const Geometry&>().within_limits(std::declval<const Vec3&>())));

TEST(KinRealTime, NoFunctionOnTheControlPathAllocates) {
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

TEST(KinRealTime, TheCounterSeesAnAllocation) {
  const tau::test::AllocationCounter sut;
  double* p = new double[63];
  asm volatile("" : : "g"(p) : "memory");  // keep the compiler from eliding the pair
  const std::size_t counted = sut.count();
  delete[] p;
  EXPECT_GE(counted, 1u);
}

}  // namespace
