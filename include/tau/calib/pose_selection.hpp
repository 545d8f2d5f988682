#pragma once
// Calibration poses chosen for observability (issue 29): a dense set of candidate poses inside
// the workspace, away from the joint limits and singular configurations, and a greedy choice
// refined by exchange that maximises an observability index of the identification Jacobian of
// the identifiable parameters. Not real-time: allocates and throws.
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "tau/kin/geometry.hpp"
#include "tau/kin/types.hpp"

namespace tau::calib {

/// Observability indices of a stacked identification Jacobian J (3K × m, the identifiable
/// columns; lengths in m, angles in rad, which the 0.2 mm / 0.2 mrad errors weigh alike) with
/// singular values σ_1 ≥ … ≥ σ_m (Borm & Menq; Nahvi & Hollerbach).
enum class ObservabilityIndex : std::uint8_t {
  kO1,  ///< (σ_1·…·σ_m)^(1/m) / √K: the volume of the error ellipsoid (D-optimality)
  kO3,  ///< σ_m: the worst-observed direction (E-optimality)
  kO4,  ///< σ_m² / σ_1: the noise amplification index
  /// Not an index of J alone: the mean prediction variance of the TCP over the workspace,
  /// trace(A·(JᵀJ + w²I)⁻¹) with A = the mean J_xᵀJ_x over workspace points (I-optimality),
  /// minimised; what the accuracy on random workspace points measures.
  kPredictionVariance,
};

/// "o1", "o3", "o4", "pv"; throws std::invalid_argument for anything else.
[[nodiscard]] ObservabilityIndex parse_observability_index(const std::string& text);
[[nodiscard]] const char* to_string(ObservabilityIndex index) noexcept;

struct Observability {
  double o1 = 0.0;
  double o3 = 0.0;
  double o4 = 0.0;
  double condition = 0.0;  ///< σ_1 / σ_m
  /// o1, o3 or o4 (larger is better); 0 for kPredictionVariance (see predicted_errors).
  [[nodiscard]] double value(ObservabilityIndex index) const noexcept;
};

/// The indices of J (rows 3 per pose; K = rows / 3).
[[nodiscard]] Observability observability(const Eigen::MatrixXd& J);

struct PoseSelectionOptions {
  ObservabilityIndex index = ObservabilityIndex::kO1;
  int candidates = 1500;      ///< random workspace TCPs tried as candidates
  std::uint64_t seed = 1;     ///< of the candidate set
  double limit_margin_rad = 0.035;  ///< every joint limit (absolute, relative) kept this far (2°)
  double max_joint_condition = 6.0; ///< cond(J_θ) of a candidate at most this (design: ≤ 5.1)
  /// Noise per coordinate [m] and prior σ of the errors [m, rad] of `identify`: the greedy
  /// start maximises log det(JᵀJ + (noise/prior)²·I), the information the MAP estimate uses.
  double noise_m = 10e-6;
  double prior_sigma = 1e-3;
  int exchange_passes = 4;    ///< passes of the exchange over all chosen poses (stops early)
  int workspace_points = 400; ///< workspace sample of kPredictionVariance (seed + 7)
  /// o3/o4 exchange: candidates evaluated exactly per slot, the best by a first-order screen
  /// of the smallest eigenvalues; 0 = all (slow: an eigen solver per candidate).
  int screen = 40;
};

struct PoseSelection {
  std::vector<kin::Vec3> theta_rad;  ///< the chosen poses [rad]
  std::vector<int> parameters;       ///< identifiable columns the indices are taken over
  Observability chosen;              ///< of the chosen poses
  int candidates = 0;                ///< usable candidates (after the margins)
  int exchanges = 0;                 ///< swaps made by the exchange passes
};

/// Candidate poses: nominal IK of `count` random workspace TCPs (seeded), kept when the joints
/// are within the limits by the margin and cond(J_θ) is at most the limit.
[[nodiscard]] std::vector<kin::Vec3> candidate_poses(const kin::Geometry& geometry,
                                                     const PoseSelectionOptions& options);

/// Chooses `count` distinct poses among the candidates: greedy on log det(JᵀJ + w²I) (w from
/// the prior; for kPredictionVariance greedy on that), then exchange passes (remove one, add
/// the best candidate) improving the chosen index; identifiable parameters from analyze(design). Throws std::invalid_argument when
/// count is below the number needed for the identifiable parameters or above the candidates.
[[nodiscard]] PoseSelection select_poses(const kin::Geometry& design, int count,
                                         const PoseSelectionOptions& options = {});

/// Poses file: header `theta1,theta2,theta3` (rad), one pose a line. Reading checks every
/// value is finite and every pose distinct; errors are CsvError (`FILE:LINE: problem`).
/// `lines` (optional) receives each pose's line in the file.
[[nodiscard]] std::vector<kin::Vec3> read_poses_csv(const std::string& path,
                                                    std::vector<int>* lines = nullptr);
void write_poses_csv(const std::string& path, const std::vector<kin::Vec3>& theta_rad);

/// The prediction of the identification's noise at workspace points: for each target, the
/// RMS TCP error √trace(σ²·J_x·(JᵀJ + w²I)⁻¹·J_xᵀ) the measurement noise alone leaves after
/// identifying at `theta_rad` [m] (J, J_x over `parameters` at the design).
[[nodiscard]] std::vector<double> predicted_errors(const kin::Geometry& design,
                                                   const std::vector<kin::Vec3>& theta_rad,
                                                   const std::vector<int>& parameters,
                                                   const std::vector<kin::Vec3>& targets,
                                                   double noise_m = 10e-6,
                                                   double prior_sigma = 1e-3);

}  // namespace tau::calib
