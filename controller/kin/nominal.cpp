// Nominal closed forms (kinematics.md §4): IK by three "A cos + B sin = C" equations, FK by
// trilateration of the three equivalent chains. Real-time safe.
#include "tau/kin/nominal.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "tau/kin/fast_atan2.hpp"
#include "tau/kin/params.hpp"

namespace tau::kin {
namespace {
// |C| / hypot(A, B) may exceed 1 by rounding at the edge of the reach.
constexpr double kAcosSlack = 1e-12;

Vec3 point(const ParamVector& g, int link, LinkParam x) noexcept {
  return Vec3(g[link_index(link, x)], g[link_index(link, static_cast<LinkParam>(static_cast<int>(x) + 1))],
              g[link_index(link, static_cast<LinkParam>(static_cast<int>(x) + 2))]);
}
Vec3 u_of(const ParamVector& g, int link) noexcept { return point(g, link, LinkParam::kUx); }
Vec3 w_of(const ParamVector& g, int link) noexcept { return point(g, link, LinkParam::kWx); }
double height(const ParamVector& g, int arm) noexcept { return g[arm_index(arm, ArmParam::kBz)]; }
double length(const ParamVector& g, int link) noexcept { return g[link_index(link, LinkParam::kL)]; }

// Rz(c, s) · v
Vec3 rot_z(double c, double s, const Vec3& v) noexcept {
  return Vec3(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z());
}

// Solves |Rz(theta)·v − c| = L for theta on the given branch: A cos θ + B sin θ = C,
// θ = atan2(B, A) ± acos(C / h), h = hypot(A, B). Evaluated as one atan2 of
// (cos θ, sin θ)·h² = (A C ∓ B s, B C ± A s), s = sqrt(h² − C²), which also yields cos θ, sin θ.
struct ChainAngle {
  double theta, c, s;
};
Status solve_chain(const Vec3& v, const Vec3& c, double L, Branch branch, ChainAngle& out) noexcept {
  const double a = c.x() * v.x() + c.y() * v.y();
  const double b = c.y() * v.x() - c.x() * v.y();
  const double rhs = 0.5 * (v.squaredNorm() + c.squaredNorm() - L * L) - c.z() * v.z();
  const double h2 = a * a + b * b;
  if (!(h2 > 1e-24)) return Status::kSingular;  // target (nearly) on the column axis
  double disc = h2 - rhs * rhs;
  if (disc < 0.0) {
    // |C| / h may exceed 1 by rounding at the edge of the reach.
    if (rhs * rhs > h2 * (1.0 + 2.0 * kAcosSlack)) return Status::kUnreachable;
    disc = 0.0;
  }
  const double sq = branch == Branch::kPlus ? std::sqrt(disc) : -std::sqrt(disc);
  const double cos_h2 = a * rhs - b * sq;
  const double sin_h2 = b * rhs + a * sq;
  out.theta = fast_atan2(sin_h2, cos_h2);
  if (out.theta <= -std::numbers::pi) out.theta = std::numbers::pi;  // atan2(−0, x < 0): keep (−pi, pi]
  out.c = cos_h2 / h2;
  out.s = sin_h2 / h2;
  return Status::kOk;
}

}  // namespace

double wrap_angle(double angle_rad) noexcept {
  if (angle_rad > -std::numbers::pi && angle_rad <= std::numbers::pi) return angle_rad;
  double a = std::remainder(angle_rad, 2.0 * std::numbers::pi);  // in [−pi, pi]
  if (a <= -std::numbers::pi) a += 2.0 * std::numbers::pi;
  return a;
}

IkResult nominal_ik(const Geometry& geometry, const Vec3& tcp_m) noexcept {
  return nominal_ik(geometry, tcp_m, geometry.branches);
}

IkResult nominal_ik(const Geometry& geometry, const Vec3& tcp_m,
                    const std::array<Branch, 3>& branches) noexcept {
  IkResult result;
  if (!tcp_m.allFinite()) return result;  // kInvalidInput
  const ParamVector& g = geometry.nominal;
  const Vec3 t(g[tcp_index(0)], g[tcp_index(1)], g[tcp_index(2)]);
  // Chain 1 (link 1): |(0,0,bz1) + Rz(θ1)(u1 − w1 + t) − x| = L1, since p = x − Rz(θ1)·t.
  ChainAngle j1{}, j2{}, j3{};
  result.status = solve_chain(u_of(g, 1) - w_of(g, 1) + t, tcp_m - Vec3(0.0, 0.0, height(g, 1)),
                              length(g, 1), branches[0], j1);
  if (result.status != Status::kOk) return result;
  const double c1 = j1.c, s1 = j1.s;
  const Vec3 p = tcp_m - rot_z(c1, s1, t);
  // Chains 2 (link 4) and 3 (link 6): |(0,0,bz_k) + Rz(θ_k)·u − (p + Rz(θ1)·w)| = L.
  result.status = solve_chain(u_of(g, 4), p + rot_z(c1, s1, w_of(g, 4)) - Vec3(0.0, 0.0, height(g, 2)),
                              length(g, 4), branches[1], j2);
  if (result.status != Status::kOk) return result;
  result.status = solve_chain(u_of(g, 6), p + rot_z(c1, s1, w_of(g, 6)) - Vec3(0.0, 0.0, height(g, 3)),
                              length(g, 6), branches[2], j3);
  if (result.status != Status::kOk) return result;
  const double theta1 = j1.theta, theta2 = j2.theta, theta3 = j3.theta;
  result.theta_rad = Vec3(theta1, theta2, theta3);
  result.status = geometry.within_limits(result.theta_rad) ? Status::kOk : Status::kOutsideJointLimits;
  return result;
}

FkResult nominal_fk(const Geometry& geometry, const Vec3& theta_rad) noexcept {
  return nominal_fk(geometry, theta_rad, geometry.assembly_mode);
}

FkResult nominal_fk(const Geometry& geometry, const Vec3& theta_rad, AssemblyMode mode) noexcept {
  FkResult result;
  if (!theta_rad.allFinite()) return result;  // kInvalidInput
  const ParamVector& g = geometry.nominal;
  const double c1 = std::cos(theta_rad[0]), s1 = std::sin(theta_rad[0]);
  const double c2 = std::cos(theta_rad[1]), s2 = std::sin(theta_rad[1]);
  const double c3 = std::cos(theta_rad[2]), s3 = std::sin(theta_rad[2]);
  // Sphere centres S_k = T_arm_k(θ_k)·u − Rz(θ1)·w for the chains' first links 1, 4, 6.
  const Vec3 s_1 = Vec3(0.0, 0.0, height(g, 1)) + rot_z(c1, s1, u_of(g, 1) - w_of(g, 1));
  const Vec3 s_2 = Vec3(0.0, 0.0, height(g, 2)) + rot_z(c2, s2, u_of(g, 4)) - rot_z(c1, s1, w_of(g, 4));
  const Vec3 s_3 = Vec3(0.0, 0.0, height(g, 3)) + rot_z(c3, s3, u_of(g, 6)) - rot_z(c1, s1, w_of(g, 6));
  const double r1 = length(g, 1), r2 = length(g, 4), r3 = length(g, 6);
  // Trilateration in the frame (ex, ey, ez) spanned by the centres.
  const Vec3 d12 = s_2 - s_1;
  const double d = d12.norm();
  if (!(d > 1e-9)) {
    result.status = Status::kSingular;
    return result;
  }
  const Vec3 ex = d12 / d;
  const Vec3 d13 = s_3 - s_1;
  const double i = ex.dot(d13);
  const Vec3 ey_raw = d13 - i * ex;
  const double j = ey_raw.norm();
  if (!(j > 1e-9)) {
    result.status = Status::kSingular;  // collinear centres
    return result;
  }
  const Vec3 ey = ey_raw / j;
  const Vec3 ez = ex.cross(ey);
  const double x = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d);
  const double y = (r1 * r1 - r3 * r3 + i * i + j * j) / (2.0 * j) - i * x / j;
  const double z2 = r1 * r1 - x * x - y * y;
  if (z2 < 0.0) {
    result.status = Status::kUnreachable;  // the three spheres do not meet
    return result;
  }
  const double z = std::sqrt(z2);
  const Vec3 base = s_1 + x * ex + y * ey;
  // Plate below: the solution with the lower z.
  const bool up = (ez.z() >= 0.0) == (mode == AssemblyMode::kPlateAbove);
  result.plate_m = up ? Vec3(base + z * ez) : Vec3(base - z * ez);
  const Vec3 t(g[tcp_index(0)], g[tcp_index(1)], g[tcp_index(2)]);
  result.tcp_m = result.plate_m + rot_z(c1, s1, t);
  result.status = Status::kOk;
  return result;
}

Status nominal_pose(const Geometry& geometry, const Vec3& theta_rad, Pose& pose) noexcept {
  const FkResult fk = nominal_fk(geometry, theta_rad);
  if (fk.status != Status::kOk) return fk.status;
  pose << fk.plate_m, 0.0, 0.0, 0.0;
  return Status::kOk;
}

}  // namespace tau::kin
