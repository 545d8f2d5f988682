// The full error model (kinematics.md §2, §5). Real-time safe: fixed-size Eigen, no allocation.
#include "tau/kin/full_model.hpp"

#include <Eigen/LU>
#include <array>
#include <cmath>
#include <limits>

#include "tau/kin/nominal.hpp"
#include "tau/kin/params.hpp"

namespace tau::kin {
namespace {

// J1 (or J_theta) counts as singular when its smallest LU pivot is below this fraction of the
// largest (exact singularity, e.g. plate points that do not see the orientation, gives 0).
constexpr double kMinPivotRatio = 1e-12;

// LU with partial pivoting of a small fixed-size matrix, fully unrollable by the compiler
// (Eigen's PartialPivLU takes a generic path for these sizes). Real-time safe.
template <int N>
class SmallLu {
 public:
  explicit SmallLu(const Eigen::Matrix<double, N, N>& a) noexcept : lu_(a) {
    double max_pivot = 0.0, min_pivot = std::numeric_limits<double>::infinity();
    for (int k = 0; k < N; ++k) {
      int p = k;
      double best = std::abs(lu_(k, k));
      for (int i = k + 1; i < N; ++i) {
        const double v = std::abs(lu_(i, k));
        if (v > best) {
          best = v;
          p = i;
        }
      }
      perm_[k] = p;
      if (p != k) lu_.row(k).swap(lu_.row(p));
      max_pivot = best > max_pivot ? best : max_pivot;
      min_pivot = best < min_pivot ? best : min_pivot;
      if (!(best > 0.0)) {
        singular_ = true;
        return;
      }
      const double inv = 1.0 / lu_(k, k);
      for (int i = k + 1; i < N; ++i) {
        const double m = lu_(i, k) * inv;
        lu_(i, k) = m;
        for (int j = k + 1; j < N; ++j) lu_(i, j) -= m * lu_(k, j);
      }
    }
    singular_ = !(min_pivot > kMinPivotRatio * max_pivot);
  }

  [[nodiscard]] bool singular() const noexcept { return singular_; }

  template <int M>
  [[nodiscard]] Eigen::Matrix<double, N, M> solve(const Eigen::Matrix<double, N, M>& b) const noexcept {
    Eigen::Matrix<double, N, M> x = b;
    for (int k = 0; k < N; ++k) {
      if (perm_[k] != k) x.row(k).swap(x.row(perm_[k]));
    }
    for (int i = 1; i < N; ++i) {
      for (int j = 0; j < i; ++j) x.row(i) -= lu_(i, j) * x.row(j);
    }
    for (int i = N - 1; i >= 0; --i) {
      for (int j = i + 1; j < N; ++j) x.row(i) -= lu_(i, j) * x.row(j);
      x.row(i) /= lu_(i, i);
    }
    return x;
  }

 private:
  Eigen::Matrix<double, N, N> lu_;
  std::array<int, N> perm_{};
  bool singular_ = false;
};

Mat3 rot_x(double c, double s) noexcept {
  Mat3 m;
  m << 1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c;
  return m;
}
Mat3 drot_x(double c, double s) noexcept {
  Mat3 m;
  m << 0.0, 0.0, 0.0, 0.0, -s, -c, 0.0, c, -s;
  return m;
}
Mat3 rot_y(double c, double s) noexcept {
  Mat3 m;
  m << c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c;
  return m;
}
Mat3 drot_y(double c, double s) noexcept {
  Mat3 m;
  m << -s, 0.0, c, 0.0, 0.0, 0.0, -c, 0.0, -s;
  return m;
}
Mat3 rot_z(double c, double s) noexcept {
  Mat3 m;
  m << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return m;
}
Mat3 drot_z(double c, double s) noexcept {
  Mat3 m;
  m << -s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0;
  return m;
}

struct Trig {
  double c, s;
  explicit Trig(double a) noexcept : c(std::cos(a)), s(std::sin(a)) {}
};

// Arm frame T_arm(θ) = Trans(b)·Rx(brx)·Ry(bry)·Rz(θ + off) and its rotation derivatives.
struct ArmFrame {
  Vec3 b;
  Mat3 r;
  Mat3 dr_brx, dr_bry, dr_theta;  // dr_theta is also ∂/∂off

