#include "tau/calib/verify.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "tau/calib/calibration.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/geometry.hpp"

namespace {

namespace calib = tau::calib;
namespace comp = tau::comp;
namespace kin = tau::kin;

kin::Geometry real_robot() {
  kin::Geometry g = kin::reference_geometry();
  calib::randomize_errors(g, 0.5e-3, 0.5e-3, 2);
  return g;
}

TEST(CalibErrorStats, MaxAndRms) {
  const calib::ErrorStats sut = calib::error_stats({3.0, -4.0, 0.0});
  EXPECT_EQ(sut.max_m, 3.0);  // the errors are magnitudes; a negative one is not a maximum
  EXPECT_DOUBLE_EQ(sut.rms_m, std::sqrt(25.0 / 3.0));
  const calib::ErrorStats empty = calib::error_stats({});
  EXPECT_EQ(empty.max_m, 0.0);
  EXPECT_EQ(empty.rms_m, 0.0);
}

TEST(CalibVerify, TheTableBeatsTheFirstOrderCorrectionWhichBeatsNothing) {
  const kin::Geometry real = real_robot();
  const comp::Table table = comp::build_table(real, 0.1, 2);
  const calib::CompensationCheck sut = calib::verify_compensation(real, table, 150, 3);

  ASSERT_EQ(sut.points.size(), 150U);
  ASSERT_EQ(sut.none_m.size(), 150U);
  ASSERT_EQ(sut.first_order_m.size(), 150U);
  ASSERT_EQ(sut.table_m.size(), 150U);
  const std::vector<kin::Vec3> expected_points = calib::random_workspace_points(real, 150, 3);
  for (std::size_t i = 0; i < sut.points.size(); ++i) EXPECT_EQ(sut.points[i], expected_points[i]);

  EXPECT_EQ(sut.none.max_m, calib::error_stats(sut.none_m).max_m);
  EXPECT_EQ(sut.table.rms_m, calib::error_stats(sut.table_m).rms_m);
  // σ = 0.5 mm / 0.5 mrad: millimetres uncompensated, micrometres first-order, far below with
  // the table even at 0.1 m node spacing.
  EXPECT_GT(sut.none.max_m, 1e-3);
  EXPECT_LT(sut.first_order.max_m, 50e-6);
  EXPECT_LT(sut.table.max_m, 1e-6);
  EXPECT_LT(sut.table.max_m, sut.first_order.max_m);
  EXPECT_LT(sut.first_order.max_m, sut.none.max_m);
}

TEST(CalibVerify, AnotherSeedGivesOtherPointsTheSameSeedTheSame) {
  const kin::Geometry real = real_robot();
  const comp::Table table = comp::build_table(real, 0.1, 2);
  const calib::CompensationCheck a = calib::verify_compensation(real, table, 20, 1);
  const calib::CompensationCheck b = calib::verify_compensation(real, table, 20, 1);
  const calib::CompensationCheck c = calib::verify_compensation(real, table, 20, 2);
  EXPECT_EQ(a.table_m, b.table_m);
  EXPECT_NE(a.points[0], c.points[0]);
}

}  // namespace
