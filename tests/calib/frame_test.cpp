// The tracker's frame (issue 29): transforms, registration, a geometry moved as a whole, the
// identification with the tracker's pose estimated, what the frame absorbs, and bad input.
#include "tau/calib/frame.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "tau/calib/calibration.hpp"
#include "tau/calib/verify.hpp"
#include "tau/kin/kinematics.hpp"

namespace {

namespace calib = tau::calib;
namespace kin = tau::kin;

constexpr double kDeg30 = std::numbers::pi / 6.0;

// The tracker of the issue: 2.5 m from the base, turned 30° about each axis.
calib::RigidTransform issue_tracker() {
  calib::FramePose6 p;
  p << 2.0, 1.5, 0.0, kDeg30, kDeg30, kDeg30;
  return calib::from_pose6(p);
}

TEST(CalibFrame, Pose6RoundTripsAndComposes) {
  calib::FramePose6 p;
  p << 0.3, -2.0, 1.1, 0.4, -0.7, 2.5;
  const calib::RigidTransform sut = calib::from_pose6(p);
  EXPECT_LT((calib::to_pose6(sut) - p).norm(), 1e-12);
  EXPECT_NEAR(sut.R.determinant(), 1.0, 1e-12);
  const kin::Vec3 x(0.1, 0.2, 0.3);
  EXPECT_LT((sut.inverse().apply(sut.apply(x)) - x).norm(), 1e-12);
  EXPECT_LT(((sut * sut.inverse()).R - kin::Mat3::Identity()).norm(), 1e-12);
  // R = Rz·Ry·Rx: a turn about x alone moves y to z.
  calib::FramePose6 q = calib::FramePose6::Zero();
  q(3) = std::numbers::pi / 2;
  EXPECT_LT((calib::from_pose6(q).apply(kin::Vec3::UnitY()) - kin::Vec3::UnitZ()).norm(), 1e-12);
  EXPECT_THROW((void)calib::parse_pose6("1,2,3,4,5", "--tracker-pose"), std::invalid_argument);
  EXPECT_THROW((void)calib::parse_pose6("1,2,3,4,5,x", "--tracker-pose"), std::invalid_argument);
  EXPECT_EQ(calib::parse_pose6("1, 2,3,4,5,6", "t")(1), 2.0);
  EXPECT_EQ(calib::parse_pose6("+1,2,3,4,5,-6e-1", "t")(5), -0.6);
  const auto message = [](const std::string& text) {
    try {
      (void)calib::parse_pose6(text, "--tracker-pose");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message("1,2,x,4,5,6"), "--tracker-pose, value 3: 'x' is not a number");
  EXPECT_EQ(message("1,2,3,4,5,"), "--tracker-pose, value 6 is empty");
  EXPECT_EQ(message("1,2,3,nan,5,6"), "--tracker-pose, value 4: value is not finite");
  EXPECT_EQ(message("1,2,3,4,5,6,7"), "--tracker-pose: expected 6 values x,y,z,rx,ry,rz, got more");
}

TEST(CalibFrame, RegistrationRecoversARigidTransform) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<kin::Vec3> a;
  std::vector<kin::Vec3> b;
  const calib::RigidTransform T = issue_tracker();
  for (int i = 0; i < 20; ++i) {
    a.emplace_back(u(rng), u(rng), u(rng));
    b.push_back(T.apply(a.back()));
  }
  const calib::RigidTransform sut = calib::fit_rigid_transform(a, b);
  EXPECT_LT((sut.R - T.R).norm(), 1e-12);
  EXPECT_LT((sut.p - T.p).norm(), 1e-12);
  EXPECT_THROW((void)calib::fit_rigid_transform({a[0], a[1]}, {b[0], b[1]}), std::invalid_argument);
}

TEST(CalibFrame, AGeometryMovedAsAWholeMovesItsTcpRigidly) {
  kin::Geometry g = kin::reference_geometry();
  calib::randomize_errors(g, 0.2e-3, 0.2e-3, 5);
  calib::FramePose6 p;
  p << 1e-3, -2e-3, 0.5e-3, 1e-3, -2e-3, 3e-3;
  const calib::RigidTransform T = calib::from_pose6(p);
  const kin::Geometry sut = calib::transform_geometry(g, T);
  EXPECT_EQ(sut.nominal, g.nominal);
  for (const kin::Vec3& theta : calib::spread_poses(g, 20, 4)) {
    const kin::FullFkResult a = kin::full_fk(g, theta);
    const kin::FullFkResult b = kin::full_fk(sut, theta);
    ASSERT_EQ(b.status, kin::Status::kOk);
    EXPECT_LT((b.tcp_m - T.apply(a.tcp_m)).norm(), 1e-10);
  }
}

TEST(CalibTrackerFrame, TheFrameAbsorbsExactlySixDirections) {
  const kin::Geometry& ref = kin::reference_geometry();
  const calib::Identifiability sut = calib::analyze_tracker_frame(ref);
  std::vector<int> absorbed;
  const std::vector<int> params =
      calib::identifiable_parameters(ref, calib::MeasurementFrame::kTracker, &absorbed);

  EXPECT_EQ(sut.rank, 39);  // the frame's 6 columns add no rank to the 63
  EXPECT_EQ(sut.identifiable.size(), 39u);
  EXPECT_EQ(params.size(), 33u);
  EXPECT_EQ(absorbed.size(), 6u);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NE(std::find(sut.identifiable.begin(), sut.identifiable.end(), kin::kNumParams + i),
              sut.identifiable.end());
  }
  EXPECT_LT(sut.condition, 1e6);
  // The absorbed ones are identifiable in the base frame.
  const std::vector<int> base = calib::analyze(ref).identifiable;
  for (int c : absorbed)
    EXPECT_NE(std::find(base.begin(), base.end(), c), base.end()) << kin::param_name(c);
}

