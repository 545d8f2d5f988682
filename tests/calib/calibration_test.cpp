// Calibration against the kinematic model at tau-ref-1: identifiability (rank 39 and the 24
// redundant directions of design note §3), identification from simulated tracker data,
// refusal of too few or badly spread poses.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "tau/calib/calibration.hpp"
#include "tau/kin/kinematics.hpp"

namespace {

namespace kin = tau::kin;
namespace calib = tau::calib;
using kin::ArmParam;
using kin::LinkParam;

// The 24 redundant directions of design note §3, built from the geometry (63 × 24).
Eigen::MatrixXd design_note_null_space(const kin::Geometry& g) {
  std::vector<kin::ParamVector> dirs;
  const kin::ParamVector& p = g.nominal;
  const auto e = [](int i) {
    kin::ParamVector v = kin::ParamVector::Zero();
    v(i) = 1.0;
    return v;
  };
  for (int arm = 1; arm <= 3; ++arm) {
    // Height vs arm-side z of the arm's joints.
    kin::ParamVector h = e(kin::arm_index(arm, ArmParam::kBz));
    // Drive offset vs rotating the arm's joints back about z.
    kin::ParamVector o = e(kin::arm_index(arm, ArmParam::kOff));
    for (int link = 1; link <= 6; ++link) {
      if (kin::arm_of_link(link) != arm) continue;
      h -= e(kin::link_index(link, LinkParam::kUz));
      const double ux = p(kin::link_index(link, LinkParam::kUx));
      const double uy = p(kin::link_index(link, LinkParam::kUy));
      o += uy * e(kin::link_index(link, LinkParam::kUx)) - ux * e(kin::link_index(link, LinkParam::kUy));
    }
    dirs.push_back(h);
    dirs.push_back(o);
  }
  const kin::Vec3 t(p(kin::tcp_index(0)), p(kin::tcp_index(1)), p(kin::tcp_index(2)));
  for (int a = 0; a < 3; ++a) {
    // The plate frame's own position: all plate points and the TCP move together.
    kin::ParamVector shift = e(kin::tcp_index(a));
    // ... and its orientation: all of them turn together.
    const kin::Vec3 axis = kin::Vec3::Unit(a);
    const kin::Vec3 tt = axis.cross(t);
    kin::ParamVector turn = kin::ParamVector::Zero();
    for (int i = 0; i < 3; ++i) turn(kin::tcp_index(i)) = tt(i);
    for (int link = 1; link <= 6; ++link) {
      const int w0 = kin::link_index(link, LinkParam::kWx);
      shift(w0 + a) = 1.0;
      const kin::Vec3 w(p(w0), p(w0 + 1), p(w0 + 2));
      const kin::Vec3 tw = axis.cross(w);
      for (int i = 0; i < 3; ++i) turn(w0 + i) = tw(i);
    }
    dirs.push_back(shift);
    dirs.push_back(turn);
  }
  for (int link = 1; link <= 3; ++link)  // arm 1: both joint centres by the same vector
    for (int a = 0; a < 3; ++a)
      dirs.push_back(e(kin::link_index(link, LinkParam::kUx) + a) +
                     e(kin::link_index(link, LinkParam::kWx) + a));
  for (int link = 4; link <= 6; ++link)  // arms 2, 3: both joint centres by the same height
    dirs.push_back(e(kin::link_index(link, LinkParam::kUz)) + e(kin::link_index(link, LinkParam::kWz)));
  Eigen::MatrixXd N(kin::kNumParams, static_cast<Eigen::Index>(dirs.size()));
  for (std::size_t i = 0; i < dirs.size(); ++i) N.col(static_cast<Eigen::Index>(i)) = dirs[i];
  return N;
}

TEST(CalibAnalysis, FindsRank39AndTheRedundantDirectionsOfTheDesignNote) {
  const kin::Geometry& ref = kin::reference_geometry();
  const std::vector<kin::Vec3> poses = calib::spread_poses(ref, 100, 1);
  const Eigen::MatrixXd J = calib::identification_jacobian(ref, poses);
  const calib::Identifiability sut = calib::analyze_identifiability(J);

  EXPECT_EQ(sut.rank, 39);
  EXPECT_EQ(sut.identifiable.size(), 39U);
  ASSERT_EQ(sut.redundant.size(), 24U);
  EXPECT_LT(sut.condition, 1e6);
  // A clear gap between the identifiable and the zero singular values.
  EXPECT_GT(sut.singular_values(38), 1e-6 * sut.singular_values(0));
  EXPECT_LT(sut.singular_values(39), 1e-12 * sut.singular_values(0));

  // The design note's 24 directions are independent and invisible to the TCP...
  const Eigen::MatrixXd N = design_note_null_space(ref);
  ASSERT_EQ(N.cols(), 24);
  const Eigen::JacobiSVD<Eigen::MatrixXd> n_svd(N, Eigen::ComputeThinU);
  EXPECT_GT(n_svd.singularValues().minCoeff(), 1e-3);
  EXPECT_LT((J * N).norm(), 1e-11 * J.norm() * N.norm());
  // ... and they are the whole null space the SVD found.
  const Eigen::JacobiSVD<Eigen::MatrixXd> j_svd(J, Eigen::ComputeFullV);
  const Eigen::MatrixXd V_null = j_svd.matrixV().rightCols(24);
  const Eigen::MatrixXd U = n_svd.matrixU();  // orthonormal basis of span(N)
  EXPECT_LT((V_null - U * (U.transpose() * V_null)).norm(), 1e-8);
  // Removing the chosen 24 leaves every direction pinned: N restricted to them is invertible,
  // so no combination of the 39 kept parameters is invisible.
  Eigen::MatrixXd N_removed(24, 24);
  for (int i = 0; i < 24; ++i) N_removed.row(i) = N.row(sut.redundant[static_cast<std::size_t>(i)]);
  const Eigen::JacobiSVD<Eigen::MatrixXd> r_svd(N_removed);
  EXPECT_GT(r_svd.singularValues().minCoeff(), 1e-3 * r_svd.singularValues().maxCoeff());
  // Every removed parameter takes part in some redundant direction.
  for (int r : sut.redundant) EXPECT_GT(N.row(r).norm(), 0.0) << kin::param_name(r);
}

TEST(CalibAnalysis, AnalyzeIsReproducibleAndPoseMeasurementsSeeMore) {
  const kin::Geometry& ref = kin::reference_geometry();
  const calib::Identifiability a = calib::analyze(ref, 60, 3);
  const calib::Identifiability b = calib::analyze(ref, 60, 3);
  EXPECT_EQ(a.rank, 39);
  EXPECT_EQ(a.redundant, b.redundant);
  const calib::Identifiability pose = calib::analyze(ref, 60, 3, calib::MeasureKind::kPose);
  // Orientation makes the plate frame's rotation visible: more than 39, still not all 63.
  EXPECT_GT(pose.rank, 39);
  EXPECT_LT(pose.rank, 63);
}

TEST(CalibBudget, ToleranceOfEachParameterKeepsTheTcpWithinTheAccuracy) {
  const kin::Geometry& ref = kin::reference_geometry();
  const std::vector<kin::Vec3> poses = calib::spread_poses(ref, 100, 2);
  const Eigen::MatrixXd J = calib::identification_jacobian(ref, poses);
  const calib::Identifiability id = calib::analyze_identifiability(J);
  const double accuracy = 10e-6;
  const auto budget = calib::error_budget(J, id.identifiable, accuracy);
  ASSERT_EQ(budget.size(), 39U);
  // Check the claim on fresh poses with the full model: a single error at its tolerance keeps
  // the TCP within the accuracy (plus a little for poses between the sampled ones).
  const std::vector<kin::Vec3> fresh = calib::spread_poses(ref, 40, 77);
  for (const auto& e : budget) {
    ASSERT_TRUE(std::isfinite(e.alone)) << kin::param_name(e.parameter);
    kin::Geometry g = ref;
    g.errors(e.parameter) = e.alone;
    double worst = 0.0;
    for (const kin::Vec3& th : fresh) {
      const kin::FullFkResult a = kin::full_fk(ref, th);
      const kin::FullFkResult b = kin::full_fk(g, th);
      ASSERT_EQ(b.status, kin::Status::kOk);
      worst = std::max(worst, (b.tcp_m - a.tcp_m).norm());
    }
    EXPECT_LT(worst, 1.1 * accuracy) << kin::param_name(e.parameter);
    EXPECT_GT(worst, 0.5 * accuracy) << kin::param_name(e.parameter);  // not needlessly tight
  }
}

TEST(CalibIdentify, RecoversAKnownTruthWithinItsReportedUncertainty) {
  const kin::Geometry& ref = kin::reference_geometry();
  const calib::Identifiability id = calib::analyze(ref);
  kin::Geometry truth = ref;
  calib::randomize_errors(truth, 0.5e-3, 0.5e-3, 11);
  kin::ParamVector kept = kin::ParamVector::Zero();  // errors only where they are identifiable
  for (int i : id.identifiable) kept(i) = truth.errors(i);
  truth.errors = kept;
  const auto measurements = calib::simulate_measurements(truth, 50, 10e-6, 12);

  const calib::Identification sut = calib::identify(ref, measurements);

  ASSERT_EQ(sut.parameters, id.identifiable);
  EXPECT_TRUE(sut.converged);
  double chi2 = 0.0;
  int precise = 0;
  for (std::size_t i = 0; i < sut.parameters.size(); ++i) {
    const int p = sut.parameters[i];
    const double z = (sut.estimate(static_cast<Eigen::Index>(i)) - truth.errors(p)) /
                     sut.stddev(static_cast<Eigen::Index>(i));
    EXPECT_LT(std::abs(z), 4.0) << kin::param_name(p);
    chi2 += z * z;
    if (sut.stddev(static_cast<Eigen::Index>(i)) < 50e-6) ++precise;
  }
  // The uncertainties are honest: neither far too small nor far too large.
  EXPECT_GT(chi2 / 39.0, 0.3);
  EXPECT_LT(chi2 / 39.0, 2.0);
  EXPECT_GE(precise, 10);  // most arm parameters are pinned to tens of micrometres
  // The calibrated geometry holds the estimate and nothing else.
  for (int i = 0; i < kin::kNumParams; ++i) {
    const auto it = std::find(sut.parameters.begin(), sut.parameters.end(), i);
    if (it == sut.parameters.end()) {
      EXPECT_EQ(sut.calibrated.errors(i), 0.0);
    }
  }
}

TEST(CalibIdentify, FiftyNoisyPosesCompensateFreshPointsToTheNoiseLevel) {
  const kin::Geometry& ref = kin::reference_geometry();
  kin::Geometry truth = ref;
  calib::randomize_errors(truth, 0.5e-3, 0.5e-3, 2);  // all 63 in error, σ = 0.5 mm / 0.5 mrad
  const auto measurements = calib::simulate_measurements(truth, 50, 10e-6, 3);

  const calib::Identification sut = calib::identify(ref, measurements);

  EXPECT_GT(sut.rms_before_m, 500e-6);
  // What the noise allows: 10 µm · √((150 − 39)/150) = 8.6 µm.
  EXPECT_GT(sut.rms_after_m, 7.0e-6);
  EXPECT_LT(sut.rms_after_m, 10.0e-6);
  const auto fresh = calib::random_workspace_points(ref, 1000, 4);
  const std::vector<double> err = calib::compensated_errors(sut.calibrated, truth, fresh);
  double sum = 0.0;
  double worst = 0.0;
  for (double e : err) {
    sum += e * e;
    worst = std::max(worst, e);
  }
  const double rms = std::sqrt(sum / static_cast<double>(err.size()));
  RecordProperty("fresh_rms_um", std::to_string(rms * 1e6));
  RecordProperty("fresh_max_um", std::to_string(worst * 1e6));
  RecordProperty("residual_rms_um", std::to_string(sut.rms_after_m * 1e6));
  EXPECT_LE(rms, 15e-6);
  EXPECT_LE(worst, 40e-6);
  // Uncompensated, the same points are millimetres off.
  const std::vector<double> raw = calib::compensated_errors(ref, truth, fresh);
  EXPECT_GT(*std::max_element(raw.begin(), raw.end()), 1e-3);
}

TEST(CalibIdentify, RefusesTooFewPoses) {
  const kin::Geometry& ref = kin::reference_geometry();
  const auto m = calib::simulate_measurements(ref, 12, 10e-6, 1);
  try {
    (void)calib::identify(ref, m);
    FAIL() << "accepted 12 poses";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("12 poses are too few"), std::string::npos) << e.what();
  }
}

