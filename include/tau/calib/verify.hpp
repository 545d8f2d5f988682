#pragma once
// Verification of a compensation table (tau-calib verify): the real robot's TCP error on random
// workspace points with no compensation, with the paper's first-order correction and with the
// table. Not real-time: allocates and throws.
#include <cstdint>
#include <vector>

#include "tau/calib/frame.hpp"
#include "tau/calib/measurements.hpp"
#include "tau/comp/table.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/kin/types.hpp"

namespace tau::calib {

/// Largest and RMS TCP error over a set of points [m].
struct ErrorStats {
  double max_m = 0.0;
  double rms_m = 0.0;
};

/// Max and RMS of |e| over `errors_m` (both 0 for an empty set).
[[nodiscard]] ErrorStats error_stats(const std::vector<double>& errors_m);

struct CompensationCheck {
  std::vector<kin::Vec3> points;      ///< the targets, uniform in the workspace box [m, world]
  std::vector<double> none_m;         ///< |TCP − target| with the nominal IK (a) [m]
  std::vector<double> first_order_m;  ///< with the first-order correction, paper §4.2 (b) [m]
  std::vector<double> table_m;        ///< with the table, comp::compensated_ik (c) [m]
  ErrorStats none;
  ErrorStats first_order;
  ErrorStats table;
};

/// For `count` random workspace points (calib::random_workspace_points with `seed`), the TCP of
/// the real robot (full FK of geometry.actual()) commanded with (a) the nominal IK, (b) the
/// nominal IK plus comp::first_order_correction, (c) comp::compensated_ik with `table`,
/// against the target. `table` must belong to `geometry` (comp::load_table checks). Throws
/// std::runtime_error when one of the inverses or the forward kinematics fails inside the
/// workspace.
[[nodiscard]] CompensationCheck verify_compensation(const kin::Geometry& geometry,
                                                    const comp::Table& table, int count,
                                                    std::uint64_t seed);

/// The held-out check of a calibration (tau-calib verify --measurements): on poses not used
/// for the identification, how far the calibrated model's TCP lies from the measured one.
struct HeldOutCheck {
  /// |T⁻¹·TCP_model(θ_k) − measured_k| per measurement, T = the tracker pose (identity for
  /// base-frame data) [m]; includes the measurement noise (√3·σ for σ per coordinate).
  std::vector<double> residual_m;
  /// With a table: |J_θ·(θ_table − θ_k)|, the TCP distance between where the table commands the
  /// robot for the measured TCP and where the robot was when it was measured [m]; else empty.
  std::vector<double> table_m;
  ErrorStats residual;
  ErrorStats table;
};

/// Held-out residuals of `model` (the calibrated geometry) at the measurements, given in the
/// frame of `tracker` (T_base_tracker). Throws MeasurementError for a pose the model cannot
/// reach or a measured TCP outside the table; `table` (optional) must belong to `model`.
[[nodiscard]] HeldOutCheck verify_heldout(const kin::Geometry& model,
                                          const std::vector<Measurement>& measurements,
                                          const RigidTransform& tracker = {},
                                          const comp::Table* table = nullptr);

/// Counts of `values` in `bins` equal bins from 0 to `max_value` (the last also holds larger).
[[nodiscard]] std::vector<int> histogram(const std::vector<double>& values, int bins, double max_value);

}  // namespace tau::calib