TEST(CalibTrackerFrame, ATrackerFarAndTurnedGivesTheAccuracyOfTheBaseFrame) {
  const kin::Geometry& ref = kin::reference_geometry();
  const calib::RigidTransform tracker = issue_tracker();
  ASSERT_NEAR(tracker.p.norm(), 2.5, 1e-12);
  for (std::uint64_t seed : {6u, 7u}) {
    kin::Geometry truth = ref;
    calib::randomize_errors(truth, 0.2e-3, 0.2e-3, seed);
    const auto poses = calib::spread_poses(ref, 60, seed);
    const auto targets = calib::random_workspace_points(ref, 300, 200 + seed);
    const calib::Identification base =
        calib::identify(ref, calib::simulate_measurements_at(truth, poses, 10e-6, seed));
    calib::IdentifyOptions opt;
    opt.frame = calib::MeasurementFrame::kTracker;
    const calib::Identification sut = calib::identify(
        ref, calib::simulate_measurements_at(truth, poses, 10e-6, seed, &tracker), opt);

    EXPECT_EQ(sut.parameters.size(), 33u);
    EXPECT_TRUE(sut.converged);
    // The residuals are the base frame's: the frame took up the 6 absorbed directions.
    EXPECT_NEAR(sut.rms_after_m, base.rms_after_m, 0.1 * base.rms_after_m);
    // The estimate differs from the true pose only by the robot's own absorbed errors
    // (a fraction of a millimetre and milliradian), not by the 2.5 m and 30°.
    const calib::RigidTransform d = sut.tracker * tracker.inverse();
    EXPECT_LT(d.p.norm(), 2e-3);
    EXPECT_LT(Eigen::AngleAxisd(d.R).angle(), 2e-3);
    // Accuracy in the frame the tracker defines: the real robot seen from the model's base.
    const kin::Geometry real = calib::transform_geometry(truth, d);
    const calib::ErrorStats e =
        calib::error_stats(calib::compensated_errors(sut.calibrated, real, targets));
    const calib::ErrorStats eb =
        calib::error_stats(calib::compensated_errors(base.calibrated, truth, targets));
    RecordProperty("tracker_rms_um_seed" + std::to_string(seed), std::to_string(e.rms_m * 1e6));
    RecordProperty("base_rms_um_seed" + std::to_string(seed), std::to_string(eb.rms_m * 1e6));
    EXPECT_LT(e.rms_m, 1.15 * eb.rms_m) << "seed " << seed;
    EXPECT_LT(e.max_m, 1.3 * eb.max_m) << "seed " << seed;
    // And the held-out check through the estimated tracker pose sees the same model error.
    const auto fresh = calib::spread_poses(ref, 100, 50 + seed);
    const calib::HeldOutCheck h = calib::verify_heldout(
        sut.calibrated, calib::simulate_measurements_at(truth, fresh, 0.0, 1, &tracker),
        sut.tracker);
    EXPECT_LT(h.residual.rms_m, 1.5 * e.rms_m + 1e-6);
  }
}

std::string identify_error(const std::vector<calib::Measurement>& m,
                           calib::MeasurementFrame frame) {
  calib::IdentifyOptions opt;
  opt.frame = frame;
  try {
    (void)calib::identify(kin::reference_geometry(), m, opt);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "accepted";
}

TEST(CalibTrackerFrame, BadInputIsRefusedWithTheReason) {
  const kin::Geometry& ref = kin::reference_geometry();
  const calib::RigidTransform tracker = issue_tracker();
  auto m = calib::simulate_measurements(ref, 40, 10e-6, 8);
  for (std::size_t i = 0; i < m.size(); ++i) m[i].line = static_cast<int>(i) + 2;
  // Tracker-frame data read as base-frame data.
  auto in_tracker = m;
  for (auto& x : in_tracker) x.tcp_m = tracker.inverse().apply(x.tcp_m);
  EXPECT_NE(identify_error(in_tracker, calib::MeasurementFrame::kBase).find("need --frame tracker"),
            std::string::npos);
  // A duplicate pose.
  auto dup = m;
  dup[7].theta_rad = dup[3].theta_rad;
  EXPECT_NE(identify_error(dup, calib::MeasurementFrame::kBase)
                .find("line 9: duplicate pose: the same joint angles as line 5"),
            std::string::npos);
  // One measurement 5 cm off: it fits no tracker pose.
  auto off = in_tracker;
  off[10].tcp_m.x() += 0.05;
  EXPECT_NE(
      identify_error(off, calib::MeasurementFrame::kTracker).find("line 12: the measured TCP is"),
      std::string::npos);
  // A tracker 500 m away.
  calib::FramePose6 far;
  far << 300.0, 400.0, 0.0, 0.0, 0.0, 0.0;
  auto distant = m;
  for (auto& x : distant) x.tcp_m = calib::from_pose6(far).inverse().apply(x.tcp_m);
  EXPECT_NE(identify_error(distant, calib::MeasurementFrame::kTracker).find("too far to converge"),
            std::string::npos);
  // Fewer poses than the 39 unknowns (33 + 6) allow.
  const std::vector<calib::Measurement> few(in_tracker.begin(), in_tracker.begin() + 15);
  EXPECT_NE(identify_error(few, calib::MeasurementFrame::kTracker).find("15 poses are too few"),
            std::string::npos);
}

}  // namespace