TEST(CalibIdentify, RefusesBadlySpreadPoses) {
  const kin::Geometry& ref = kin::reference_geometry();
  // 60 poses, all within a few millimetres of one point.
  std::vector<calib::Measurement> m;
  for (int i = 0; i < 60; ++i) {
    calib::Measurement x;
    x.theta_rad = kin::Vec3(0.001 * (i % 4), 0.001 * (i % 3), 0.001 * (i % 5));
    x.tcp_m = kin::full_fk(ref, x.theta_rad).tcp_m;
    m.push_back(x);
  }
  try {
    (void)calib::identify(ref, m);
    FAIL() << "accepted clustered poses";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("badly spread"), std::string::npos) << e.what();
  }
}

TEST(CalibIdentify, ErrorsNameTheMeasurementLine) {
  const kin::Geometry& ref = kin::reference_geometry();
  std::ostringstream csv;
  auto m = calib::simulate_measurements(ref, 30, 0.0, 5);
  m[7].theta_rad = kin::Vec3(0.0, 2.5, -2.5);  // no assembly exists there
  calib::write_measurements_csv(csv, m);
  std::istringstream in(csv.str());
  const auto rows = calib::parse_measurements_csv(in, "m.csv");
  try {
    (void)calib::identify(ref, rows);
    FAIL() << "accepted an impossible pose";
  } catch (const calib::MeasurementError& e) {
    EXPECT_EQ(e.line(), 9);
    EXPECT_EQ(e.index(), 7U);
    EXPECT_EQ(e.problem().rfind("the design cannot reach these joint angles", 0), 0U) << e.problem();
    EXPECT_EQ(std::string(e.what()), "line 9: " + e.problem());
  }
  // Not read from a file: named by its position.
  auto unread = m;
  for (auto& x : unread) x.line = 0;
  try {
    (void)calib::identify(ref, unread);
    FAIL() << "accepted an impossible pose";
  } catch (const calib::MeasurementError& e) {
    EXPECT_EQ(e.line(), 0);
    EXPECT_EQ(std::string(e.what()).rfind("measurement 8: ", 0), 0U) << e.what();
  }
}

