// The drives' software position limits (0x607D) from the arm's joint limits and each drive's
// scale: set_position_limits().
#include "tau/service/drive_limits.hpp"

#include <gtest/gtest.h>

#include <numbers>
#include <string>

#include "tau/canopen/units.hpp"
#include "tau/service/config.hpp"

namespace {

using tau::canopen::DriveConfig;
using tau::canopen::MasterConfig;
using tau::canopen::to_rad;

constexpr double kDeg = std::numbers::pi / 180.0;

MasterConfig three_drives() {
  MasterConfig m;
  for (std::uint8_t n = 1; n <= 3; ++n) {
    DriveConfig d;
    d.node_id = n;
    m.drives.push_back(d);
  }
  m.drives[1].scale.zero_offset_counts = 1'000'000;
  return m;
}

tau::kin::JointLimits limits(double lo_deg, double hi_deg) {
  tau::kin::JointLimits l;
  l.theta_min_rad = lo_deg * kDeg;
  l.theta_max_rad = hi_deg * kDeg;
  return l;
}

TEST(DriveLimits, EachDriveStopsTheMarginOutsideTheJointLimitsInItsOwnCounts) {
  MasterConfig m = three_drives();
  tau::service::set_position_limits(m, limits(-60.0, 80.0), 2.0 * kDeg);
  for (const DriveConfig& d : m.drives) {
    // Back in arm radians: the joint limits widened by the margin, to the count.
    const double count_rad = 1.0 / d.scale.counts_per_rad;
    EXPECT_NEAR(to_rad(d.position_limit_min_counts, d.scale), -62.0 * kDeg, count_rad);
    EXPECT_NEAR(to_rad(d.position_limit_max_counts, d.scale), 82.0 * kDeg, count_rad);
    EXPECT_LT(d.position_limit_min_counts, d.position_limit_max_counts);
  }
  // The zero offset moves drive 2's limits by exactly its counts.
  EXPECT_EQ(m.drives[1].position_limit_min_counts - m.drives[0].position_limit_min_counts,
            1'000'000);
  EXPECT_NO_THROW(tau::canopen::validate(m));
}

TEST(DriveLimits, ANegativeMarginWritesNone) {
  MasterConfig m = three_drives();
  tau::service::set_position_limits(m, limits(-60.0, 80.0), 2.0 * kDeg);
  tau::service::set_position_limits(m, limits(-60.0, 80.0), -1.0);
  for (const DriveConfig& d : m.drives) {
    EXPECT_EQ(d.position_limit_min_counts, 0);
    EXPECT_EQ(d.position_limit_max_counts, 0);
  }
}

TEST(DriveLimits, ALimitOutsideInt32CountsIsRefusedNamingTheDrive) {
  MasterConfig m = three_drives();
  m.drives[2].scale.zero_offset_counts = 2'140'000'000;  // + 82 deg = 2.155e9 counts
  try {
    tau::service::set_position_limits(m, limits(-60.0, 80.0), 2.0 * kDeg);
    FAIL() << "no error";
  } catch (const tau::service::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("[drives] drive 3: its position limit at 82.0000 deg"), std::string::npos)
        << what;
    EXPECT_NE(what.find("outside int32 counts"), std::string::npos) << what;
  }
}

}  // namespace
