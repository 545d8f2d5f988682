#pragma once
// The full error model (kinematics.md §2, §5): six chain residuals over the 63 parameters g,
// their analytic Jacobians, pose/TCP sensitivities, Newton–Raphson forward kinematics, the
// joint Jacobian J_theta, a full-model inverse and the paper's Jacobian approximation.
//
// Every function here is real-time safe: noexcept, no allocation, fixed-size Eigen types.
// Functions taking `g` evaluate at arbitrary parameters (e.g. geometry.actual(), or g0 + an
// estimate during identification); those taking a Geometry use geometry.actual() unless noted.
#include <cstdint>

#include "tau/kin/geometry.hpp"
#include "tau/kin/types.hpp"

namespace tau::kin {

// ---- chain equations --------------------------------------------------------------------------

/// f_j = |A_j − B_j|² − L_j², j = 1..6 [m²], at parameters g, joints theta [rad], pose x.
[[nodiscard]] Vec6 residuals(const ParamVector& g, const Vec3& theta_rad, const Pose& x) noexcept;
/// J1 = ∂f/∂X (6×6) [m² per m or rad].
[[nodiscard]] Mat6 jacobian_pose(const ParamVector& g, const Vec3& theta_rad, const Pose& x) noexcept;
/// J2 = ∂f/∂g (6×63); zero columns for tcp.* (the TCP is not in the chains).
[[nodiscard]] Mat6xP jacobian_params(const ParamVector& g, const Vec3& theta_rad,
                                     const Pose& x) noexcept;
/// ∂f/∂theta (6×3).
[[nodiscard]] Eigen::Matrix<double, 6, 3> jacobian_joints(const ParamVector& g,
                                                          const Vec3& theta_rad,
                                                          const Pose& x) noexcept;
/// Residual of a pose as a length: max_j |f_j| / (2 L_j) [m] (≈ the worst link-length misfit).
[[nodiscard]] double residual_norm_m(const ParamVector& g, const Vec6& f) noexcept;

// ---- TCP ----------------------------------------------------------------------------------------

/// Plate orientation R_P = Rz(theta_1)·Rx(alpha)·Ry(beta)·Rz(gamma).
[[nodiscard]] Mat3 plate_rotation(double theta1_rad, const Pose& x) noexcept;
/// TCP = p + R_P·t [m, world], t = (tcp.x, tcp.y, tcp.z) of g.
[[nodiscard]] Vec3 tcp_of_pose(const ParamVector& g, double theta1_rad, const Pose& x) noexcept;
/// ∂TCP/∂X (3×6).
[[nodiscard]] Mat3x6 tcp_jacobian_pose(const ParamVector& g, double theta1_rad, const Pose& x) noexcept;

// ---- sensitivities ----------------------------------------------------------------------------

/// Pose sensitivity J = ∂X/∂g = −J1⁻¹·J2 (6×63) and TCP sensitivity
/// J_tcp,g = (∂TCP/∂X)·J + ∂TCP/∂g (3×63) at a pose x that solves the chains for (g, theta).
/// Returns kSingular (outputs untouched) when J1 is singular.
[[nodiscard]] Status sensitivity(const ParamVector& g, const Vec3& theta_rad, const Pose& x,
                                 Mat6xP& pose_jacobian, Mat3xP& tcp_jacobian) noexcept;
/// J_theta = ∂TCP/∂theta (3×3) of the full model at a solved pose x. kSingular if J1 is singular.
[[nodiscard]] Status joint_jacobian(const ParamVector& g, const Vec3& theta_rad, const Pose& x,
                                    Mat3& j_theta) noexcept;

// ---- forward kinematics of the full model -----------------------------------------------------

struct NewtonOptions {
  int max_iterations = 20;
  double tolerance_m = 1e-13;  ///< converged when residual_norm_m ≤ this [m]
};

struct FullFkResult {
  Pose pose = Pose::Zero();   ///< plate pose X
  Vec3 tcp_m = Vec3::Zero();  ///< TCP, world [m]
  int iterations = 0;         ///< Newton updates taken (0 when the start already solved it)
  double residual_m = 0.0;    ///< residual_norm_m at the returned pose [m]
  Status status = Status::kInvalidInput;  ///< kOk, kNoConvergence, kSingular (J1), kUnreachable (start), kInvalidInput
};

/// Newton–Raphson X ← X − J1⁻¹ f at parameters g from a start pose.
[[nodiscard]] FullFkResult full_fk(const ParamVector& g, const Vec3& theta_rad, const Pose& start,
                                   const NewtonOptions& options = {}) noexcept;
/// Full FK of the real robot (geometry.actual()), started from the nominal closed form of the
/// design (geometry's assembly mode).
[[nodiscard]] FullFkResult full_fk(const Geometry& geometry, const Vec3& theta_rad,
                                   const NewtonOptions& options = {}) noexcept;

// ---- inverse kinematics of the full model -----------------------------------------------------

struct FullIkResult {
  Vec3 theta_rad = Vec3::Zero();  ///< joints that put the real robot's TCP at the target
  Pose pose = Pose::Zero();       ///< full-model plate pose at theta_rad
  Vec3 tcp_m = Vec3::Zero();      ///< full-model TCP at theta_rad [m]
  int iterations = 0;             ///< Newton updates on theta
  double error_m = 0.0;           ///< |tcp_m − target| [m]
  Status status = Status::kInvalidInput;  ///< kOk, or the failing step's status; kOutsideJointLimits if the solution breaks the limits
};

/// Where the Geometry overload of full_ik starts the inner full FK. Both start theta at the
/// nominal IK of the design; they differ in the start plate pose.
enum class IkStart : std::uint8_t {
  /// The nominal closed-form FK at the nominal joints (the geometry's assembly mode). Its
  /// lower-z choice flips to the mirror assembly just above the workspace (z ≳ 0.21 m at
  /// tau-ref-1), where the inverse then fails.
  kClosedFormPose,
  /// The plate pose p = x − Rz(θ1)·t (angles zero, t the design's TCP offset) that belongs to
  /// the nominal joints. Also solves just above the workspace (a compensation table's ghost
  /// nodes); used by the table and by calibration.
  kTcpOffsetPose,
};

struct InverseOptions {
  int max_iterations = 20;
  double tolerance_m = 1e-13;  ///< converged when |TCP − target| ≤ this [m]
  NewtonOptions fk = {};       ///< for the inner full FK
  IkStart start = IkStart::kClosedFormPose;  ///< start pose (Geometry overload only)
};

/// Exact inverse of the real robot (geometry.actual()): Newton on theta, theta ← theta −
/// J_theta⁻¹ (TCP(theta) − target), started from the nominal IK of the design and the plate
/// pose chosen by options.start. On success theta_rad is wrapped to (−π, π] and the status is
/// kOutsideJointLimits (theta_rad filled) when the solution breaks the geometry's limits.
[[nodiscard]] FullIkResult full_ik(const Geometry& geometry, const Vec3& tcp_m,
                                   const InverseOptions& options = {}) noexcept;
/// Same at parameters g from a given start theta and start pose (warm start, e.g. a neighbour
/// node of a table). Does not check joint limits (no Geometry).
[[nodiscard]] FullIkResult full_ik(const ParamVector& g, const Vec3& tcp_m,
                                   const Vec3& theta_start_rad, const Pose& pose_start,
                                   const InverseOptions& options = {}) noexcept;

// ---- Jacobian approximation (paper §4.2, kinematics.md §5) ------------------------------------

struct Approximation {
  Pose pose = Pose::Zero();          ///< X_nominal(theta) + J·dε
  Vec3 tcp_m = Vec3::Zero();         ///< TCP of that pose, p + R_P·t with t of g0 + dε [m] (the paper's, §7)
  Vec3 tcp_linear_m = Vec3::Zero();  ///< fully linear TCP_nominal(theta) + J_tcp,g·dε [m]
  Status status = Status::kInvalidInput;
};

/// X ≈ X_nominal(theta) + J·dε with J at the nominal design and nominal pose, dε = geometry.errors.
/// At tau-ref-1, home, 1 mm on link1.L: |tcp_m − full_fk().tcp_m| = 1.696 µm (golden file).
[[nodiscard]] Approximation jacobian_approximation(const Geometry& geometry,
                                                   const Vec3& theta_rad) noexcept;

}  // namespace tau::kin
