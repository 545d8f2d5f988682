#pragma once
// Drive counts <-> arm angle. The drives take targets and report positions in counts; the
// controller works in radians of arm rotation about the column axis.
//
//   counts = zero_offset_counts + round(theta_rad * counts_per_rad)
//
// counts_per_rad comes from configuration: for an encoder with E counts per motor revolution
// and a gear ratio G (motor turns per arm turn), counts_per_rad = E * G / (2 pi). The TCP moves
// r * (1 / counts_per_rad) per count at radius r (about 1.35 m at home, 1.20-1.50 m in the
// workspace), so 2^20 counts/rev and G = 64 give 1.07e7 counts/rad, 0.13 um per count at 1.35 m.
#include <cmath>
#include <cstdint>
#include <numbers>

namespace tau::canopen {

struct AxisScale {
  double counts_per_rad = 1048576.0 * 64.0 / (2.0 * std::numbers::pi);  ///< [counts/rad]
  std::int32_t zero_offset_counts = 0;  ///< drive position at theta = 0 [counts]
};

[[nodiscard]] constexpr double counts_per_rad_from(double counts_per_motor_rev,
                                                   double gear_ratio) noexcept {
  return counts_per_motor_rev * gear_ratio / (2.0 * std::numbers::pi);
}

/// TCP displacement of one count at radius `tcp_radius_m` [m].
[[nodiscard]] constexpr double tcp_per_count_m(double counts_per_rad, double tcp_radius_m) noexcept {
  return tcp_radius_m / counts_per_rad;
}

/// Arm angle [rad] -> drive counts, rounded to nearest and saturated to the int32 range.
[[nodiscard]] inline std::int32_t to_counts(double theta_rad, const AxisScale& scale) noexcept {
  const double c = std::nearbyint(theta_rad * scale.counts_per_rad) + scale.zero_offset_counts;
  if (!(c > -2147483648.0)) return INT32_MIN;  // also NaN
  if (c >= 2147483647.0) return INT32_MAX;
  return static_cast<std::int32_t>(c);
}

/// Drive counts -> arm angle [rad].
[[nodiscard]] constexpr double to_rad(std::int32_t counts, const AxisScale& scale) noexcept {
  return (static_cast<double>(counts) - static_cast<double>(scale.zero_offset_counts)) /
         scale.counts_per_rad;
}

/// Drive velocity [counts/s] -> arm angular velocity [rad/s].
[[nodiscard]] constexpr double to_rad_per_s(std::int32_t counts_per_s, const AxisScale& scale) noexcept {
  return static_cast<double>(counts_per_s) / scale.counts_per_rad;
}

}  // namespace tau::canopen
