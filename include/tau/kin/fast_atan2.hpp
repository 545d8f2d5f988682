#pragma once
// atan2(y, x) for the real-time path (the nominal IK's joint angles, the compensation table's
// azimuth): one division and a polynomial, no libm call, so its latency is about a third of
// std::atan2's. Absolute error < 3e-14 rad (fast_atan2_test checks it against std::atan2): at
// the TCP < 1e-13 m through the IK; in the table lookup an azimuth error δ moves the
// interpolation point by r·δ, and the correction changes by ~1e-2 rad/m · r·δ.
//
// Reduction: a = min(|x|, |y|), b = max(|x|, |y|), a/b in [0, 1]; above tan(π/8) use
// atan(t) = π/4 + atan((t − 1)/(t + 1)), so the polynomial's argument s has |s| ≤ tan(π/8).
// atan(s) = s·P(s²), P the degree-8 Chebyshev fit of atan(√w)/√w on [0, tan²(π/8)]
// (mpmath.chebyfit, fit error 2.7e-14), evaluated by Estrin's scheme (short dependency chains).
#include <cmath>
#include <numbers>

namespace tau::kin {

/// atan2(y, x) in [−π, π] for finite input (±π on the negative x axis, by the sign of y; +π
/// for y = −0); 0 at the origin; NaN when an input is NaN.
[[nodiscard]] inline double fast_atan2(double y, double x) noexcept {
  constexpr double kTanPi8 = 0.41421356237309504880;
  const double ax = std::fabs(x);
  const double ay = std::fabs(y);
  const double a = ax < ay ? ax : ay;
  const double b = ax < ay ? ay : ax;
  if (a == 0.0 && b == 0.0) return 0.0;
  const bool upper = a > kTanPi8 * b;
  const double s = upper ? (a - b) / (a + b) : a / b;
  const double w = s * s;
  const double w2 = w * w;
  const double w4 = w2 * w2;
  const double p01 = 0.9999999999999732 - 0.33333333330803444 * w;
  const double p23 = 0.19999999604891977 - 0.14285690423839287 * w;
  const double p45 = 0.11110385046148014 - 0.09078392072943424 * w;
  const double p67 = 0.07563703551915192 - 0.05874505621307831 * w;
  const double p03 = p01 + p23 * w2;
  const double p47 = p45 + p67 * w2;
  const double p = p03 + (p47 + 0.030662440370424447 * w4) * w4;
  double angle = s * p + (upper ? 0.25 * std::numbers::pi : 0.0);  // atan(a/b) in [0, π/4]
  if (ay > ax) angle = 0.5 * std::numbers::pi - angle;
  if (x < 0.0) angle = std::numbers::pi - angle;
  return y < 0.0 ? -angle : angle;
}

}  // namespace tau::kin