TEST(CalibIdentify, RefusesDuplicatesByPositionAndABadPrior) {
  const kin::Geometry& ref = kin::reference_geometry();
  auto m = calib::simulate_measurements(ref, 50, 10e-6, 3);
  // A duplicate pose not read from a file: both named by their position.
  auto dup = m;
  dup[7].theta_rad = dup[3].theta_rad;
  try {
    (void)calib::identify(ref, dup);
    FAIL() << "accepted a duplicate pose";
  } catch (const calib::MeasurementError& e) {
    EXPECT_EQ(std::string(e.what()),
              "measurement 8: duplicate pose: the same joint angles as measurement 4");
  }
  // The prior's weight needs sigma >= 0 and noise > 0.
  for (const auto& [sigma, noise] : {std::pair{-1e-3, 10e-6}, std::pair{1e-3, 0.0}}) {
    calib::IdentifyOptions options;
    options.prior_sigma = sigma;
    options.noise_m = noise;
    try {
      (void)calib::identify(ref, m, options);
      FAIL() << "accepted prior sigma " << sigma << ", noise " << noise;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()), "identification: prior sigma must be >= 0 and noise > 0");
    }
  }
}

TEST(CalibSimulate, NoiseFreeDataOfTheDesignFitsExactly) {
  const kin::Geometry& ref = kin::reference_geometry();
  const auto m = calib::simulate_measurements(ref, 40, 0.0, 6);
  for (const auto& x : m) EXPECT_TRUE(ref.workspace.contains(x.tcp_m));
  const calib::Identification sut = calib::identify(ref, m);
  EXPECT_LT(sut.rms_before_m, 1e-12);
  EXPECT_LT(sut.estimate.cwiseAbs().maxCoeff(), 1e-9);
}

}  // namespace
