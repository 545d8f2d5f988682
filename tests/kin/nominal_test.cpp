#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>

#include "support/kin_golden.hpp"
#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/kin/params.hpp"

namespace {

using namespace tau::kin;

Vec3 v3(const std::array<double, 3>& a) { return Vec3(a[0], a[1], a[2]); }

Vec3 random_workspace_point(const Workspace& ws, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> r(ws.radius_min_m, ws.radius_max_m);
  std::uniform_real_distribution<double> az(ws.azimuth_min_rad, ws.azimuth_max_rad);
  std::uniform_real_distribution<double> z(ws.z_min_m, ws.z_max_m);
  const double rr = r(rng), aa = az(rng), zz = z(rng);
  return Workspace::to_cartesian(rr, aa, zz);
}

double angle_diff(double a, double b) { return std::abs(wrap_angle(a - b)); }

TEST(KinNominalIk, MatchesGoldenValues) {
  const Geometry& geo = reference_geometry();
  for (const golden::IkCase& c : golden::kIk) {
    const IkResult sut = nominal_ik(geo, v3(c.tcp));
    ASSERT_EQ(sut.status, Status::kOk);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(sut.theta_rad[i], c.theta[static_cast<std::size_t>(i)], golden::kTolerance)
          << "tcp " << c.tcp[0] << "," << c.tcp[1] << "," << c.tcp[2] << " joint " << i + 1;
    }
  }
}

TEST(KinNominalFk, HomePutsTheTcpNearTheDesignNoteValue) {
  const FkResult sut = nominal_fk(reference_geometry(), Vec3::Zero());
  ASSERT_EQ(sut.status, Status::kOk);
  EXPECT_NEAR(sut.tcp_m.x(), 1.350, 0.001);
  EXPECT_NEAR(sut.tcp_m.y(), 0.0, 0.001);
  EXPECT_NEAR(sut.tcp_m.z(), 0.0, 0.001);
  EXPECT_NEAR((sut.tcp_m - sut.plate_m - Vec3(0, 0, -0.2)).norm(), 0.0, 1e-15);
}

TEST(KinNominalRoundTrip, IkThenFkAndFkThenIkOverTheWorkspace) {
  const Geometry& geo = reference_geometry();
  std::mt19937_64 rng(20261213);
  double worst_tcp = 0.0, worst_theta = 0.0;
  for (int n = 0; n < 5000; ++n) {
    const Vec3 x = random_workspace_point(geo.workspace, rng);
    const IkResult ik = nominal_ik(geo, x);
    ASSERT_EQ(ik.status, Status::kOk) << x.transpose();
    const FkResult fk = nominal_fk(geo, ik.theta_rad);
    ASSERT_EQ(fk.status, Status::kOk);
    worst_tcp = std::max(worst_tcp, (fk.tcp_m - x).norm());
    const IkResult back = nominal_ik(geo, fk.tcp_m);
    ASSERT_EQ(back.status, Status::kOk);
    for (int i = 0; i < 3; ++i) {
      worst_theta = std::max(worst_theta, angle_diff(back.theta_rad[i], ik.theta_rad[i]));
    }
  }
  EXPECT_LE(worst_tcp, 1e-12);
  EXPECT_LE(worst_theta, 1e-12);
}

TEST(KinNominalFk, SolvesAllSixChainsOfTheFullModel) {
  const Geometry& geo = reference_geometry();
  std::mt19937_64 rng(7);
  for (int n = 0; n < 200; ++n) {
    const IkResult ik = nominal_ik(geo, random_workspace_point(geo.workspace, rng));
    ASSERT_EQ(ik.status, Status::kOk);
    Pose pose;
    ASSERT_EQ(nominal_pose(geo, ik.theta_rad, pose), Status::kOk);
    const Vec6 f = residuals(geo.nominal, ik.theta_rad, pose);
    EXPECT_LE(residual_norm_m(geo.nominal, f), 1e-14) << f.transpose();
  }
}

TEST(KinNominalFk, RotationalSymmetryAboutTheColumn) {
  const Geometry& geo = reference_geometry();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> psi_dist(-2.5, 2.5);
  for (int n = 0; n < 200; ++n) {
    const IkResult ik = nominal_ik(geo, random_workspace_point(geo.workspace, rng));
    ASSERT_EQ(ik.status, Status::kOk);
    const double psi = psi_dist(rng);
    const FkResult a = nominal_fk(geo, ik.theta_rad);
    const FkResult b = nominal_fk(geo, ik.theta_rad + psi * Vec3::Ones());
    ASSERT_EQ(a.status, Status::kOk);
    ASSERT_EQ(b.status, Status::kOk);
    const Vec3 rotated = Eigen::AngleAxisd(psi, Vec3::UnitZ()) * a.tcp_m;
    EXPECT_LE((b.tcp_m - rotated).norm(), 1e-12);
  }
}

