#pragma once
// Basic types of the TAU kinematic model (shared/design/kinematics.md). SI units throughout:
// metres, radians. Everything here is fixed-size so real-time code never allocates.
#include <Eigen/Core>
#include <cstdint>

namespace tau::kin {

/// Number of geometric parameters g (kinematics.md §3).
inline constexpr int kNumParams = 63;

using Vec3 = Eigen::Matrix<double, 3, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix<double, 3, 3>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat3x6 = Eigen::Matrix<double, 3, 6>;
/// A 63-vector over the parameters g, in the order of param_names() (design g0 or errors dε).
using ParamVector = Eigen::Matrix<double, kNumParams, 1>;
/// Row-major so that a row (one pose/TCP component over all 63 parameters) is contiguous.
using Mat6xP = Eigen::Matrix<double, 6, kNumParams, Eigen::RowMajor>;
using Mat3xP = Eigen::Matrix<double, 3, kNumParams, Eigen::RowMajor>;

/// Plate pose X = (px, py, pz [m], alpha, beta, gamma [rad]) in the world frame;
/// R_P = Rz(theta_1)·Rx(alpha)·Ry(beta)·Rz(gamma) (kinematics.md §1).
using Pose = Vec6;
inline constexpr int kPx = 0, kPy = 1, kPz = 2, kAlpha = 3, kBeta = 4, kGamma = 5;

/// Result code of every real-time kinematic function (no exceptions on the RT path).
enum class Status : std::uint8_t {
  kOk = 0,
  kUnreachable,          ///< a chain cannot reach the target (|C| > hypot(A, B)) / no sphere intersection
  kOutsideJointLimits,   ///< a solution exists but violates the geometry's joint limits
  kSingular,             ///< singular configuration: degenerate trilateration, singular J1 or J_theta
  kNoConvergence,        ///< Newton did not reach its tolerance within max_iterations
  kInvalidInput,         ///< a non-finite input value
};

/// Short lower-case description, e.g. "unreachable" (static storage, never allocates).
[[nodiscard]] const char* to_string(Status status) noexcept;

}  // namespace tau::kin
