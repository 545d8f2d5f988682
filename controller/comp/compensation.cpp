#include "tau/comp/compensation.hpp"

#include <Eigen/LU>

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/kin/params.hpp"

namespace tau::comp {

namespace {

std::string point(const kin::Vec3& x) {
  std::ostringstream s;
  s.precision(6);
  s << "(" << x.x() << ", " << x.y() << ", " << x.z() << ") m";
  return s.str();
}

}  // namespace

const char* to_string(CompStatus status) noexcept {
  switch (status) {
    case CompStatus::kOk: return "ok";
    case CompStatus::kOutsideTable: return "outside the compensation table";
    case CompStatus::kUnreachable: return "unreachable";
    case CompStatus::kOutsideJointLimits: return "outside the joint limits";
  }
  return "unknown";
}

GridSpec grid_for(const kin::Geometry& geometry, double spacing_m) {
  const kin::Workspace& w = geometry.workspace;
  GridSpec s;
  s.r_min_m = w.radius_min_m;
  s.r_max_m = w.radius_max_m;
  s.phi_min_rad = w.azimuth_min_rad;
  s.phi_max_rad = w.azimuth_max_rad;
  s.z_min_m = w.z_min_m;
  s.z_max_m = w.z_max_m;
  s.spacing_m = spacing_m;
  s.spacing_r_m = kRadialSpacingRatio * spacing_m;
  s.spacing_phi_m = spacing_m;
  s.spacing_z_m = kHeightSpacingRatio * spacing_m;
  return s;
}

kin::Vec3 exact_correction(const kin::Geometry& geometry, const kin::Vec3& tcp_m) {
  const kin::IkResult nominal = kin::nominal_ik(geometry, tcp_m);
  if (nominal.status != kin::Status::kOk && nominal.status != kin::Status::kOutsideJointLimits) {
    throw std::runtime_error("nominal IK failed at " + point(tcp_m) + ": " +
                             kin::to_string(nominal.status));
  }
  // Table nodes just outside the workspace may break the joint limits; the correction is still
  // well defined there and needed for the interpolation stencil.
  const kin::FullIkResult real =
      kin::full_ik(geometry, tcp_m, {.start = kin::IkStart::kTcpOffsetPose});
  if (real.status != kin::Status::kOk && real.status != kin::Status::kOutsideJointLimits) {
    throw std::runtime_error("full-model inverse failed at " + point(tcp_m) + ": " +
                             kin::to_string(real.status));
  }
  kin::Vec3 d = real.theta_rad - nominal.theta_rad;
  for (int i = 0; i < 3; ++i) d(i) = kin::wrap_angle(d(i));
  return d;
}

bool first_order_correction(const kin::Geometry& geometry, const kin::Vec3& tcp_m,
                            kin::Vec3& dtheta_rad) noexcept {
  const kin::IkResult nominal = kin::nominal_ik(geometry, tcp_m);
  if (nominal.status != kin::Status::kOk && nominal.status != kin::Status::kOutsideJointLimits) {
    return false;
  }
  kin::Pose pose;
  if (kin::nominal_pose(geometry, nominal.theta_rad, pose) != kin::Status::kOk) return false;
  kin::Mat6xP pose_j;
  kin::Mat3xP tcp_j;
  kin::Mat3 j_theta;
  if (kin::sensitivity(geometry.nominal, nominal.theta_rad, pose, pose_j, tcp_j) !=
          kin::Status::kOk ||
      kin::joint_jacobian(geometry.nominal, nominal.theta_rad, pose, j_theta) != kin::Status::kOk) {
    return false;
  }
  const kin::Vec3 dx = tcp_j * geometry.errors;
  const Eigen::PartialPivLU<kin::Mat3> lu(j_theta);
  dtheta_rad = -lu.solve(dx);
  return dtheta_rad.allFinite();
}

Table build_table(const kin::Geometry& geometry, double spacing_m, unsigned threads) {
  const kin::Geometry g = geometry;  // shared read-only by the workers
  return Table::build(
      grid_for(g, spacing_m), kin::geometry_hash(g),
      [&g](const Eigen::Vector3d& x) { return exact_correction(g, x); }, threads);
}

Table load_table(const std::string& path, const kin::Geometry& geometry) {
  return Table::load(path, kin::geometry_hash(geometry));
}

CompStatus compensated_ik(const Table& table, const kin::Geometry& geometry, const kin::Vec3& tcp_m,
                          kin::Vec3& theta_rad) noexcept {
  const kin::IkResult nominal = kin::nominal_ik(geometry, tcp_m);
  if (nominal.status != kin::Status::kOk && nominal.status != kin::Status::kOutsideJointLimits) {
    return CompStatus::kUnreachable;
  }
  theta_rad = nominal.theta_rad;
  Eigen::Vector3d d;
  if (table.lookup(tcp_m, d) != LookupResult::kOk) return CompStatus::kOutsideTable;
  theta_rad += d;
  for (int i = 0; i < 3; ++i) theta_rad(i) = kin::wrap_angle(theta_rad(i));
  if (!geometry.within_limits(theta_rad)) return CompStatus::kOutsideJointLimits;
  return CompStatus::kOk;
}

}  // namespace tau::comp
