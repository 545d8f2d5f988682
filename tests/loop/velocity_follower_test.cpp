#include "tau/loop/velocity_follower.hpp"

#include <gtest/gtest.h>

namespace {

using tau::loop::Vec3;
using tau::loop::VelocityFollower;

constexpr double kDt = 0.001;
constexpr std::int64_t kDtNs = 1'000'000;

class VelocityFollowerTest : public ::testing::Test {
 protected:
  const tau::kin::Geometry& g_ = tau::kin::reference_geometry();
  tau::loop::Arm arm_{g_, nullptr};
  VelocityFollower f_;
  std::int64_t now_ = 0;
  Vec3 run(int cycles, double factor = 1.0) {
    Vec3 p = Vec3::Zero();
    for (int i = 0; i < cycles; ++i) p = f_.step(kDt, now_ += kDtNs, factor, arm_);
    return p;
  }
};

TEST_F(VelocityFollowerTest, JogsAtTheCommandedVelocityUntilItsTimeout) {
  const Vec3 start(1.35, 0.0, 0.0);
  f_.start_jog(start);
  f_.jog(Vec3(0.0, 0.05, 0.0), now_ + 500 * kDtNs, {0.25, 1.0});
  run(200);
  EXPECT_NEAR(f_.velocity().y(), 0.05, 1e-9);  // reached after 50 ms at 1 m/s²
  EXPECT_FALSE(f_.done());
  const Vec3 p = run(800);  // past the timeout: ramps down to rest
  EXPECT_TRUE(f_.done());
  EXPECT_FALSE(f_.braking());
  // 0.5 s at about 0.05 m/s plus the ramps: about 25 mm along y, nothing along x or z.
  EXPECT_NEAR(p.y() - start.y(), 0.025, 0.003);
  EXPECT_NEAR(p.x(), start.x(), 1e-12);
  EXPECT_NEAR(p.z(), start.z(), 1e-12);
}

TEST_F(VelocityFollowerTest, TheOverrideScalesTheJog) {
  f_.start_jog(Vec3(1.35, 0.0, 0.0));
  f_.jog(Vec3(0.0, 0.05, 0.0), now_ + 1000 * kDtNs, {0.25, 1.0});
  run(300, 0.5);
  EXPECT_NEAR(f_.velocity().y(), 0.025, 1e-9);
}

TEST_F(VelocityFollowerTest, NeverJogsPastTheWorkspace) {
  const double z_max = g_.workspace.z_max_m;
  f_.start_jog(Vec3(1.35, 0.0, z_max - 0.01));
  f_.jog(Vec3(0.0, 0.0, 0.25), now_ + 1'000'000'000, {0.25, 1.0});
  Vec3 p = Vec3::Zero();
  for (int i = 0; i < 1000; ++i) {
    p = f_.step(kDt, now_ += kDtNs, 1.0, arm_);
    ASSERT_LE(p.z(), z_max + 1e-9) << i;
  }
  EXPECT_TRUE(f_.done());
  EXPECT_GT(p.z(), z_max - 0.01);
}

TEST_F(VelocityFollowerTest, BrakesToRestAtTheStopDeceleration) {
  f_.brake(Vec3(1.35, 0.0, 0.0), Vec3(0.2, 0.0, 0.0), 1.0, 2.0);
  EXPECT_TRUE(f_.braking());
  int cycles = 0;
  while (!f_.done() && cycles < 1000) {
    (void)f_.step(kDt, now_ += kDtNs, 1.0, arm_);
    ++cycles;
  }
  EXPECT_TRUE(f_.done());
  EXPECT_NEAR(cycles, 100, 2);  // 0.2 m/s at 2 m/s²: 0.1 s
}

}  // namespace
