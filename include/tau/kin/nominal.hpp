#pragma once
// Nominal closed forms (kinematics.md §4) on the design g0 of a Geometry, ignoring its errors.
// Real-time safe: noexcept, no allocation, fixed-size types.
#include <array>

#include "tau/kin/geometry.hpp"
#include "tau/kin/types.hpp"

namespace tau::kin {

struct IkResult {
  Vec3 theta_rad = Vec3::Zero();  ///< joint angles, each wrapped to (−pi, pi]
  Status status = Status::kInvalidInput;  ///< kOk, kUnreachable, kOutsideJointLimits (theta filled), kSingular (target on the column axis), kInvalidInput
};

struct FkResult {
  Vec3 tcp_m = Vec3::Zero();    ///< TCP, world [m]
  Vec3 plate_m = Vec3::Zero();  ///< plate origin p, world [m]; plate orientation is Rz(theta_1)
  Status status = Status::kInvalidInput;  ///< kOk, kUnreachable (no intersection), kSingular, kInvalidInput
};

/// Nominal inverse kinematics of the TCP [m, world] with the geometry's working branches;
/// checks the joint limits.
[[nodiscard]] IkResult nominal_ik(const Geometry& geometry, const Vec3& tcp_m) noexcept;
/// Same with explicit branches (any of the 8 combinations); still checks the joint limits.
[[nodiscard]] IkResult nominal_ik(const Geometry& geometry, const Vec3& tcp_m,
                                  const std::array<Branch, 3>& branches) noexcept;

/// Nominal forward kinematics by trilateration with the geometry's assembly mode.
[[nodiscard]] FkResult nominal_fk(const Geometry& geometry, const Vec3& theta_rad) noexcept;
/// Same with an explicit assembly mode.
[[nodiscard]] FkResult nominal_fk(const Geometry& geometry, const Vec3& theta_rad,
                                  AssemblyMode mode) noexcept;

/// The nominal plate pose (p, 0, 0, 0) for theta, or status != kOk.
[[nodiscard]] Status nominal_pose(const Geometry& geometry, const Vec3& theta_rad, Pose& pose) noexcept;

/// Wraps an angle to (−pi, pi].
[[nodiscard]] double wrap_angle(double angle_rad) noexcept;

}  // namespace tau::kin
