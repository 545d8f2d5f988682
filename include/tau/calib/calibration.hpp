#pragma once
// Calibration of a TAU robot with the kinematic model (paper §5–6, design note §7): the
// identification Jacobian over well-spread poses, identifiability, error budget, synthetic
// laser-tracker data and Levenberg–Marquardt identification of the identifiable parameters.
// Not real-time: these functions allocate and throw.
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "tau/calib/frame.hpp"
#include "tau/calib/identifiability.hpp"
#include "tau/calib/levenberg_marquardt.hpp"
#include "tau/calib/measurements.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/kin/types.hpp"

namespace tau::calib {

/// What the tracker measures per pose: TCP position (3 rows), or position and plate
/// orientation (6 rows: x, y, z [m], alpha, beta, gamma [rad]).
enum class MeasureKind : std::uint8_t { kPosition, kPose };

/// N joint configurations whose nominal TCPs are spread over the workspace (Latin hypercube in
/// radius, azimuth and height, seeded) and within the joint limits. Throws if too few exist.
[[nodiscard]] std::vector<kin::Vec3> spread_poses(const kin::Geometry& geometry, int count,
                                                  std::uint64_t seed);

/// Random TCP targets [m, world] uniformly in the geometry's workspace box (seeded).
[[nodiscard]] std::vector<kin::Vec3> random_workspace_points(const kin::Geometry& geometry,
                                                             int count, std::uint64_t seed);

/// The stacked identification Jacobian (3 or 6 rows per pose × 63) of the real robot
/// (geometry.actual()) at the given joints. Throws when the forward kinematics fails.
[[nodiscard]] Eigen::MatrixXd identification_jacobian(const kin::Geometry& geometry,
                                                      const std::vector<kin::Vec3>& theta_rad,
                                                      MeasureKind kind = MeasureKind::kPosition);

/// Identifiability at `count` spread poses of the geometry (see analyze_identifiability).
[[nodiscard]] Identifiability analyze(const kin::Geometry& geometry, int count = 100,
                                      std::uint64_t seed = 1,
                                      MeasureKind kind = MeasureKind::kPosition,
                                      const IdentifiabilityOptions& options = {});

/// Sets every one of the 63 errors to a normal sample: σ_m for lengths [m], σ_rad for angles.
void randomize_errors(kin::Geometry& geometry, double sigma_m, double sigma_rad,
                      std::uint64_t seed);

/// Synthetic tracker data from the real robot: spread poses (nominal IK of random workspace
/// TCPs), full FK of geometry.actual(), plus normal noise σ = noise_m on each coordinate.
[[nodiscard]] std::vector<Measurement> simulate_measurements(const kin::Geometry& geometry,
                                                             int count, double noise_m,
                                                             std::uint64_t seed);

/// Same at given joint angles (e.g. chosen by select_poses). With a tracker pose
/// T_base_tracker the TCPs are given in the tracker's frame (T⁻¹·TCP, then the noise).
[[nodiscard]] std::vector<Measurement> simulate_measurements_at(
    const kin::Geometry& geometry, const std::vector<kin::Vec3>& theta_rad, double noise_m,
    std::uint64_t seed, const RigidTransform* tracker = nullptr);

/// Frame of the measured TCPs.
enum class MeasurementFrame : std::uint8_t {
  kBase,     ///< the robot's base (world) frame
  kTracker,  ///< the tracker's own frame: its pose T_base_tracker is estimated with the model
};

/// A measured TCP farther than this from the design's TCP at its joints (after the tracker's
/// registration, in the tracker frame) is refused: wrong units, frame or joint angles [m].
inline constexpr double kMaxMeasurementMisfitM = 0.01;
/// A tracker farther than this from the robot's base is refused as beyond a laser tracker's
/// range (the registration would still fit, but such data are not a cell's) [m].
inline constexpr double kMaxTrackerDistanceM = 60.0;

/// The identifiable parameters for a measurement frame: analyze(design) for kBase; for
/// kTracker the same SVD elimination over the 63 parameters and the tracker's 6 (which are
/// always kept), so the 6 parameter directions the tracker frame absorbs are removed too.
/// `absorbed` receives those (identifiable in the base frame, not with the tracker).
[[nodiscard]] std::vector<int> identifiable_parameters(const kin::Geometry& design,
                                                       MeasurementFrame frame,
                                                       std::vector<int>* absorbed = nullptr);

/// The identifiability analysis with the tracker's 6 frame columns appended (columns 63–68,
/// named by frame_column_name), at `count` spread poses of the design.
[[nodiscard]] Identifiability analyze_tracker_frame(const kin::Geometry& design, int count = 100,
                                                    std::uint64_t seed = 1);
/// "tracker.x" … "tracker.rz" for the frame columns 0..5.
[[nodiscard]] const char* frame_column_name(int i) noexcept;

struct IdentifyOptions {
  MeasurementFrame frame = MeasurementFrame::kBase;
  /// Columns to estimate (parameter indices); empty = analyze(design) decides.
  std::vector<int> parameters;
  /// Refuse when the identification Jacobian at the measured poses is worse conditioned.
  double max_condition = 1e6;
  /// Prior standard deviation of every error [m for lengths, rad for angles]; 0 = none (plain
  /// least squares). Several of the 39 identifiable directions move the TCP by only nanometres
  /// per millimetre (a link's length against its joints along the link, which turns little
  /// over the workspace); without a prior the noise drives them to centimetres and the
  /// nonlinear model then misses fresh points. The prior (a MAP estimate) keeps them at the
  /// scale of real manufacturing errors and leaves the well-observed directions to the data.
  double prior_sigma = 1e-3;
  /// Expected measurement noise per coordinate [m]; weights the prior against the residuals.
  double noise_m = 10e-6;
  LmOptions lm;
};

struct Identification {
  kin::Geometry calibrated;        ///< design with errors = the estimate (others zero)
  std::vector<int> parameters;     ///< estimated parameter indices
  Eigen::VectorXd estimate;        ///< [m or rad], one per parameter
  Eigen::VectorXd stddev;          ///< posterior standard deviations [m or rad]
  double rms_before_m = 0.0;       ///< RMS per coordinate of the residuals at zero errors
  double rms_after_m = 0.0;        ///< same after identification
  double max_before_m = 0.0;       ///< largest TCP residual |r_k| at zero errors
  double max_after_m = 0.0;
  double condition = 0.0;          ///< of the identification Jacobian at the measured poses
  double dof = 0.0;                ///< residual degrees of freedom, 3K − trace(hat matrix)
  int iterations = 0;
  bool converged = false;
  MeasurementFrame frame = MeasurementFrame::kBase;
  RigidTransform tracker;          ///< estimated T_base_tracker (identity for kBase)
  FramePose6 tracker_stddev = FramePose6::Zero();  ///< posterior σ of (x, y, z, rx, ry, rz)
  double registration_rms_m = 0.0; ///< RMS misfit of the rigid start of the tracker frame
  std::vector<int> absorbed;       ///< parameters the tracker frame absorbs (kTracker)
};

/// Levenberg–Marquardt on the identifiable parameters of `design` (its errors are ignored: the
/// fit starts from zero errors), with kTracker also the tracker's pose, started from the rigid
/// registration of the measured TCPs to the design's. Throws std::runtime_error with a clear
/// reason for too few or badly spread poses or a tracker beyond range; MeasurementError for a
/// measurement the model cannot reach, a duplicate pose or a TCP that fits no frame.
[[nodiscard]] Identification identify(const kin::Geometry& design,
                                      const std::vector<Measurement>& measurements,
                                      const IdentifyOptions& options = {});

/// Compensated accuracy of a model against the real robot: for each target, the exact inverse
/// of `model` commanded to `real`; returns |TCP_real − target| per target [m].
[[nodiscard]] std::vector<double> compensated_errors(const kin::Geometry& model,
                                                     const kin::Geometry& real,
                                                     const std::vector<kin::Vec3>& targets);

}  // namespace tau::calib
