// Calibration poses chosen for observability (issue 29): the choice beats spread poses on its
// index and on the accuracy of the identified robot, the poses file, and the held-out check.
#include "tau/calib/pose_selection.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "tau/calib/calibration.hpp"
#include "tau/calib/verify.hpp"
#include "tau/kin/kinematics.hpp"

namespace {

namespace calib = tau::calib;
namespace kin = tau::kin;

Eigen::MatrixXd columns(const Eigen::MatrixXd& J, const std::vector<int>& cols) {
  Eigen::MatrixXd out(J.rows(), static_cast<Eigen::Index>(cols.size()));
  for (std::size_t i = 0; i < cols.size(); ++i) out.col(static_cast<Eigen::Index>(i)) = J.col(cols[i]);
  return out;
}

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "/tau_calib_" + name;
}

TEST(CalibObservability, IndicesFollowTheSingularValues) {
  // J with singular values 4, 2, 1 over K = 2 poses (6 rows).
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(6, 3);
  J(0, 0) = 4.0;
  J(1, 1) = 2.0;
  J(5, 2) = 1.0;
  const calib::Observability sut = calib::observability(J);
  EXPECT_NEAR(sut.o1, std::cbrt(8.0) / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(sut.o3, 1.0, 1e-12);
  EXPECT_NEAR(sut.o4, 1.0 / 4.0, 1e-12);
  EXPECT_NEAR(sut.condition, 4.0, 1e-12);
}

TEST(CalibPoseSelection, ChosenPosesAreBetterObservedThanSpreadOnes) {
  const kin::Geometry& ref = kin::reference_geometry();
  calib::PoseSelectionOptions opt;
  opt.candidates = 600;
  for (const calib::ObservabilityIndex index : {calib::ObservabilityIndex::kO1, calib::ObservabilityIndex::kPredictionVariance}) {
    opt.index = index;
    const calib::PoseSelection sut = calib::select_poses(ref, 40, opt);

    ASSERT_EQ(sut.theta_rad.size(), 40u);
    EXPECT_EQ(sut.parameters.size(), 39u);
    EXPECT_GT(sut.candidates, 500);
    for (std::size_t i = 0; i < sut.theta_rad.size(); ++i) {
      EXPECT_TRUE(ref.within_limits(sut.theta_rad[i]));
      for (std::size_t j = 0; j < i; ++j) EXPECT_GT((sut.theta_rad[i] - sut.theta_rad[j]).norm(), 0.0);
    }
    const std::vector<kin::Vec3> spread = calib::spread_poses(ref, 40, 1);
    const calib::Observability rnd =
        calib::observability(columns(calib::identification_jacobian(ref, spread), sut.parameters));
    // The reported indices are those of the chosen poses.
    const calib::Observability again =
        calib::observability(columns(calib::identification_jacobian(ref, sut.theta_rad), sut.parameters));
    EXPECT_NEAR(again.o1, sut.chosen.o1, 1e-9 * sut.chosen.o1);
    EXPECT_GT(sut.chosen.o1, rnd.o1 * 1.1) << calib::to_string(index);
    EXPECT_LT(sut.chosen.condition, rnd.condition) << calib::to_string(index);
    const auto targets = calib::random_workspace_points(ref, 300, 5);
    const calib::ErrorStats pc = calib::error_stats(calib::predicted_errors(ref, sut.theta_rad, sut.parameters, targets));
    const calib::ErrorStats pr = calib::error_stats(calib::predicted_errors(ref, spread, sut.parameters, targets));
    EXPECT_LT(pc.rms_m, 0.95 * pr.rms_m) << calib::to_string(index);
    EXPECT_LT(pc.max_m, 0.8 * pr.max_m) << calib::to_string(index);
  }
}

TEST(CalibPoseSelection, O3ExchangeRaisesTheSmallestSingularValue) {
  const kin::Geometry& ref = kin::reference_geometry();
  calib::PoseSelectionOptions opt;
  opt.candidates = 200;
  opt.exchange_passes = 1;
  const calib::PoseSelection d = calib::select_poses(ref, 30, opt);
  opt.index = calib::ObservabilityIndex::kO3;
  const calib::PoseSelection sut = calib::select_poses(ref, 30, opt);
  EXPECT_GT(sut.exchanges, 0);
  EXPECT_GT(sut.chosen.o3, d.chosen.o3);
}

// o3/o4 exchange without the first-order screen (screen = 0) evaluates every unused
// candidate exactly: the same choice as a screen that keeps them all, and better than greedy.
TEST(CalibPoseSelection, UnscreenedExchangeEvaluatesEveryCandidate) {
  const kin::Geometry& ref = kin::reference_geometry();
  calib::PoseSelectionOptions opt;
  opt.candidates = 150;
  opt.index = calib::ObservabilityIndex::kO4;
  opt.exchange_passes = 0;
  const calib::PoseSelection greedy = calib::select_poses(ref, 20, opt);
  opt.exchange_passes = 1;
  opt.screen = 0;
  const calib::PoseSelection sut = calib::select_poses(ref, 20, opt);
  opt.screen = 1000000;
  const calib::PoseSelection all = calib::select_poses(ref, 20, opt);
  EXPECT_EQ(greedy.exchanges, 0);
  EXPECT_GT(sut.exchanges, 0);
  EXPECT_GT(sut.chosen.o4, greedy.chosen.o4);
  EXPECT_EQ(sut.exchanges, all.exchanges);
  EXPECT_TRUE(sut.theta_rad == all.theta_rad);
}

TEST(CalibPoseSelection, RefusesFewerPosesThanTheParametersNeed) {
  const kin::Geometry& ref = kin::reference_geometry();
  EXPECT_THROW((void)calib::select_poses(ref, 12), std::invalid_argument);  // 36 rows < 39
  calib::PoseSelectionOptions opt;
  opt.candidates = 20;
  EXPECT_THROW((void)calib::select_poses(ref, 30, opt), std::invalid_argument);
  EXPECT_THROW((void)calib::parse_observability_index("o2"), std::invalid_argument);
}

// Chosen poses identify the robot better than as many spread ones (fixed seeds).
TEST(CalibPoseSelection, ChosenPosesIdentifyMoreAccuratelyThanSpreadOnes) {
  const kin::Geometry& ref = kin::reference_geometry();
  calib::PoseSelectionOptions opt;
  opt.candidates = 800;
  const calib::PoseSelection chosen = calib::select_poses(ref, 60, opt);
  for (std::uint64_t seed : {2u, 3u}) {
    kin::Geometry truth = ref;
    calib::randomize_errors(truth, 0.2e-3, 0.2e-3, seed);
    const auto targets = calib::random_workspace_points(ref, 300, 100 + seed);
    const auto spread = calib::spread_poses(ref, 60, seed);
    const calib::Identification a = calib::identify(ref, calib::simulate_measurements_at(truth, spread, 10e-6, seed));
    const calib::Identification b =
        calib::identify(ref, calib::simulate_measurements_at(truth, chosen.theta_rad, 10e-6, seed));
    const calib::ErrorStats ea = calib::error_stats(calib::compensated_errors(a.calibrated, truth, targets));
    const calib::ErrorStats eb = calib::error_stats(calib::compensated_errors(b.calibrated, truth, targets));
    const calib::ErrorStats pb = calib::error_stats(calib::predicted_errors(ref, chosen.theta_rad, chosen.parameters, targets));
    RecordProperty("spread_rms_um_seed" + std::to_string(seed), std::to_string(ea.rms_m * 1e6));
    RecordProperty("chosen_rms_um_seed" + std::to_string(seed), std::to_string(eb.rms_m * 1e6));
    EXPECT_LT(eb.rms_m, ea.rms_m) << "seed " << seed;
    EXPECT_LT(eb.max_m, ea.max_m) << "seed " << seed;
    // The noise floor predicts the outcome: within a factor 1.5 either way.
    EXPECT_LT(eb.rms_m, 1.5 * pb.rms_m) << "seed " << seed;
    EXPECT_GT(eb.rms_m, pb.rms_m / 1.5) << "seed " << seed;
  }
}

TEST(CalibPosesCsv, WriteThenReadRoundTripsAndSimulateMeasuresThere) {
  const kin::Geometry& ref = kin::reference_geometry();
  const auto poses = calib::spread_poses(ref, 5, 3);
  const std::string path = temp_path("poses.csv");
  calib::write_poses_csv(path, poses);
  std::vector<int> lines;
  const auto sut = calib::read_poses_csv(path, &lines);
  ASSERT_EQ(sut.size(), poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) EXPECT_EQ(sut[i], poses[i]);
  EXPECT_EQ(lines.front(), 2);
  const auto m = calib::simulate_measurements_at(ref, sut, 0.0, 1);
  for (std::size_t i = 0; i < m.size(); ++i) {
    EXPECT_EQ(m[i].theta_rad, poses[i]);
    EXPECT_LT((m[i].tcp_m - kin::full_fk(ref, poses[i]).tcp_m).norm(), 1e-12);
  }
}

std::string read_error(const std::string& name, const std::string& text) {
  const std::string path = temp_path(name);
  std::ofstream(path) << text;
  try {
    (void)calib::read_poses_csv(path);
  } catch (const calib::CsvError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(CalibPosesCsv, BadFilesNameTheLineAndTheReason) {
  const std::string h = "theta1,theta2,theta3\n";
  EXPECT_NE(read_error("p1.csv", h + "0,0,0\n0.1,nan,0\n").find("p1.csv:3: column theta2: value is not finite"), std::string::npos);
  EXPECT_NE(read_error("p2.csv", h + "0,0,0\n0.1,0.1,0.1\n0,0,0\n").find("p2.csv:4: duplicate pose: the same joint angles as line 2"), std::string::npos);
  EXPECT_NE(read_error("p3.csv", h + "0,0\n").find("p3.csv:2: expected 3 columns"), std::string::npos);
  EXPECT_NE(read_error("p4.csv", h + "0,0,0,0\n").find("p4.csv:2: too many columns"), std::string::npos);
  EXPECT_NE(read_error("p5.csv", "a,b,c\n").find("p5.csv:1: expected the header"), std::string::npos);
  EXPECT_NE(read_error("p6.csv", h).find("p6.csv:1: no poses"), std::string::npos);
}

TEST(CalibHeldOut, ResidualsAtFreshPosesShowTheModelErrorAndTheNoise) {
  const kin::Geometry& ref = kin::reference_geometry();
  kin::Geometry truth = ref;
  calib::randomize_errors(truth, 0.2e-3, 0.2e-3, 4);
  const calib::Identification id = calib::identify(ref, calib::simulate_measurements(truth, 60, 10e-6, 4));
  const auto fresh = calib::spread_poses(ref, 200, 99);

  const calib::HeldOutCheck exact = calib::verify_heldout(id.calibrated, calib::simulate_measurements_at(truth, fresh, 0.0, 5));
  const calib::HeldOutCheck noisy = calib::verify_heldout(id.calibrated, calib::simulate_measurements_at(truth, fresh, 10e-6, 5));
  const calib::HeldOutCheck design = calib::verify_heldout(ref, calib::simulate_measurements_at(truth, fresh, 0.0, 5));

  ASSERT_EQ(exact.residual_m.size(), 200u);
  // Noise-free, the residual is the identified model's own error: micrometres, not the
  // design's hundreds.
  EXPECT_GT(exact.residual.rms_m, 0.5e-6);
  EXPECT_LT(exact.residual.rms_m, 12e-6);
  EXPECT_GT(design.residual.rms_m, 100e-6);
  // With 10 µm per coordinate the noise adds √3·10 µm in quadrature.
  const double expected = std::hypot(exact.residual.rms_m, std::sqrt(3.0) * 10e-6);
  EXPECT_NEAR(noisy.residual.rms_m, expected, 0.15 * expected);
  EXPECT_GE(noisy.residual.max_m, noisy.residual.rms_m);
  const std::vector<int> h = calib::histogram(noisy.residual_m, 20, noisy.residual.max_m * (1 + 1e-9));
  int total = 0;
  for (int n : h) total += n;
  EXPECT_EQ(total, 200);
}

}  // namespace