TEST(KinNominalIk, EveryBranchSolvesTheChains) {
  const Geometry& geo = reference_geometry();
  const Vec3 x(1.3, 0.2, 0.05);
  int ok = 0;
  for (int mask = 0; mask < 8; ++mask) {
    const std::array<Branch, 3> branches{(mask & 1) ? Branch::kMinus : Branch::kPlus,
                                         (mask & 2) ? Branch::kMinus : Branch::kPlus,
                                         (mask & 4) ? Branch::kMinus : Branch::kPlus};
    const IkResult sut = nominal_ik(geo, x, branches);
    ASSERT_TRUE(sut.status == Status::kOk || sut.status == Status::kOutsideJointLimits)
        << to_string(sut.status);
    ok += sut.status == Status::kOk ? 1 : 0;
    // The chains close at p = x − Rz(θ1)·t with the plate yaw locked to arm 1.
    const Vec3 t = geo.nominal.segment<3>(kTcpBlock);
    Pose pose = Pose::Zero();
    pose.head<3>() = x - Eigen::AngleAxisd(sut.theta_rad[0], Vec3::UnitZ()) * t;
    EXPECT_LE(residual_norm_m(geo.nominal, residuals(geo.nominal, sut.theta_rad, pose)), 1e-13)
        << "branch mask " << mask;
  }
  EXPECT_EQ(ok, 1);  // only the working branches stay inside the joint limits
}

TEST(KinNominalRoundTrip, TcpOffsetWithAHorizontalPart) {
  // p depends on θ1 when t has an x/y part; the closed form folds t into chain 1.
  Geometry geo = reference_geometry();
  geo.nominal[tcp_index(0)] = 0.05;
  geo.nominal[tcp_index(1)] = -0.03;
  validate(geo);
  std::mt19937_64 rng(13);
  for (int n = 0; n < 500; ++n) {
    const Vec3 x = random_workspace_point(geo.workspace, rng);
    const IkResult ik = nominal_ik(geo, x);
    ASSERT_EQ(ik.status, Status::kOk) << x.transpose();
    const FkResult fk = nominal_fk(geo, ik.theta_rad);
    ASSERT_EQ(fk.status, Status::kOk);
    EXPECT_LE((fk.tcp_m - x).norm(), 1e-12);
    const FullFkResult full = full_fk(geo, ik.theta_rad);
    ASSERT_EQ(full.status, Status::kOk);
    EXPECT_LE((full.tcp_m - x).norm(), 1e-12);
  }
}

TEST(KinNominalFk, AssemblyModesAreTheTwoMirrorSolutions) {
  const Geometry& geo = reference_geometry();
  const Vec3 theta(0.1, 0.05, 0.12);
  const FkResult below = nominal_fk(geo, theta, AssemblyMode::kPlateBelow);
  const FkResult above = nominal_fk(geo, theta, AssemblyMode::kPlateAbove);
  ASSERT_EQ(below.status, Status::kOk);
  ASSERT_EQ(above.status, Status::kOk);
  EXPECT_LT(below.plate_m.z(), above.plate_m.z() - 0.1);
  for (const FkResult* r : {&below, &above}) {
    Pose pose = Pose::Zero();
    pose.head<3>() = r->plate_m;
    EXPECT_LE(residual_norm_m(geo.nominal, residuals(geo.nominal, theta, pose)), 1e-14);
  }
}

TEST(KinNominalIk, UnreachableOutsideLimitsAndInvalidInputs) {
  const Geometry& geo = reference_geometry();
  EXPECT_EQ(nominal_ik(geo, Vec3(3.0, 0.0, 0.0)).status, Status::kUnreachable);
  EXPECT_EQ(nominal_ik(geo, Vec3(0.5, 0.0, 5.0)).status, Status::kUnreachable);
  EXPECT_EQ(nominal_ik(geo, Vec3(std::nan(""), 0.0, 0.0)).status, Status::kInvalidInput);
  EXPECT_EQ(nominal_ik(geo, Vec3(1.35, 0.0, INFINITY)).status, Status::kInvalidInput);
  // Reachable, but the joints would pass ±170°.
  const IkResult behind = nominal_ik(geo, Vec3(-1.35, 0.0, 0.0));
  EXPECT_EQ(behind.status, Status::kOutsideJointLimits);
  EXPECT_GT(std::abs(behind.theta_rad[0]), 170.0 * std::numbers::pi / 180.0);
}

TEST(KinNominalFk, UnreachableSingularAndInvalidInputs) {
  const Geometry& geo = reference_geometry();
  // Arms 120° apart: the three spheres cannot meet.
  EXPECT_EQ(nominal_fk(geo, Vec3(0.0, 2.1, -2.1)).status, Status::kUnreachable);
  EXPECT_EQ(nominal_fk(geo, Vec3(0.0, std::nan(""), 0.0)).status, Status::kInvalidInput);
  // A degenerate (code-built) design whose sphere centres lie on the column: collinear.
  Geometry degenerate = geo;
  for (int link : {1, 4, 6}) {
    for (LinkParam p : {LinkParam::kUx, LinkParam::kUy, LinkParam::kUz, LinkParam::kWx,
                        LinkParam::kWy, LinkParam::kWz}) {
      degenerate.nominal[link_index(link, p)] = 0.0;
    }
  }
  EXPECT_EQ(nominal_fk(degenerate, Vec3::Zero()).status, Status::kSingular);
  EXPECT_EQ(nominal_ik(degenerate, Vec3(0.0, 0.0, 0.3)).status, Status::kSingular);
}

TEST(KinWrapAngle, MapsToHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrap_angle(0.5), 0.5);
  EXPECT_DOUBLE_EQ(wrap_angle(std::numbers::pi), std::numbers::pi);
  EXPECT_DOUBLE_EQ(wrap_angle(-std::numbers::pi), std::numbers::pi);
  EXPECT_NEAR(wrap_angle(3.0 * std::numbers::pi / 2.0), -std::numbers::pi / 2.0, 1e-15);
  EXPECT_NEAR(wrap_angle(-7.0), -7.0 + 2.0 * std::numbers::pi, 1e-15);
}

}  // namespace
