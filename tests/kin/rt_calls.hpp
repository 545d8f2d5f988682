#pragma once
// Calls every real-time function of tau::kin n times on preconstructed inputs and
// returns a checksum of the results (so nothing is optimised away) and the number of calls
// that did not return kOk.
#include <cmath>

#include "tau/kin/kinematics.hpp"

namespace tau::kin::test {

struct RtRun {
  double checksum = 0.0;
  int failures = 0;
};

inline RtRun exercise_rt_functions(const Geometry& geo, int n) noexcept {
  RtRun run;
  const ParamVector g = geo.actual();
  for (int k = 0; k < n; ++k) {
    const double s = 0.001 * (k % 17);
    const Vec3 target(1.30 - s, 0.20 + s, 0.05 - s);
    const IkResult ik = nominal_ik(geo, target);
    const IkResult ik2 = nominal_ik(geo, target, {Branch::kPlus, Branch::kPlus, Branch::kPlus});
    const FkResult fk = nominal_fk(geo, ik.theta_rad);
    const FkResult fk2 = nominal_fk(geo, ik.theta_rad, AssemblyMode::kPlateAbove);
    Pose x0;
    const Status ps = nominal_pose(geo, ik.theta_rad, x0);
    const FullFkResult full = full_fk(geo, ik.theta_rad);
    const FullFkResult full2 = full_fk(g, ik.theta_rad, x0);
    const Vec6 f = residuals(g, ik.theta_rad, full.pose);
    const Mat6 j1 = jacobian_pose(g, ik.theta_rad, full.pose);
    const Mat6xP j2 = jacobian_params(g, ik.theta_rad, full.pose);
    const Eigen::Matrix<double, 6, 3> jt = jacobian_joints(g, ik.theta_rad, full.pose);
    Mat6xP pose_j;
    Mat3xP tcp_j;
    const Status ss = sensitivity(g, ik.theta_rad, full.pose, pose_j, tcp_j);
    Mat3 j_theta;
    const Status js = joint_jacobian(g, ik.theta_rad, full.pose, j_theta);
    const Mat3x6 tj = tcp_jacobian_pose(g, ik.theta_rad[0], full.pose);
    const Vec3 tcp = tcp_of_pose(g, ik.theta_rad[0], full.pose);
    const FullIkResult inv = full_ik(geo, target);
    const FullIkResult inv2 = full_ik(g, target, ik.theta_rad, x0);
    const Approximation approx = jacobian_approximation(geo, ik.theta_rad);
    run.checksum += ik2.theta_rad.sum() + fk.tcp_m.sum() + fk2.tcp_m.sum() + full2.tcp_m.sum() +
                    f.sum() + j1.sum() + j2.sum() + jt.sum() + pose_j.sum() + tcp_j.sum() +
                    j_theta.sum() + tj.sum() + tcp.sum() + inv.theta_rad.sum() +
                    inv2.theta_rad.sum() + approx.tcp_m.sum() + residual_norm_m(g, f) +
                    wrap_angle(7.0 + s) + (geo.within_limits(ik.theta_rad) ? 1.0 : 0.0) +
                    (geo.workspace.contains(target) ? 1.0 : 0.0);
    for (Status st : {ik.status, fk.status, ps, full.status, full2.status, ss, js, inv.status,
                      inv2.status, approx.status}) {
      run.failures += st == Status::kOk ? 0 : 1;
    }
  }
  return run;
}

}  // namespace tau::kin::test
