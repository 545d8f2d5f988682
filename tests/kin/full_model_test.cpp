#include <gtest/gtest.h>

#include <Eigen/Dense>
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

// ---- an independent implementation of the chains (kinematics.md §1-2), for cross-checks -----
// Written from the design note with Eigen::AngleAxis, sharing no code with the library.
Eigen::Matrix3d rx(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }
Eigen::Matrix3d ry(double a) { return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d rz(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }

Vec6 reference_residuals(const ParamVector& g, const Vec3& theta, const Pose& x) {
  static const int kArmOfLink[6] = {0, 0, 0, 1, 1, 2};
  const Eigen::Matrix3d r_plate = rz(theta[0]) * rx(x[3]) * ry(x[4]) * rz(x[5]);
  Vec6 f;
  for (int j = 0; j < 6; ++j) {
    const int k = kArmOfLink[j];
    const double* a = g.data() + 6 * k;  // bx by bz brx bry off
    const double* l = g.data() + 18 + 7 * j;  // ux uy uz wx wy wz L
    const Eigen::Matrix3d r_arm = rx(a[3]) * ry(a[4]) * rz(theta[k] + a[5]);
    const Vec3 arm_point = Vec3(a[0], a[1], a[2]) + r_arm * Vec3(l[0], l[1], l[2]);
    const Vec3 plate_point = x.head<3>() + r_plate * Vec3(l[3], l[4], l[5]);
    f[j] = (arm_point - plate_point).squaredNorm() - l[6] * l[6];
  }
  return f;
}

Vec3 reference_tcp(const ParamVector& g, const Vec3& theta, const Pose& x) {
  return x.head<3>() + rz(theta[0]) * rx(x[3]) * ry(x[4]) * rz(x[5]) * g.segment<3>(60);
}

// Newton with a central-difference Jacobian of reference_residuals, from the plate-below
// nominal guess: an independent solve of the full forward problem.
Pose reference_solve(const ParamVector& g, const Vec3& theta, Pose x) {
  for (int it = 0; it < 50; ++it) {
    const Vec6 f = reference_residuals(g, theta, x);
    Mat6 j;
    for (int c = 0; c < 6; ++c) {
      Pose xp = x, xm = x;
      const double h = 1e-6;
      xp[c] += h;
      xm[c] -= h;
      j.col(c) = (reference_residuals(g, theta, xp) - reference_residuals(g, theta, xm)) / (2 * h);
    }
    const Vec6 step = j.fullPivLu().solve(f);
    x -= step;
    if (step.norm() < 1e-15) break;
  }
  return x;
}

Geometry with_errors(const std::vector<std::pair<const char*, double>>& add) {
  Geometry geo = reference_geometry();
  for (const auto& [name, delta] : add) geo.add_error(name, delta);
  return geo;
}

// Random errors of the given size in every parameter.
Geometry random_errors(std::mt19937_64& rng, double sigma) {
  Geometry geo = reference_geometry();
  std::normal_distribution<double> n(0.0, sigma);
  for (int i = 0; i < kNumParams; ++i) geo.errors[i] = n(rng);
  return geo;
}

TEST(KinFullModel, ResidualsMatchAnIndependentImplementation) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (int n = 0; n < 50; ++n) {
    const Geometry geo = random_errors(rng, 1e-3);
    const ParamVector g = geo.actual();
    const Vec3 theta(u(rng), u(rng) * 0.5, u(rng) * 0.5);
    Pose x;
    x << 1.3 + u(rng) * 0.1, u(rng), 0.1 + u(rng) * 0.1, u(rng) * 0.01, u(rng) * 0.01, u(rng) * 0.01;
    EXPECT_LE((residuals(g, theta, x) - reference_residuals(g, theta, x)).cwiseAbs().maxCoeff(),
              1e-14);
    EXPECT_LE((tcp_of_pose(g, theta[0], x) - reference_tcp(g, theta, x)).norm(), 1e-15);
  }
}

TEST(KinFullFk, ZeroErrorsReproduceTheClosedForm) {
  const Geometry& geo = reference_geometry();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> az(-2.5, 2.5), r(1.2, 1.5), z(-0.2, 0.2);
  for (int n = 0; n < 200; ++n) {
    const IkResult ik = nominal_ik(geo, Workspace::to_cartesian(r(rng), az(rng), z(rng)));
    ASSERT_EQ(ik.status, Status::kOk);
    const FkResult closed = nominal_fk(geo, ik.theta_rad);
    const FullFkResult sut = full_fk(geo, ik.theta_rad);
    ASSERT_EQ(sut.status, Status::kOk);
    EXPECT_LE(sut.iterations, 1);
    EXPECT_LE((sut.pose.head<3>() - closed.plate_m).norm(), 1e-12);
    EXPECT_LE(sut.pose.tail<3>().cwiseAbs().maxCoeff(), 1e-12);  // α = β = γ = 0
    EXPECT_LE((sut.tcp_m - closed.tcp_m).norm(), 1e-12);
    EXPECT_LE(sut.residual_m, 1e-13);
  }
}

