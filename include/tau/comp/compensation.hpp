#pragma once
// Compensation of a calibrated robot (design note §6): the joint angles that put the *real*
// robot's TCP (geometry.actual()) at a desired position, from the nominal closed-form IK plus a
// correction dθ = θ_real(x) − θ_nominal(x) that is precomputed exactly (full-model Newton) on a
// grid and interpolated in the loop.
#include <cstdint>
#include <string>

#include "tau/comp/table.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/kin/types.hpp"

namespace tau::comp {

/// Default node spacing along the azimuth (arc length at r_max) [m]; the radius and z use
/// fixed fractions of it. The correction field curves most toward the outer top corner of the
/// workspace (arms near full extension at r_max, z_max): at tau-ref-1 with all 63 errors at
/// σ = 0.5 mm / 0.5 mrad, 20 mm on every axis leaves 0.16–0.18 µm; 7.5 mm radially, 25 mm along
/// the azimuth and 10 mm in z leave ≈ 0.02 µm (tricubic error falls with the cube of the
/// spacing). Default grid: 43 × 318 × 43 nodes, 7.1 MB (float32 nodes).
inline constexpr double kDefaultSpacingM = 0.025;
inline constexpr double kRadialSpacingRatio = 0.3;
inline constexpr double kHeightSpacingRatio = 0.4;

/// Result of the compensated inverse (real-time path).
enum class CompStatus : std::uint8_t {
  kOk = 0,
  kOutsideTable,        ///< the target lies outside the table's workspace box
  kUnreachable,         ///< the nominal IK has no solution (or non-finite input)
  kOutsideJointLimits,  ///< the compensated joints break the geometry's joint limits (theta filled)
};

/// Short lower-case description (static storage).
[[nodiscard]] const char* to_string(CompStatus status) noexcept;

/// The table's grid over the geometry's workspace: spacing_m along the azimuth (arc at r_max),
/// kRadialSpacingRatio·spacing_m along the radius, kHeightSpacingRatio·spacing_m in z.
[[nodiscard]] GridSpec grid_for(const kin::Geometry& geometry, double spacing_m = kDefaultSpacingM);

/// Exact correction at one TCP [m, world]: full-model inverse of geometry.actual()
/// (kin::full_ik started at kin::IkStart::kTcpOffsetPose, joint limits not enforced, so it also
/// serves the table's ghost nodes) minus the nominal IK of the design [rad]. Throws std::runtime_error naming the point when either fails.
[[nodiscard]] kin::Vec3 exact_correction(const kin::Geometry& geometry, const kin::Vec3& tcp_m);

/// The paper's first-order correction dθ = −J_θ⁻¹·J_tcp,g·dε at the nominal design and pose
/// [rad]. Returns false when the nominal IK fails or the Jacobians are singular.
[[nodiscard]] bool first_order_correction(const kin::Geometry& geometry, const kin::Vec3& tcp_m,
                                          kin::Vec3& dtheta_rad) noexcept;

/// Builds the exact correction table over the geometry's workspace on `threads` threads
/// (0 = all cores). Throws for a node where the inverse fails.
[[nodiscard]] Table build_table(const kin::Geometry& geometry, double spacing_m = kDefaultSpacingM,
                                unsigned threads = 0);

/// Loads a table and refuses one built for another geometry (kin::geometry_hash).
[[nodiscard]] Table load_table(const std::string& path, const kin::Geometry& geometry);

/// Compensated inverse: nominal IK of the design plus the table's correction. Real-time safe:
/// noexcept, no allocation, constant time. theta_rad is written whenever a nominal solution
/// exists (also for kOutsideJointLimits); on kOutsideTable it holds the uncompensated IK.
[[nodiscard]] CompStatus compensated_ik(const Table& table, const kin::Geometry& geometry,
                                        const kin::Vec3& tcp_m, kin::Vec3& theta_rad) noexcept;

}  // namespace tau::comp
