// Compensation with the kinematic model at tau-ref-1: exact nodes, the accuracy goal over the
// whole workspace, refusal of a table built for another geometry, the real-time inverse.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"
#include "tau/calib/calibration.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/kinematics.hpp"

namespace {

namespace kin = tau::kin;
namespace comp = tau::comp;
namespace calib = tau::calib;

// The scenario: all 63 parameters in error, σ = 0.5 mm / 0.5 mrad, seeded.
kin::Geometry real_robot(std::uint64_t seed = 2) {
  kin::Geometry g = kin::reference_geometry();
  calib::randomize_errors(g, 0.5e-3, 0.5e-3, seed);
  return g;
}

// A sub-box of the workspace for the tests that are not about the whole table.
comp::GridSpec small_grid(const kin::Geometry& g) {
  comp::GridSpec s = comp::grid_for(g, 0.05);
  s.phi_min_rad = -0.2;
  s.phi_max_rad = 0.25;
  return s;
}

// Built once: the tests that use it are about behaviour, not accuracy (coarse 50 mm grid).
const comp::Table& small_table() {
  static const kin::Geometry g = real_robot();
  static const comp::Table t = comp::Table::build(
      small_grid(g), kin::geometry_hash(g),
      [](const Eigen::Vector3d& x) { return comp::exact_correction(g, x); });
  return t;
}

double tcp_error(const kin::Geometry& real, const kin::Vec3& theta, const kin::Vec3& target) {
  const kin::FullFkResult fk = kin::full_fk(real, theta);
  EXPECT_EQ(fk.status, kin::Status::kOk);
  return (fk.tcp_m - target).norm();
}

const kin::InverseOptions kTcpOffsetStart{.start = kin::IkStart::kTcpOffsetPose};

TEST(Compensation, ExactInverseAgreesWithTheKinematicsAndSolvesTheFullModel) {
  const kin::Geometry real = real_robot();
  for (const kin::Vec3& x : calib::random_workspace_points(real, 200, 1)) {
    const kin::FullIkResult sut = kin::full_ik(real, x, kTcpOffsetStart);
    ASSERT_EQ(sut.status, kin::Status::kOk);
    const kin::Vec3 theta = sut.theta_rad;
    EXPECT_LT(tcp_error(real, theta, x), 1e-12);
    const kin::FullIkResult ref = kin::full_ik(real, x);
    ASSERT_EQ(ref.status, kin::Status::kOk);
    EXPECT_LT((ref.theta_rad - theta).cwiseAbs().maxCoeff(), 1e-12);
  }
  // Just above the workspace (a table's ghost nodes) the closed-form FK picks the mirror
  // assembly; the exact inverse still finds the real one.
  const kin::Vec3 above = kin::Workspace::to_cartesian(1.46, -2.62, 0.22);
  EXPECT_NE(kin::full_ik(real, above).status, kin::Status::kOk);
  const kin::FullIkResult sut = kin::full_ik(real, above, kTcpOffsetStart);
  ASSERT_TRUE(sut.status == kin::Status::kOk || sut.status == kin::Status::kOutsideJointLimits)
      << kin::to_string(sut.status);
  const kin::Vec3 theta = sut.theta_rad;
  const kin::Vec3 t(real.nominal(kin::tcp_index(0)), real.nominal(kin::tcp_index(1)),
                    real.nominal(kin::tcp_index(2)));
  kin::Pose start = kin::Pose::Zero();
  start.head<3>() = above - kin::plate_rotation(theta(0), start) * t;
  const kin::FullFkResult fk = kin::full_fk(real.actual(), theta, start);
  ASSERT_EQ(fk.status, kin::Status::kOk);
  EXPECT_LT((fk.tcp_m - above).norm(), 1e-12);
  EXPECT_LT((theta - kin::nominal_ik(real, above).theta_rad).norm(), 0.02);
}

TEST(Compensation, FirstOrderCorrectionIsExactForTinyErrors) {
  kin::Geometry g = kin::reference_geometry();
  g.add_error("link1.L", 1e-6);
  g.add_error("arm2.off", -2e-6);
  g.add_error("tcp.z", 1e-6);
  for (const kin::Vec3& x : calib::random_workspace_points(g, 50, 2)) {
    kin::Vec3 d;
    ASSERT_TRUE(comp::first_order_correction(g, x, d));
    const kin::Vec3 exact = comp::exact_correction(g, x);
    EXPECT_LT((d - exact).norm(), 1e-3 * exact.norm());
  }
}

// The shipped grid's accuracy: not run by the asan preset (CMakePresets.json), where building
// the default grid made it 110 s long, the preset's tests 131 s instead of 77 in CI; the same
// code (build_table on two threads,
// compensated_ik, first_order_correction) runs under ASan on coarse grids in CalibVerify and
// the tests here, and this goal is checked by every other build.
TEST(Compensation, TableMeetsTheAccuracyGoalOverTheWholeWorkspace) {
  const kin::Geometry real = real_robot();
  const comp::Table table = comp::build_table(real);  // default grid, both cores
  EXPECT_LE(table.payload_bytes(), 16U * 1000U * 1000U);
  EXPECT_EQ(table.geometry_hash(), kin::geometry_hash(real));

  double none = 0.0;
  double first = 0.0;
  double tab = 0.0;
  double tab_sum = 0.0;
  const std::vector<kin::Vec3> points = calib::random_workspace_points(real, 3000, 3);
  for (const kin::Vec3& x : points) {
    const kin::IkResult nominal = kin::nominal_ik(real, x);
    ASSERT_EQ(nominal.status, kin::Status::kOk);
    kin::Vec3 d;
    ASSERT_TRUE(comp::first_order_correction(real, x, d));
    kin::Vec3 theta;
    ASSERT_EQ(comp::compensated_ik(table, real, x, theta), comp::CompStatus::kOk);
    none = std::max(none, tcp_error(real, nominal.theta_rad, x));
    first = std::max(first, tcp_error(real, kin::Vec3(nominal.theta_rad + d), x));
    const double e = tcp_error(real, theta, x);
    tab = std::max(tab, e);
    tab_sum += e * e;
  }
  // The corners of the box, where the field curves most.
  const kin::Workspace& w = real.workspace;
  for (double r : {w.radius_min_m, w.radius_max_m})
    for (double a : {w.azimuth_min_rad, 0.0, w.azimuth_max_rad})
      for (double z : {w.z_min_m, w.z_max_m}) {
        const kin::Vec3 x = kin::Workspace::to_cartesian(r, a, z);
        kin::Vec3 theta;
        ASSERT_EQ(comp::compensated_ik(table, real, x, theta), comp::CompStatus::kOk);
        tab = std::max(tab, tcp_error(real, theta, x));
      }
  RecordProperty("none_max_um", std::to_string(none * 1e6));
  RecordProperty("first_order_max_um", std::to_string(first * 1e6));
  RecordProperty("table_max_um", std::to_string(tab * 1e6));
  std::printf("max TCP error: none %.1f um, first-order %.2f um, table %.4f um (RMS %.5f um)\n",
              none * 1e6, first * 1e6, tab * 1e6, std::sqrt(tab_sum / static_cast<double>(points.size())) * 1e6);
  EXPECT_LE(tab, 0.05e-6);
  // The scenario of the design note: millimetres uncompensated, ≈ 13 µm first-order.
  EXPECT_GT(none, 1e-3);
  EXPECT_GT(first, 5e-6);
  EXPECT_LT(first, 30e-6);
}

TEST(Compensation, TableForAnotherGeometryIsRefused) {
  const kin::Geometry real = real_robot();
  const comp::Table& table = small_table();
  const std::string path = ::testing::TempDir() + "/tau_comp_test_table.bin";
  table.save(path);
  EXPECT_NO_THROW((void)comp::load_table(path, real));
  kin::Geometry other = real;
  other.add_error("link3.L", 1e-6);
  try {
    (void)comp::load_table(path, other);
    FAIL() << "accepted a table of another geometry";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("built for geometry"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)comp::load_table(path, kin::reference_geometry()), std::runtime_error);
  std::remove(path.c_str());
}

TEST(Compensation, CompensatedIkReportsWhatItCannotDo) {
  const kin::Geometry real = real_robot();
  const comp::Table& table = small_table();
  kin::Vec3 theta;
  // Inside the table.
  EXPECT_EQ(comp::compensated_ik(table, real, kin::Vec3(1.35, 0.0, 0.0), theta), comp::CompStatus::kOk);
  // Reachable but outside the table's box: the uncompensated IK comes back.
  const kin::Vec3 outside = kin::Workspace::to_cartesian(1.35, 1.0, 0.0);
  EXPECT_EQ(comp::compensated_ik(table, real, outside, theta), comp::CompStatus::kOutsideTable);
  EXPECT_EQ(theta, kin::nominal_ik(real, outside).theta_rad);
  EXPECT_EQ(comp::compensated_ik(table, real, kin::Vec3(4.0, 0.0, 0.0), theta), comp::CompStatus::kUnreachable);
  EXPECT_EQ(comp::compensated_ik(table, real, kin::Vec3(std::nan(""), 0.0, 0.0), theta),
            comp::CompStatus::kUnreachable);
  EXPECT_STREQ(comp::to_string(comp::CompStatus::kOutsideTable), "outside the compensation table");
}

TEST(Compensation, CompensatedIkDoesNotAllocate) {
  const kin::Geometry real = real_robot();
  const comp::Table& table = small_table();
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<kin::Vec3> targets;
  for (int i = 0; i < 1000; ++i)
    targets.push_back(kin::Workspace::to_cartesian(1.2 + 0.3 * u(rng), -0.2 + 0.45 * u(rng), -0.2 + 0.4 * u(rng)));
  targets.emplace_back(4.0, 0.0, 0.0);
  int ok = 0;
  tau::test::AllocationCounter counter;
  for (const kin::Vec3& x : targets) {
    kin::Vec3 theta;
    ok += comp::compensated_ik(table, real, x, theta) == comp::CompStatus::kOk ? 1 : 0;
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_EQ(ok, 1000);
}

}  // namespace