  ArmFrame(const ParamVector& g, int arm, double theta, bool derivatives) noexcept {
    b = g.segment<3>(arm_index(arm, ArmParam::kBx));
    const Trig tx(g[arm_index(arm, ArmParam::kBrx)]);
    const Trig ty(g[arm_index(arm, ArmParam::kBry)]);
    const Trig tz(theta + g[arm_index(arm, ArmParam::kOff)]);
    const Mat3 rx = rot_x(tx.c, tx.s), ry = rot_y(ty.c, ty.s), rz = rot_z(tz.c, tz.s);
    const Mat3 ryz = ry * rz;
    r = rx * ryz;
    if (derivatives) {
      dr_brx = drot_x(tx.c, tx.s) * ryz;
      dr_bry = rx * drot_y(ty.c, ty.s) * rz;
      dr_theta = rx * ry * drot_z(tz.c, tz.s);
    }
  }
};

enum class PlateDerivatives { kNone, kPose, kAll };

// Plate orientation R_P = Rz(θ1)·Rx(α)·Ry(β)·Rz(γ) and its derivatives.
struct PlateFrame {
  Mat3 r;
  Mat3 dr_alpha, dr_beta, dr_gamma, dr_theta1;

  PlateFrame(const Trig& t1, const Pose& x, PlateDerivatives derivatives) noexcept {
    const Trig ta(x[kAlpha]), tb(x[kBeta]), tg(x[kGamma]);
    const Mat3 z1 = rot_z(t1.c, t1.s), ra = rot_x(ta.c, ta.s), rb = rot_y(tb.c, tb.s),
               rg = rot_z(tg.c, tg.s);
    const Mat3 rbg = rb * rg;
    const Mat3 z1a = z1 * ra;
    r = z1a * rbg;
    if (derivatives != PlateDerivatives::kNone) {
      dr_alpha = z1 * drot_x(ta.c, ta.s) * rbg;
      dr_beta = z1a * drot_y(tb.c, tb.s) * rg;
      dr_gamma = z1a * rb * drot_z(tg.c, tg.s);
    }
    if (derivatives == PlateDerivatives::kAll) dr_theta1 = drot_z(t1.c, t1.s) * ra * rbg;
  }
};

Vec3 u_of(const ParamVector& g, int link) noexcept {
  return g.segment<3>(link_index(link, LinkParam::kUx));
}
Vec3 w_of(const ParamVector& g, int link) noexcept {
  return g.segment<3>(link_index(link, LinkParam::kWx));
}
Vec3 t_of(const ParamVector& g) noexcept { return g.segment<3>(kTcpBlock); }
double length_of(const ParamVector& g, int link) noexcept {
  return g[link_index(link, LinkParam::kL)];
}

struct Arms {
  ArmFrame frame[3];
  Arms(const ParamVector& g, const Vec3& theta, bool derivatives) noexcept
      : frame{ArmFrame(g, 1, theta[0], derivatives), ArmFrame(g, 2, theta[1], derivatives),
              ArmFrame(g, 3, theta[2], derivatives)} {}
  const ArmFrame& of_link(int link) const noexcept { return frame[arm_of_link(link) - 1]; }
  // A_j: arm-side joint centre, world.
  Vec3 point(const ParamVector& g, int link) const noexcept {
    const ArmFrame& a = of_link(link);
    return a.b + a.r * u_of(g, link);
  }
};

// f and (optionally) J1 given the arm-side points A_j (constant during a Newton solve).
void chains(const ParamVector& g, const std::array<Vec3, 6>& arm_points, const PlateFrame& plate,
            const Pose& x, Vec6& f, Mat6* j1) noexcept {
  for (int link = 1; link <= kNumLinks; ++link) {
    const int row = link - 1;
    const Vec3 w = w_of(g, link);
    const Vec3 d = arm_points[static_cast<std::size_t>(row)] - x.head<3>() - plate.r * w;
    const double len = length_of(g, link);
    f[row] = d.squaredNorm() - len * len;
    if (j1) {
      // ∂f/∂p = −2 dᵀ; ∂f/∂angle = −2 d·(∂R_P/∂angle · w)
      j1->block<1, 3>(row, 0) = -2.0 * d.transpose();
      (*j1)(row, kAlpha) = -2.0 * d.dot(plate.dr_alpha * w);
      (*j1)(row, kBeta) = -2.0 * d.dot(plate.dr_beta * w);
      (*j1)(row, kGamma) = -2.0 * d.dot(plate.dr_gamma * w);
    }
  }
}

std::array<Vec3, 6> arm_points_of(const ParamVector& g, const Arms& arms) noexcept {
  std::array<Vec3, 6> a;
  for (int link = 1; link <= kNumLinks; ++link) a[static_cast<std::size_t>(link - 1)] = arms.point(g, link);
  return a;
}

}  // namespace

Vec6 residuals(const ParamVector& g, const Vec3& theta_rad, const Pose& x) noexcept {
  const Arms arms(g, theta_rad, false);
  const PlateFrame plate(Trig{theta_rad[0]}, x, PlateDerivatives::kNone);
  Vec6 f;
  chains(g, arm_points_of(g, arms), plate, x, f, nullptr);
  return f;
}

Mat6 jacobian_pose(const ParamVector& g, const Vec3& theta_rad, const Pose& x) noexcept {
  const Arms arms(g, theta_rad, false);
  const PlateFrame plate(Trig{theta_rad[0]}, x, PlateDerivatives::kPose);
  Vec6 f;
  Mat6 j1;
  chains(g, arm_points_of(g, arms), plate, x, f, &j1);
  return j1;
}

namespace {

// J2 rows: the nonzero entries of ∂f_j/∂g (arm block of link j's arm, link j's block).
void fill_j2(const ParamVector& g, const Arms& arms, const PlateFrame& plate, const Pose& x,
             Mat6xP& j2) noexcept {
  j2.setZero();
  for (int link = 1; link <= kNumLinks; ++link) {
    const int row = link - 1;
    const int arm = arm_of_link(link);
    const ArmFrame& a = arms.frame[arm - 1];
    const Vec3 u = u_of(g, link);
    const Vec3 d = a.b + a.r * u - x.head<3>() - plate.r * w_of(g, link);
    const Eigen::Matrix<double, 1, 3> two_d = 2.0 * d.transpose();
    j2.block<1, 3>(row, arm_index(arm, ArmParam::kBx)) = two_d;
    j2(row, arm_index(arm, ArmParam::kBrx)) = two_d * (a.dr_brx * u);
    j2(row, arm_index(arm, ArmParam::kBry)) = two_d * (a.dr_bry * u);
    j2(row, arm_index(arm, ArmParam::kOff)) = two_d * (a.dr_theta * u);
    j2.block<1, 3>(row, link_index(link, LinkParam::kUx)) = two_d * a.r;
    j2.block<1, 3>(row, link_index(link, LinkParam::kWx)) = -two_d * plate.r;
    j2(row, link_index(link, LinkParam::kL)) = -2.0 * length_of(g, link);
  }
}

}  // namespace

Mat6xP jacobian_params(const ParamVector& g, const Vec3& theta_rad, const Pose& x) noexcept {
  const Arms arms(g, theta_rad, true);
  const PlateFrame plate(Trig{theta_rad[0]}, x, PlateDerivatives::kNone);
  Mat6xP j2;
  fill_j2(g, arms, plate, x, j2);
  return j2;
}

Eigen::Matrix<double, 6, 3> jacobian_joints(const ParamVector& g, const Vec3& theta_rad,
                                            const Pose& x) noexcept {
  const Arms arms(g, theta_rad, true);
  const PlateFrame plate(Trig{theta_rad[0]}, x, PlateDerivatives::kAll);
  Eigen::Matrix<double, 6, 3> jt = Eigen::Matrix<double, 6, 3>::Zero();
  for (int link = 1; link <= kNumLinks; ++link) {
    const int row = link - 1;
    const int arm = arm_of_link(link);
    const Vec3 w = w_of(g, link);
    const Vec3 d = arms.point(g, link) - x.head<3>() - plate.r * w;
    jt(row, arm - 1) += 2.0 * d.dot(arms.frame[arm - 1].dr_theta * u_of(g, link));
    // θ1 also turns the plate (R_P = Rz(θ1)·...).
    jt(row, 0) -= 2.0 * d.dot(plate.dr_theta1 * w);
  }
  return jt;
}

double residual_norm_m(const ParamVector& g, const Vec6& f) noexcept {
  double worst = 0.0;
  for (int link = 1; link <= kNumLinks; ++link) {
    const double r = std::abs(f[link - 1]) / (2.0 * length_of(g, link));
    if (!(r <= worst)) worst = r;  // also propagates NaN
  }
  return worst;
}

Mat3 plate_rotation(double theta1_rad, const Pose& x) noexcept {
  return PlateFrame(Trig{theta1_rad}, x, PlateDerivatives::kNone).r;
}

Vec3 tcp_of_pose(const ParamVector& g, double theta1_rad, const Pose& x) noexcept {
  return x.head<3>() + plate_rotation(theta1_rad, x) * t_of(g);
}

namespace {

Mat3x6 tcp_pose_jacobian(const PlateFrame& plate, const Vec3& t) noexcept {
  Mat3x6 m;
  m.leftCols<3>().setIdentity();
  m.col(kAlpha) = plate.dr_alpha * t;
  m.col(kBeta) = plate.dr_beta * t;
  m.col(kGamma) = plate.dr_gamma * t;
  return m;
}

}  // namespace

Mat3x6 tcp_jacobian_pose(const ParamVector& g, double theta1_rad, const Pose& x) noexcept {
  return tcp_pose_jacobian(PlateFrame(Trig{theta1_rad}, x, PlateDerivatives::kPose), t_of(g));
}

Status sensitivity(const ParamVector& g, const Vec3& theta_rad, const Pose& x,
                   Mat6xP& pose_jacobian, Mat3xP& tcp_jacobian) noexcept {
  if (!g.allFinite() || !theta_rad.allFinite() || !x.allFinite()) return Status::kInvalidInput;
  const Arms arms(g, theta_rad, true);
  const PlateFrame plate(Trig{theta_rad[0]}, x, PlateDerivatives::kPose);
  Vec6 f;
  Mat6 j1;
  chains(g, arm_points_of(g, arms), plate, x, f, &j1);
  const SmallLu<6> lu(j1);
  if (lu.singular()) return Status::kSingular;
  const Mat6 j1_inv = lu.solve<6>(Mat6::Identity());
  Mat6xP j2;
  fill_j2(g, arms, plate, x, j2);
  // J = −J1⁻¹·J2 using the sparsity of J2: a link's 7 columns have one nonzero row, an arm's 6
  // columns one row per link of that arm, the TCP's 3 columns none.
  pose_jacobian.setZero();
  for (int link = 1; link <= kNumLinks; ++link) {
    const int row = link - 1;
    const Vec6 minus_col = -j1_inv.col(row);
    for (int c = link_index(link, LinkParam::kUx); c <= link_index(link, LinkParam::kL); ++c) {
      pose_jacobian.col(c) = minus_col * j2(row, c);
    }
    const int arm0 = arm_index(arm_of_link(link), ArmParam::kBx);
    for (int c = arm0; c < arm0 + 6; ++c) pose_jacobian.col(c) += minus_col * j2(row, c);
  }
  // J_tcp,g = [I | ∂R_P/∂(α,β,γ)·t]·J + ∂TCP/∂g (R_P on the tcp.* columns).
  const Vec3 t = t_of(g);
  const Vec3 ta = plate.dr_alpha * t, tb = plate.dr_beta * t, tg = plate.dr_gamma * t;
  tcp_jacobian = pose_jacobian.topRows<3>();
  tcp_jacobian.noalias() += ta * pose_jacobian.row(kAlpha);
  tcp_jacobian.noalias() += tb * pose_jacobian.row(kBeta);
  tcp_jacobian.noalias() += tg * pose_jacobian.row(kGamma);
  tcp_jacobian.middleCols<3>(kTcpBlock) += plate.r;
  return Status::kOk;
}

namespace {

// J_theta and the pose's own joint sensitivity dX/dtheta = −J1⁻¹·∂f/∂theta.
Status joint_jacobians(const ParamVector& g, const Vec3& theta_rad, const Pose& x, Mat3& j_theta,
                       Eigen::Matrix<double, 6, 3>& dx_dtheta) noexcept {
  if (!g.allFinite() || !theta_rad.allFinite() || !x.allFinite()) return Status::kInvalidInput;
  const SmallLu<6> lu(jacobian_pose(g, theta_rad, x));
  if (lu.singular()) return Status::kSingular;
  dx_dtheta = -lu.solve<3>(jacobian_joints(g, theta_rad, x));
  const PlateFrame plate(Trig{theta_rad[0]}, x, PlateDerivatives::kAll);
  j_theta.noalias() = tcp_pose_jacobian(plate, t_of(g)) * dx_dtheta;
  // Explicit θ1 dependence of TCP = p + R_P·t.
  j_theta.col(0) += plate.dr_theta1 * t_of(g);
  return Status::kOk;
}

}  // namespace

Status joint_jacobian(const ParamVector& g, const Vec3& theta_rad, const Pose& x,
                      Mat3& j_theta) noexcept {
  Eigen::Matrix<double, 6, 3> dx_dtheta;
  return joint_jacobians(g, theta_rad, x, j_theta, dx_dtheta);
}

FullFkResult full_fk(const ParamVector& g, const Vec3& theta_rad, const Pose& start,
                     const NewtonOptions& options) noexcept {
  FullFkResult result;
  if (!g.allFinite() || !theta_rad.allFinite() || !start.allFinite()) return result;
  // The arm-side points do not move while the pose is solved.
  const std::array<Vec3, 6> arm_points = arm_points_of(g, Arms(g, theta_rad, false));
  const Trig t1(theta_rad[0]);
  Pose x = start;
  Vec6 f;
  Mat6 j1;
  for (int iteration = 0;; ++iteration) {
    const PlateFrame plate(t1, x, PlateDerivatives::kPose);
    chains(g, arm_points, plate, x, f, &j1);
    const double r = residual_norm_m(g, f);
    result.pose = x;
    result.iterations = iteration;
    result.residual_m = r;
    if (!std::isfinite(r)) {
      result.status = Status::kNoConvergence;
      break;
    }
    if (r <= options.tolerance_m) {
      result.status = Status::kOk;
      result.tcp_m = x.head<3>() + plate.r * t_of(g);
      return result;
    }
    if (iteration >= options.max_iterations) {
      result.status = Status::kNoConvergence;
      break;
    }
    const SmallLu<6> lu(j1);
    if (lu.singular()) {
      result.status = Status::kSingular;
      break;
    }
    x.noalias() -= lu.solve<1>(f);
  }
  result.tcp_m = tcp_of_pose(g, theta_rad[0], result.pose);
  return result;
}

FullFkResult full_fk(const Geometry& geometry, const Vec3& theta_rad,
                     const NewtonOptions& options) noexcept {
  FullFkResult result;
  Pose start;
  result.status = nominal_pose(geometry, theta_rad, start);
  if (result.status != Status::kOk) return result;
  return full_fk(geometry.actual(), theta_rad, start, options);
}

FullIkResult full_ik(const ParamVector& g, const Vec3& tcp_m, const Vec3& theta_start_rad,
                     const Pose& pose_start, const InverseOptions& options) noexcept {
  FullIkResult result;
  if (!tcp_m.allFinite() || !theta_start_rad.allFinite() || !pose_start.allFinite()) return result;
  Vec3 theta = theta_start_rad;
  Pose pose = pose_start;
  for (int iteration = 0;; ++iteration) {
    const FullFkResult fk = full_fk(g, theta, pose, options.fk);
    result.theta_rad = theta;
    result.iterations = iteration;
    if (fk.status != Status::kOk) {
      result.status = fk.status;
      break;
    }
    pose = fk.pose;
    result.pose = fk.pose;
    result.tcp_m = fk.tcp_m;
    const Vec3 e = fk.tcp_m - tcp_m;
    result.error_m = e.norm();
    if (result.error_m <= options.tolerance_m) {
      result.status = Status::kOk;
      break;
    }
    if (iteration >= options.max_iterations) {
      result.status = Status::kNoConvergence;
      break;
    }
    Mat3 j_theta;
    Eigen::Matrix<double, 6, 3> dx_dtheta;
    const Status js = joint_jacobians(g, theta, pose, j_theta, dx_dtheta);
    if (js != Status::kOk) {
      result.status = js;
      break;
    }
    const SmallLu<3> lu(j_theta);
    if (lu.singular()) {
      result.status = Status::kSingular;
      break;
    }
    const Vec3 step = lu.solve<1>(e);
    theta -= step;
    // First-order prediction of the new pose: the inner Newton then needs fewer steps.
    pose.noalias() -= dx_dtheta * step;
  }
  return result;
}

FullIkResult full_ik(const Geometry& geometry, const Vec3& tcp_m,
                     const InverseOptions& options) noexcept {
  FullIkResult result;
  const IkResult ik = nominal_ik(geometry, tcp_m);
  if (ik.status != Status::kOk && ik.status != Status::kOutsideJointLimits) {
    result.status = ik.status;
    return result;
  }
  Pose start = Pose::Zero();
  if (options.start == IkStart::kTcpOffsetPose) {
    const Vec3 t(geometry.nominal(tcp_index(0)), geometry.nominal(tcp_index(1)),
                 geometry.nominal(tcp_index(2)));
    start.head<3>() = tcp_m - plate_rotation(ik.theta_rad(0), start) * t;
  } else {
    result.status = nominal_pose(geometry, ik.theta_rad, start);
    if (result.status != Status::kOk) return result;
  }
  result = full_ik(geometry.actual(), tcp_m, ik.theta_rad, start, options);
  if (result.status == Status::kOk) {
    result.theta_rad = Vec3(wrap_angle(result.theta_rad[0]), wrap_angle(result.theta_rad[1]),
                            wrap_angle(result.theta_rad[2]));
    if (!geometry.within_limits(result.theta_rad)) result.status = Status::kOutsideJointLimits;
  }
  return result;
}

Approximation jacobian_approximation(const Geometry& geometry, const Vec3& theta_rad) noexcept {
  Approximation result;
  Pose x0;
  result.status = nominal_pose(geometry, theta_rad, x0);
  if (result.status != Status::kOk) return result;
  Mat6xP j;
  Mat3xP j_tcp;
  result.status = sensitivity(geometry.nominal, theta_rad, x0, j, j_tcp);
  if (result.status != Status::kOk) return result;
  result.pose.noalias() = x0 + j * geometry.errors;
  result.tcp_m = tcp_of_pose(geometry.actual(), theta_rad[0], result.pose);
  result.tcp_linear_m.noalias() =
      tcp_of_pose(geometry.nominal, theta_rad[0], x0) + j_tcp * geometry.errors;
  return result;
}

}  // namespace tau::kin