TEST(KinFullFk, MatchesGoldenValues) {
  for (const golden::FullFkCase& c : golden::kFullFk) {
    const Geometry geo = with_errors(c.add);
    const FullFkResult sut = full_fk(geo, v3(c.theta));
    ASSERT_EQ(sut.status, Status::kOk);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(sut.tcp_m[i], c.tcp[static_cast<std::size_t>(i)], golden::kTolerance) << i;
    }
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(sut.pose[i], c.pose[static_cast<std::size_t>(i)], golden::kTolerance) << i;
    }
  }
}

TEST(KinFullFk, ConvergesWithinSixIterationsFor1mmOr1mradInAnyParameter) {
  const Vec3 thetas[] = {Vec3(0, 0, 0), Vec3(0.3, 0.45, 0.2), Vec3(-1.2, -1.35, -1.1),
                         Vec3(2.4, 2.3, 2.55)};
  int worst = 0;
  for (int i = 0; i < kNumParams; ++i) {
    for (double sign : {1.0, -1.0}) {
      Geometry geo = reference_geometry();
      geo.errors[i] = sign * 1e-3;  // 1 mm or 1 mrad
      for (const Vec3& theta : thetas) {
        const FullFkResult sut = full_fk(geo, theta);
        ASSERT_EQ(sut.status, Status::kOk) << param_name(i) << " " << theta.transpose();
        EXPECT_LE(sut.iterations, 6) << param_name(i);
        EXPECT_LE(sut.residual_m, 1e-13);
        worst = std::max(worst, sut.iterations);
        // The answer solves the independent chains.
        EXPECT_LE(reference_residuals(geo.actual(), theta, sut.pose).cwiseAbs().maxCoeff(), 1e-12);
      }
    }
  }
  EXPECT_GE(worst, 2);  // errors really moved the start away from the solution
}

