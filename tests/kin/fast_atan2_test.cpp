// tau::kin::fast_atan2 against std::atan2: accuracy over every octant, the octant seams, the axes.
#include "tau/kin/fast_atan2.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

namespace {

using tau::kin::fast_atan2;
constexpr double kTolerance = 3e-14;  // rad

TEST(FastAtan2, MatchesAtan2OnRandomPointsInEveryOctant) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> angle(-std::numbers::pi, std::numbers::pi);
  std::uniform_real_distribution<double> radius(1e-3, 3.0);
  double worst = 0.0;
  for (int i = 0; i < 200000; ++i) {
    const double phi = angle(rng);
    const double r = radius(rng);
    const double x = r * std::cos(phi);
    const double y = r * std::sin(phi);
    worst = std::max(worst, std::fabs(fast_atan2(y, x) - std::atan2(y, x)));
  }
  EXPECT_LT(worst, kTolerance);
}

TEST(FastAtan2, IsContinuousAcrossTheReductionSeams) {
  // The seams of the reduction: every multiple of π/8 (π/8 odd multiples switch the
  // polynomial's argument, π/4 multiples swap x and y), approached from both sides.
  for (int k = -8; k <= 8; ++k) {
    for (const double d : {-1e-9, -1e-15, 0.0, 1e-15, 1e-9}) {
      const double phi = k * std::numbers::pi / 8.0 + d;
      const double x = 1.3 * std::cos(phi);
      const double y = 1.3 * std::sin(phi);
      if (std::fabs(std::fabs(phi) - std::numbers::pi) < 1e-6 && std::fabs(y) < 1e-12) continue;  // ±π cut
      EXPECT_NEAR(fast_atan2(y, x), std::atan2(y, x), kTolerance) << "phi " << phi;
    }
  }
}

TEST(FastAtan2, AxesOriginAndNaN) {
  EXPECT_EQ(fast_atan2(0.0, 1.0), 0.0);
  EXPECT_NEAR(fast_atan2(1.0, 0.0), std::numbers::pi / 2, 1e-15);
  EXPECT_NEAR(fast_atan2(-1.0, 0.0), -std::numbers::pi / 2, 1e-15);
  EXPECT_NEAR(fast_atan2(0.0, -1.0), std::numbers::pi, 1e-15);
  EXPECT_NEAR(fast_atan2(-1e-300, -1.0), -std::numbers::pi, 1e-15);
  EXPECT_NEAR(fast_atan2(1.0, 1.0), std::numbers::pi / 4, 1e-15);
  EXPECT_NEAR(fast_atan2(-1.0, -1.0), -3 * std::numbers::pi / 4, 1e-15);
  EXPECT_EQ(fast_atan2(0.0, 0.0), 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(fast_atan2(nan, 1.0)));
  EXPECT_TRUE(std::isnan(fast_atan2(1.0, nan)));
  EXPECT_TRUE(std::isnan(fast_atan2(nan, 0.0)));
  EXPECT_TRUE(std::isnan(fast_atan2(0.0, nan)));
}

TEST(FastAtan2, TinyAndLargeScales) {
  for (const double scale : {1e-200, 1e-8, 1.0, 1e8, 1e200}) {
    for (const double phi : {0.3, 1.2, 2.5, -0.7, -2.9}) {
      const double x = scale * std::cos(phi);
      const double y = scale * std::sin(phi);
      EXPECT_NEAR(fast_atan2(y, x), std::atan2(y, x), kTolerance) << scale << " " << phi;
    }
  }
}

}  // namespace