TEST(KinFullFk, AgreesWithAnIndependentSolveToBelowANanometre) {
  std::mt19937_64 rng(17);
  for (int n = 0; n < 20; ++n) {
    const Geometry geo = random_errors(rng, 0.5e-3);
    const Vec3 theta(0.1 * n - 1.0, 0.1 * n - 0.95, 0.1 * n - 1.05);
    const FullFkResult sut = full_fk(geo, theta);
    ASSERT_EQ(sut.status, Status::kOk);
    Pose start = Pose::Zero();
    start.head<3>() = nominal_fk(geo, theta).plate_m;
    const Pose other = reference_solve(geo.actual(), theta, start);
    EXPECT_LE((sut.tcp_m - reference_tcp(geo.actual(), theta, other)).norm(), 1e-9);
    EXPECT_LE((sut.pose - other).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(KinFullFk, RotationalSymmetryWithLinkErrors) {
  // Errors in links, heights, offsets and TCP keep the mechanism symmetric about the column.
  std::mt19937_64 rng(19);
  std::normal_distribution<double> n(0.0, 1e-3);
  Geometry geo = reference_geometry();
  for (int i = kLinkBlock; i < kNumParams; ++i) geo.errors[i] = n(rng);
  for (int arm = 1; arm <= 3; ++arm) {
    geo.errors[arm_index(arm, ArmParam::kBz)] = n(rng);
    geo.errors[arm_index(arm, ArmParam::kOff)] = n(rng);
  }
  const Vec3 theta(0.2, 0.25, 0.1);
  const FullFkResult a = full_fk(geo, theta);
  for (double psi : {-2.0, -0.7, 0.4, 1.9}) {
    const FullFkResult b = full_fk(geo, theta + psi * Vec3::Ones());
    ASSERT_EQ(a.status, Status::kOk);
    ASSERT_EQ(b.status, Status::kOk);
    EXPECT_LE((b.tcp_m - rz(psi) * a.tcp_m).norm(), 1e-12);
    EXPECT_LE((b.pose.tail<3>() - a.pose.tail<3>()).norm(), 1e-12);
  }
}

TEST(KinFullFk, FailureStatuses) {
  Geometry geo = with_errors({{"link1.L", 1e-3}});
  NewtonOptions one;
  one.max_iterations = 1;
  const FullFkResult short_run = full_fk(geo, Vec3::Zero(), one);
  EXPECT_EQ(short_run.status, Status::kNoConvergence);
  EXPECT_EQ(short_run.iterations, 1);
  EXPECT_GT(short_run.residual_m, 1e-13);
  EXPECT_EQ(full_fk(geo, Vec3(0.0, std::nan(""), 0.0)).status, Status::kInvalidInput);
  EXPECT_EQ(full_fk(geo, Vec3(0.0, 2.1, -2.1)).status, Status::kUnreachable);  // no start
  // All plate points at the plate origin: the orientation does not enter the chains, J1 singular.
  ParamVector g = geo.actual();
  for (int link = 1; link <= 6; ++link) {
    for (LinkParam p : {LinkParam::kWx, LinkParam::kWy, LinkParam::kWz}) g[link_index(link, p)] = 0.0;
  }
  Pose start = Pose::Zero();
  start.head<3>() = Vec3(1.0, 0.5, 0.2);
  EXPECT_EQ(full_fk(g, Vec3::Zero(), start).status, Status::kSingular);
  Mat6xP j;
  Mat3xP jt;
  EXPECT_EQ(sensitivity(g, Vec3::Zero(), start, j, jt), Status::kSingular);
  Mat3 jth;
  EXPECT_EQ(joint_jacobian(g, Vec3::Zero(), start, jth), Status::kSingular);
}

// ---- analytic Jacobians against central finite differences ----------------------------------

struct Config {
  ParamVector g;
  Vec3 theta;
  Pose x;
};

Config random_config(std::mt19937_64& rng) {
  const Geometry geo = random_errors(rng, 2e-3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Config c{geo.actual(), Vec3(u(rng), u(rng), u(rng)), Pose::Zero()};
  c.x << 1.3 + 0.1 * u(rng), 0.3 * u(rng), 0.1 * u(rng), 0.05 * u(rng), 0.05 * u(rng), 0.05 * u(rng);
  return c;
}

TEST(KinJacobians, J1AgainstFiniteDifferences) {
  std::mt19937_64 rng(23);
  for (int n = 0; n < 20; ++n) {
    const Config c = random_config(rng);
    const Mat6 sut = jacobian_pose(c.g, c.theta, c.x);
    for (int k = 0; k < 6; ++k) {
      const double h = 1e-6;
      Pose xp = c.x, xm = c.x;
      xp[k] += h;
      xm[k] -= h;
      const Vec6 fd = (residuals(c.g, c.theta, xp) - residuals(c.g, c.theta, xm)) / (2 * h);
      EXPECT_LE((sut.col(k) - fd).cwiseAbs().maxCoeff(), 1e-8) << "column " << k;
    }
  }
}

TEST(KinJacobians, J2AgainstFiniteDifferences) {
  std::mt19937_64 rng(29);
  for (int n = 0; n < 10; ++n) {
    const Config c = random_config(rng);
    const Mat6xP sut = jacobian_params(c.g, c.theta, c.x);
    for (int i = 0; i < kNumParams; ++i) {
      const double h = 1e-6;
      ParamVector gp = c.g, gm = c.g;
      gp[i] += h;
      gm[i] -= h;
      const Vec6 fd = (residuals(gp, c.theta, c.x) - residuals(gm, c.theta, c.x)) / (2 * h);
      EXPECT_LE((sut.col(i) - fd).cwiseAbs().maxCoeff(), 1e-8) << param_name(i);
    }
    EXPECT_TRUE(sut.middleCols<3>(kTcpBlock).isZero(0.0));
  }
}

TEST(KinJacobians, JointJacobianOfTheChainsAgainstFiniteDifferences) {
  std::mt19937_64 rng(31);
  for (int n = 0; n < 20; ++n) {
    const Config c = random_config(rng);
    const Eigen::Matrix<double, 6, 3> sut = jacobian_joints(c.g, c.theta, c.x);
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6;
      Vec3 tp = c.theta, tm = c.theta;
      tp[k] += h;
      tm[k] -= h;
      const Vec6 fd = (residuals(c.g, tp, c.x) - residuals(c.g, tm, c.x)) / (2 * h);
      EXPECT_LE((sut.col(k) - fd).cwiseAbs().maxCoeff(), 1e-8) << "joint " << k;
    }
  }
}

TEST(KinJacobians, PoseAndTcpSensitivityAgainstFiniteDifferencesOfTheSolvedModel) {
  std::mt19937_64 rng(37);
  NewtonOptions tight;
  tight.tolerance_m = 1e-15;
  for (int n = 0; n < 3; ++n) {
    const Geometry geo = random_errors(rng, 0.5e-3);
    const Vec3 theta(0.4 * n - 0.4, 0.4 * n - 0.3, 0.4 * n - 0.5);
    const FullFkResult at = full_fk(geo, theta);
    ASSERT_EQ(at.status, Status::kOk);
    Mat6xP pose_j;
    Mat3xP tcp_j;
    ASSERT_EQ(sensitivity(geo.actual(), theta, at.pose, pose_j, tcp_j), Status::kOk);
    for (int i = 0; i < kNumParams; ++i) {
      const double h = 1e-5;
      ParamVector gp = geo.actual(), gm = geo.actual();
      gp[i] += h;
      gm[i] -= h;
      const FullFkResult p = full_fk(gp, theta, at.pose, tight);
      const FullFkResult m = full_fk(gm, theta, at.pose, tight);
      const Vec6 fd_pose = (p.pose - m.pose) / (2 * h);
      const Vec3 fd_tcp = (p.tcp_m - m.tcp_m) / (2 * h);
      EXPECT_LE((pose_j.col(i) - fd_pose).cwiseAbs().maxCoeff(), 1e-6) << param_name(i);
      EXPECT_LE((tcp_j.col(i) - fd_tcp).cwiseAbs().maxCoeff(), 1e-6) << param_name(i);
    }
    // The TCP columns are the plate rotation (t enters TCP only).
    EXPECT_LE((tcp_j.middleCols<3>(kTcpBlock) - plate_rotation(theta[0], at.pose)).norm(), 1e-12);
  }
}

TEST(KinJacobians, FullModelJThetaAgainstFiniteDifferences) {
  std::mt19937_64 rng(41);
  NewtonOptions tight;
  tight.tolerance_m = 1e-15;
  for (int n = 0; n < 10; ++n) {
    Geometry geo = random_errors(rng, 0.5e-3);
    const Vec3 theta(0.3 * n - 1.5, 0.3 * n - 1.4, 0.3 * n - 1.6);
    const FullFkResult at = full_fk(geo, theta);
    ASSERT_EQ(at.status, Status::kOk);
    Mat3 sut;
    ASSERT_EQ(joint_jacobian(geo.actual(), theta, at.pose, sut), Status::kOk);
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6;
      Vec3 tp = theta, tm = theta;
      tp[k] += h;
      tm[k] -= h;
      const Vec3 fd = (full_fk(geo.actual(), tp, at.pose, tight).tcp_m -
                       full_fk(geo.actual(), tm, at.pose, tight).tcp_m) / (2 * h);
      EXPECT_LE((sut.col(k) - fd).cwiseAbs().maxCoeff(), 1e-7) << "joint " << k;
    }
  }
}

// ---- full-model inverse --------------------------------------------------------------------

TEST(KinFullIk, PutsTheRealTcpOnTheTarget) {
  std::mt19937_64 rng(43);
  std::uniform_real_distribution<double> az(-2.6, 2.6), r(1.2, 1.5), z(-0.2, 0.2);
  for (int n = 0; n < 50; ++n) {
    const Geometry geo = random_errors(rng, 0.5e-3);
    const Vec3 target = Workspace::to_cartesian(r(rng), az(rng), z(rng));
    const FullIkResult sut = full_ik(geo, target);
    ASSERT_EQ(sut.status, Status::kOk) << to_string(sut.status);
    EXPECT_LE(sut.iterations, 6);
    EXPECT_LE(sut.error_m, 1e-12);
    // Check with a fresh forward solve.
    const FullFkResult fk = full_fk(geo, sut.theta_rad);
    EXPECT_LE((fk.tcp_m - target).norm(), 1e-12);
    // The nominal IK alone misses by about the size of the errors.
    const FullFkResult uncompensated = full_fk(geo, nominal_ik(geo, target).theta_rad);
    EXPECT_GT((uncompensated.tcp_m - target).norm(), 1e-5);
  }
}

TEST(KinFullIk, InvertsTheGoldenForwardCases) {
  for (const golden::FullFkCase& c : golden::kFullFk) {
    const FullIkResult sut = full_ik(with_errors(c.add), v3(c.tcp));
    ASSERT_EQ(sut.status, Status::kOk);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(sut.theta_rad[i], c.theta[static_cast<std::size_t>(i)], 1e-11);
    }
  }
}

TEST(KinFullIk, FailureStatuses) {
  const Geometry geo = with_errors({{"link2.ux", 1e-3}});
  EXPECT_EQ(full_ik(geo, Vec3(3.0, 0.0, 0.0)).status, Status::kUnreachable);
  EXPECT_EQ(full_ik(geo, Vec3(-1.35, 0.0, 0.0)).status, Status::kOutsideJointLimits);
  EXPECT_EQ(full_ik(geo, Vec3(1.3, NAN, 0.0)).status, Status::kInvalidInput);
  InverseOptions none;
  none.max_iterations = 0;
  EXPECT_EQ(full_ik(geo, Vec3(1.3, 0.1, 0.0), none).status, Status::kNoConvergence);
}

// ---- the paper's experiment (§7, Appendix C) -------------------------------------------------

TEST(KinJacobianApproximation, PaperExperimentAtTheReferenceGeometry) {
  const Geometry geo = with_errors({{"link1.L", 1e-3}});
  const Approximation approx = jacobian_approximation(geo, Vec3::Zero());
  const FullFkResult exact = full_fk(geo, Vec3::Zero());
  ASSERT_EQ(approx.status, Status::kOk);
  ASSERT_EQ(exact.status, Status::kOk);
  const double difference_um = (approx.tcp_m - exact.tcp_m).norm() * 1e6;
  EXPECT_NEAR(difference_um, golden::kApproxDifferenceUm, 0.0005);
  // The approximation removes almost all of the 1 mm error's effect (≈ 1.4 mm of TCP motion).
  const double moved_um = (exact.tcp_m - nominal_fk(geo, Vec3::Zero()).tcp_m).norm() * 1e6;
  EXPECT_GT(moved_um, 500.0);
  // Appendix C's other two joint configurations (degrees): still of the paper's order (µm).
  for (const Vec3& deg : {Vec3(3.75, 3.75, 2.0), Vec3(7.5, 7.5, 4.0)}) {
    const Vec3 theta = deg * std::numbers::pi / 180.0;
    const double d = (jacobian_approximation(geo, theta).tcp_m - full_fk(geo, theta).tcp_m).norm();
    EXPECT_GT(d, 0.1e-6);
    EXPECT_LT(d, 10e-6);
  }
  // Newton–Raphson against the independent solve at all three configurations: < 1 nm.
  for (const Vec3& deg : {Vec3(0.0, 0.0, 0.0), Vec3(3.75, 3.75, 2.0), Vec3(7.5, 7.5, 4.0)}) {
    const Vec3 theta = deg * std::numbers::pi / 180.0;
    const FullFkResult nr = full_fk(geo, theta);
    ASSERT_EQ(nr.status, Status::kOk);
    Pose start = Pose::Zero();
    start.head<3>() = nominal_fk(geo, theta).plate_m;
    const Pose other = reference_solve(geo.actual(), theta, start);
    EXPECT_LT((nr.tcp_m - reference_tcp(geo.actual(), theta, other)).norm(), 1e-9);
  }
}

TEST(KinJacobianApproximation, SingleErrorsStayBelow4um) {
  for (int i = 0; i < kNumParams; ++i) {
    Geometry geo = reference_geometry();
    geo.errors[i] = 1e-3;
    const Approximation approx = jacobian_approximation(geo, Vec3::Zero());
    ASSERT_EQ(approx.status, Status::kOk);
    const FullFkResult exact = full_fk(geo, Vec3::Zero());
    EXPECT_LT((approx.tcp_m - exact.tcp_m).norm(), 4.0e-6) << param_name(i);  // worst: link6.L, 3.81 µm
  }
}

TEST(KinJacobianApproximation, IsExactForZeroErrorsAndLinearTcpIsFirstOrder) {
  const Approximation zero = jacobian_approximation(reference_geometry(), Vec3(0.2, 0.1, 0.3));
  ASSERT_EQ(zero.status, Status::kOk);
  const FkResult closed = nominal_fk(reference_geometry(), Vec3(0.2, 0.1, 0.3));
  EXPECT_LE((zero.tcp_m - closed.tcp_m).norm(), 1e-15);
  EXPECT_LE((zero.tcp_linear_m - closed.tcp_m).norm(), 1e-15);
  // Halving the error quarters the first-order TCP error.
  const Geometry big = with_errors({{"link3.uz", 1e-3}});
  const Geometry half = with_errors({{"link3.uz", 0.5e-3}});
  const double e_big = (jacobian_approximation(big, Vec3::Zero()).tcp_linear_m -
                        full_fk(big, Vec3::Zero()).tcp_m).norm();
  const double e_half = (jacobian_approximation(half, Vec3::Zero()).tcp_linear_m -
                         full_fk(half, Vec3::Zero()).tcp_m).norm();
  EXPECT_NEAR(e_big / e_half, 4.0, 0.05);
}

}  // namespace
