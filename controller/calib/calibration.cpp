#include "tau/calib/calibration.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <sstream>
#include <stdexcept>

#include "tau/comp/compensation.hpp"
#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/kin/params.hpp"

namespace tau::calib {

namespace {

// Latin hypercube over the workspace box: every radius, azimuth and height stratum used once.
std::vector<kin::Vec3> latin_hypercube(const kin::Workspace& w, int count, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<int> pr(static_cast<std::size_t>(count));
  std::vector<int> pp(pr.size());
  std::vector<int> pz(pr.size());
  std::iota(pr.begin(), pr.end(), 0);
  std::iota(pp.begin(), pp.end(), 0);
  std::iota(pz.begin(), pz.end(), 0);
  std::shuffle(pp.begin(), pp.end(), rng);
  std::shuffle(pz.begin(), pz.end(), rng);
  std::vector<kin::Vec3> out;
  out.reserve(pr.size());
  const double n = count;
  for (std::size_t i = 0; i < pr.size(); ++i) {
    const double fr = (pr[i] + u(rng)) / n;
    const double fp = (pp[i] + u(rng)) / n;
    const double fz = (pz[i] + u(rng)) / n;
    out.push_back(kin::Workspace::to_cartesian(
        w.radius_min_m + fr * (w.radius_max_m - w.radius_min_m),
        w.azimuth_min_rad + fp * (w.azimuth_max_rad - w.azimuth_min_rad),
        w.z_min_m + fz * (w.z_max_m - w.z_min_m)));
  }
  return out;
}

}  // namespace

std::vector<kin::Vec3> random_workspace_points(const kin::Geometry& geometry, int count,
                                               std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const kin::Workspace& w = geometry.workspace;
  std::vector<kin::Vec3> out;
  out.reserve(static_cast<std::size_t>(std::max(count, 0)));
  for (int i = 0; i < count; ++i) {
    const double r = w.radius_min_m + u(rng) * (w.radius_max_m - w.radius_min_m);
    const double p = w.azimuth_min_rad + u(rng) * (w.azimuth_max_rad - w.azimuth_min_rad);
    const double z = w.z_min_m + u(rng) * (w.z_max_m - w.z_min_m);
    out.push_back(kin::Workspace::to_cartesian(r, p, z));
  }
  return out;
}

std::vector<kin::Vec3> spread_poses(const kin::Geometry& geometry, int count, std::uint64_t seed) {
  if (count <= 0) throw std::invalid_argument("the number of poses must be positive");
  std::mt19937_64 rng(seed);
  std::vector<kin::Vec3> out;
  out.reserve(static_cast<std::size_t>(count));
  for (int round = 0; round < 10 && static_cast<int>(out.size()) < count; ++round) {
    for (const kin::Vec3& x : latin_hypercube(geometry.workspace, count, rng)) {
      const kin::IkResult ik = kin::nominal_ik(geometry, x);
      if (ik.status == kin::Status::kOk) out.push_back(ik.theta_rad);
      if (static_cast<int>(out.size()) == count) break;
    }
  }
  if (static_cast<int>(out.size()) < count) {
    throw std::runtime_error("cannot find " + std::to_string(count) +
                             " reachable poses in the workspace of " + geometry.name);
  }
  return out;
}

Eigen::MatrixXd identification_jacobian(const kin::Geometry& geometry,
                                        const std::vector<kin::Vec3>& theta_rad, MeasureKind kind) {
  const int rows = kind == MeasureKind::kPosition ? 3 : 6;
  Eigen::MatrixXd J(static_cast<Eigen::Index>(theta_rad.size()) * rows, kin::kNumParams);
  const kin::ParamVector g = geometry.actual();
  for (std::size_t k = 0; k < theta_rad.size(); ++k) {
    const kin::FullFkResult fk = kin::full_fk(geometry, theta_rad[k]);
    if (fk.status != kin::Status::kOk) {
      throw std::runtime_error("forward kinematics failed at pose " + std::to_string(k + 1) + ": " +
                               kin::to_string(fk.status));
    }
    kin::Mat6xP pose_j;
    kin::Mat3xP tcp_j;
    if (kin::sensitivity(g, theta_rad[k], fk.pose, pose_j, tcp_j) != kin::Status::kOk) {
      throw std::runtime_error("singular configuration at pose " + std::to_string(k + 1));
    }
    const auto r0 = static_cast<Eigen::Index>(k) * rows;
    J.block(r0, 0, 3, kin::kNumParams) = tcp_j;
    if (kind == MeasureKind::kPose) J.block(r0 + 3, 0, 3, kin::kNumParams) = pose_j.bottomRows<3>();
  }
  return J;
}

Identifiability analyze(const kin::Geometry& geometry, int count, std::uint64_t seed,
                        MeasureKind kind, const IdentifiabilityOptions& options) {
  return analyze_identifiability(
      identification_jacobian(geometry, spread_poses(geometry, count, seed), kind), options);
}

void randomize_errors(kin::Geometry& geometry, double sigma_m, double sigma_rad,
                      std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < kin::kNumParams; ++i) {
    geometry.errors(i) = n(rng) * (kin::param_is_angle(i) ? sigma_rad : sigma_m);
  }
}

std::vector<Measurement> simulate_measurements(const kin::Geometry& geometry, int count,
                                               double noise_m, std::uint64_t seed) {
  if (!(noise_m >= 0.0) || !std::isfinite(noise_m)) {
    throw std::invalid_argument("noise must be a non-negative number of metres");
  }
  return simulate_measurements_at(geometry, spread_poses(geometry, count, seed), noise_m, seed);
}

std::vector<Measurement> simulate_measurements_at(const kin::Geometry& geometry,
                                                  const std::vector<kin::Vec3>& thetas,
                                                  double noise_m, std::uint64_t seed,
                                                  const RigidTransform* tracker) {
  if (!(noise_m >= 0.0) || !std::isfinite(noise_m)) {
    throw std::invalid_argument("noise must be a non-negative number of metres");
  }
  const RigidTransform to_tracker = tracker ? tracker->inverse() : RigidTransform{};
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Measurement> out;
  out.reserve(thetas.size());
  for (std::size_t k = 0; k < thetas.size(); ++k) {
    const kin::FullFkResult fk = kin::full_fk(geometry, thetas[k]);
    if (fk.status != kin::Status::kOk) {
      throw std::runtime_error("forward kinematics of the real robot failed at pose " +
                               std::to_string(k + 1) + ": " + kin::to_string(fk.status));
    }
    Measurement m;
    m.theta_rad = thetas[k];
    m.tcp_m = to_tracker.apply(fk.tcp_m);
    for (int i = 0; i < 3; ++i) m.tcp_m(i) += noise_m * n(rng);
    out.push_back(m);
  }
  return out;
}

namespace {

constexpr int kFrameDof = 6;

// ∂y/∂δ (3×6) of y = (t0·from_pose6(δ))⁻¹·x at δ (central differences of a closed form).
Eigen::Matrix<double, 3, 6> frame_rows(const RigidTransform& t0, const FramePose6& delta,
                                       const kin::Vec3& x_base) {
  Eigen::Matrix<double, 3, 6> out;
  constexpr double kStep = 1e-6;
  for (int i = 0; i < kFrameDof; ++i) {
    FramePose6 a = delta;
    FramePose6 b = delta;
    a(i) += kStep;
    b(i) -= kStep;
    out.col(i) = ((t0 * from_pose6(a)).inverse().apply(x_base) -
                  (t0 * from_pose6(b)).inverse().apply(x_base)) /
                 (2.0 * kStep);
  }
  return out;
}

Eigen::MatrixXd tracker_jacobian(const kin::Geometry& design,
                                 const std::vector<kin::Vec3>& thetas) {
  const Eigen::MatrixXd J = identification_jacobian(design, thetas);
  Eigen::MatrixXd A(J.rows(), kin::kNumParams + kFrameDof);
  A.leftCols(kin::kNumParams) = J;
  for (std::size_t k = 0; k < thetas.size(); ++k) {
    const kin::FullFkResult fk = kin::full_fk(design, thetas[k]);
    A.block(3 * static_cast<Eigen::Index>(k), kin::kNumParams, 3, kFrameDof) =
        frame_rows(RigidTransform{}, FramePose6::Zero(), fk.tcp_m);
  }
  return A;
}

std::vector<int> frame_columns() {
  std::vector<int> keep;
  keep.reserve(kFrameDof);
  for (int i = 0; i < kFrameDof; ++i) keep.push_back(kin::kNumParams + i);
  return keep;
}

}  // namespace

const char* frame_column_name(int i) noexcept {
  static constexpr const char* kNames[kFrameDof] = {"tracker.x",  "tracker.y",  "tracker.z",
                                                    "tracker.rx", "tracker.ry", "tracker.rz"};
  return i >= 0 && i < kFrameDof ? kNames[i] : "?";
}

Identifiability analyze_tracker_frame(const kin::Geometry& geometry, int count,
                                      std::uint64_t seed) {
  kin::Geometry design = geometry;
  design.errors.setZero();
  const std::vector<kin::Vec3> thetas = spread_poses(design, count, seed);
  const Eigen::MatrixXd A = tracker_jacobian(design, thetas);
  const Identifiability base = analyze_identifiability(A.leftCols(kin::kNumParams));
  // The frame on top of the base frame's identifiable set: exactly the directions it absorbs go.
  std::vector<int> cols = base.identifiable;
  for (int c : frame_columns()) cols.push_back(c);
  Eigen::MatrixXd B(A.rows(), static_cast<Eigen::Index>(cols.size()));
  for (std::size_t i = 0; i < cols.size(); ++i) {
    B.col(static_cast<Eigen::Index>(i)) = A.col(cols[i]);
  }
  IdentifiabilityOptions opt;
  for (int i = 0; i < kFrameDof; ++i) {
    opt.keep.push_back(static_cast<int>(base.identifiable.size()) + i);
  }
  const Identifiability framed = analyze_identifiability(B, opt);
  Identifiability out;
  {
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A);
    out.singular_values = svd.singularValues();
    const double zero = IdentifiabilityOptions{}.rank_tolerance * out.singular_values(0);
    out.rank = static_cast<int>((out.singular_values.array() > zero).count());
  }
  out.redundant = base.redundant;
  for (int c : framed.redundant) out.redundant.push_back(cols[static_cast<std::size_t>(c)]);
  for (int c : framed.identifiable) out.identifiable.push_back(cols[static_cast<std::size_t>(c)]);
  out.identifiable_singular_values = framed.identifiable_singular_values;
  out.condition = framed.condition;
  return out;
}

std::vector<int> identifiable_parameters(const kin::Geometry& geometry, MeasurementFrame frame,
                                         std::vector<int>* absorbed) {
  kin::Geometry design = geometry;
  design.errors.setZero();
  if (absorbed) absorbed->clear();
  if (frame == MeasurementFrame::kBase) return analyze(design).identifiable;
  const Identifiability a = analyze_tracker_frame(design);
  std::vector<int> out;
  for (int c : a.identifiable) {
    if (c < kin::kNumParams) out.push_back(c);
  }
  if (absorbed) {
    // The last 6 removed: those the frame took on top of the base frame's 24.
    absorbed->assign(a.redundant.end() - kFrameDof, a.redundant.end());
  }
  return out;
}

namespace {

// 3K > 1.5·unknowns: enough redundancy to judge the fit.
void check_pose_count(int k_count, int n_x) {
  const int k_min = (3 * n_x + 1) / 2 / 3 + 1;
  if (k_count < k_min) {
    throw std::runtime_error(std::to_string(k_count) + " poses are too few to identify " +
                             std::to_string(n_x) + " parameters; measure at least " +
                             std::to_string(k_min) + " (50 or more recommended)");
  }
}

// The measured poses at the design: the full FK's start poses and TCPs at the measured joints.
struct DesignPoses {
  std::vector<kin::Pose> start;
  std::vector<kin::Vec3> thetas;
  std::vector<kin::Vec3> design_tcp;
  std::vector<kin::Vec3> measured;
};

// Throws MeasurementError when measurement k has the joint angles of an earlier one.
void check_distinct(const std::vector<Measurement>& measurements, std::size_t k) {
  for (std::size_t i = 0; i < k; ++i) {
    if ((measurements[i].theta_rad - measurements[k].theta_rad).cwiseAbs().maxCoeff() < 1e-9) {
      const std::string first = measurements[i].line > 0
                                    ? "line " + std::to_string(measurements[i].line)
                                    : "measurement " + std::to_string(i + 1);
      throw MeasurementError(measurements[k], k,
                             "duplicate pose: the same joint angles as " + first);
    }
  }
}

DesignPoses design_poses(const kin::Geometry& model, const std::vector<Measurement>& measurements) {
  DesignPoses out;
  out.start.resize(measurements.size());
  out.thetas.resize(measurements.size());
  out.design_tcp.resize(measurements.size());
  out.measured.resize(measurements.size());
  for (std::size_t k = 0; k < measurements.size(); ++k) {
    check_distinct(measurements, k);
    const kin::FullFkResult fk = kin::full_fk(model, measurements[k].theta_rad);
    if (fk.status != kin::Status::kOk) {
      throw MeasurementError(measurements[k], k,
                             std::string("the design cannot reach these joint angles (") +
                                 kin::to_string(fk.status) + ")");
    }
    out.start[k] = fk.pose;
    out.thetas[k] = measurements[k].theta_rad;
    out.design_tcp[k] = fk.tcp_m;
    out.measured[k] = measurements[k].tcp_m;
  }
  return out;
}

// The tracker's start: rigid registration of the measured TCPs onto the design's.
RigidTransform tracker_start(const DesignPoses& poses) {
  RigidTransform t0 = fit_rigid_transform(poses.measured, poses.design_tcp);
  if (!(t0.p.norm() <= kMaxTrackerDistanceM)) {
    std::ostringstream s;
    s.precision(3);
    s << "the measurements put the tracker " << t0.p.norm() << " m from the robot's base (limit "
      << kMaxTrackerDistanceM
      << " m, a laser tracker's range): too far to converge; check the units (metres)";
    throw std::runtime_error(s.str());
  }
  return t0;
}

// RMS distance of the measured TCPs (through t0) from the design's; throws MeasurementError
// for the worst one when it is too far for a measurement of this robot.
double registration_rms(const RigidTransform& t0, const DesignPoses& poses,
                        const std::vector<Measurement>& measurements, bool tracker) {
  double ss = 0.0;
  std::size_t worst = 0;
  double worst_d = -1.0;
  for (std::size_t k = 0; k < poses.measured.size(); ++k) {
    const double d = (t0.apply(poses.measured[k]) - poses.design_tcp[k]).norm();
    ss += d * d;
    if (d > worst_d) {
      worst_d = d;
      worst = k;
    }
  }
  if (worst_d > kMaxMeasurementMisfitM) {
    std::ostringstream s;
    s.precision(3);
    s << "the measured TCP is " << worst_d * 1e3 << " mm from the design's at these joints"
      << (tracker ? " after the tracker's registration" : "") << " (limit "
      << kMaxMeasurementMisfitM * 1e3 << " mm): wrong units, joints or frame"
      << (tracker ? "" : " (measurements in the tracker's frame need --frame tracker)");
    throw MeasurementError(measurements[worst], worst, s.str());
  }
  return std::sqrt(ss / static_cast<double>(poses.measured.size()));
}

// Condition of the identification Jacobian at the start (design, t0) over the unknowns: the
// parameters' columns turned into the tracker's frame, then the frame's 6 (tracker only).
// Throws when the poses are too badly spread for the limit.
double start_condition(const kin::Geometry& model, const DesignPoses& poses,
                       const std::vector<int>& params, const RigidTransform& t0, bool tracker,
                       double max_condition) {
  const int m = static_cast<int>(params.size());
  const int n_x = m + (tracker ? kFrameDof : 0);
  const int k_count = static_cast<int>(poses.thetas.size());
  const Eigen::MatrixXd Jt = identification_jacobian(model, poses.thetas);
  Eigen::MatrixXd J0(Jt.rows(), n_x);
  for (int i = 0; i < m; ++i) {
    const Eigen::MatrixXd turned =
        t0.R.transpose() * Jt.col(params[static_cast<std::size_t>(i)]).reshaped(3, k_count);
    J0.col(i) = turned.reshaped();
  }
  for (Eigen::Index k = 0; k < k_count && tracker; ++k) {
    J0.block(3 * k, m, 3, kFrameDof) =
        frame_rows(t0, FramePose6::Zero(), poses.design_tcp[static_cast<std::size_t>(k)]);
  }
  std::vector<int> all(static_cast<std::size_t>(n_x));
  std::iota(all.begin(), all.end(), 0);
  const double cond = condition_number(J0, all);
  if (!(cond <= max_condition)) {
    std::ostringstream s;
    s.precision(3);
    s << "the " << k_count << " poses are badly spread: the identification Jacobian of the " << n_x
      << " parameters has condition " << cond << " (limit " << max_condition
      << "); measure poses spread over the whole workspace (tau-calib poses chooses them)";
    throw std::runtime_error(s.str());
  }
  return cond;
}

// The residual identify minimises over x = (the parameters' errors, with a tracker also the
// frame's δ about t0): the model's TCPs in the measuring frame minus the measured ones (3 per
// pose), then with a prior (w > 0) w·x over the parameters.
class TcpResidual {
 public:
  TcpResidual(const kin::ParamVector& g0, const std::vector<int>& params,
              const std::vector<Measurement>& measurements, const std::vector<kin::Pose>& start,
              const RigidTransform& t0, bool tracker, double w)
      : g0_(g0),
        params_(params),
        measurements_(measurements),
        start_(start),
        t0_(t0),
        tracker_(tracker),
        w_(w),
        m_(static_cast<int>(params.size())),
        n_x_(m_ + (tracker ? kFrameDof : 0)),
        k_count_(static_cast<int>(measurements.size())),
        prior_rows_(w > 0.0 ? m_ : 0) {}

  bool operator()(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    kin::ParamVector g = g0_;
    for (int i = 0; i < m_; ++i) g(params_[static_cast<std::size_t>(i)]) += x(i);
    FramePose6 delta = FramePose6::Zero();
    if (tracker_) delta = x.segment<kFrameDof>(m_);
    const RigidTransform T = t0_ * from_pose6(delta);
    const RigidTransform t_inv = T.inverse();
    r.resize(3 * k_count_ + prior_rows_);
    if (J) J->setZero(3 * k_count_ + prior_rows_, n_x_);
    for (Eigen::Index k = 0; k < k_count_; ++k) {
      const auto ks = static_cast<std::size_t>(k);
      const kin::FullFkResult fk = kin::full_fk(g, measurements_[ks].theta_rad, start_[ks]);
      if (fk.status != kin::Status::kOk) return false;
      r.segment<3>(3 * k) = t_inv.apply(fk.tcp_m) - measurements_[ks].tcp_m;
      if (J) {
        kin::Mat6xP pose_j;
        kin::Mat3xP tcp_j;
        if (kin::sensitivity(g, measurements_[ks].theta_rad, fk.pose, pose_j, tcp_j) !=
            kin::Status::kOk) {
          return false;
        }
        for (int i = 0; i < m_; ++i) {
          J->block<3, 1>(3 * k, i) = t_inv.R * tcp_j.col(params_[static_cast<std::size_t>(i)]);
        }
        if (tracker_) J->block(3 * k, m_, 3, kFrameDof) = frame_rows(t0_, delta, fk.tcp_m);
      }
    }
    if (prior_rows_ > 0) {
      r.tail(prior_rows_) = w_ * x.head(m_);
      if (J) J->bottomRows(prior_rows_).leftCols(m_).diagonal().setConstant(w_);
    }
    return true;
  }

  [[nodiscard]] int parameters() const { return m_; }
  [[nodiscard]] int unknowns() const { return n_x_; }
  [[nodiscard]] int poses() const { return k_count_; }
  [[nodiscard]] double prior_weight() const { return w_; }
  [[nodiscard]] bool tracker() const { return tracker_; }

 private:
  kin::ParamVector g0_;
  const std::vector<int>& params_;
  const std::vector<Measurement>& measurements_;
  const std::vector<kin::Pose>& start_;
  RigidTransform t0_;
  bool tracker_;
  double w_;
  int m_;
  int n_x_;
  int k_count_;
  int prior_rows_;
};

// The residuals before (x = 0) and after (the estimate x), the residual degrees of freedom and
// the posterior standard deviations, into `out`.
void add_fit_statistics(const TcpResidual& f, const Eigen::VectorXd& x, Identification& out) {
  const int m = f.parameters();
  const int k_count = f.poses();
  const double w = f.prior_weight();
  Eigen::VectorXd r0;
  Eigen::VectorXd r1;
  Eigen::MatrixXd J1;
  (void)f(Eigen::VectorXd::Zero(f.unknowns()), r0, nullptr);
  if (!f(x, r1, &J1)) {
    throw std::runtime_error("identification: model evaluation failed at the estimate");
  }
  const Eigen::MatrixXd Jm = J1.topRows(3 * k_count);
  for (Eigen::Index k = 0; k < k_count; ++k) {
    out.max_before_m = std::max(out.max_before_m, r0.segment<3>(3 * k).norm());
    out.max_after_m = std::max(out.max_after_m, r1.segment<3>(3 * k).norm());
  }
  const double ss0 = r0.head(3 * k_count).squaredNorm();
  const double ss1 = r1.head(3 * k_count).squaredNorm();
  out.rms_before_m = std::sqrt(ss0 / (3.0 * k_count));
  out.rms_after_m = std::sqrt(ss1 / (3.0 * k_count));
  // Posterior covariance σ²·(JᵀJ + w²I)⁻¹ (no prior on the tracker's pose), σ² from the
  // residuals over the effective degrees of freedom 3K − trace(J (JᵀJ + w²I)⁻¹ Jᵀ).
  Eigen::MatrixXd N = Jm.transpose() * Jm;
  N.diagonal().head(m).array() += w * w;
  const Eigen::MatrixXd Ninv = N.inverse();
  const double hat_trace = (Jm * Ninv * Jm.transpose()).trace();
  out.dof = 3.0 * k_count - hat_trace;
  const double sigma2 = ss1 / std::max(out.dof, 1.0);
  const Eigen::VectorXd sd = (sigma2 * Ninv).diagonal().cwiseMax(0.0).cwiseSqrt();
  out.stddev = sd.head(m);
  if (f.tracker()) out.tracker_stddev = sd.tail(kFrameDof);
}

}  // namespace

Identification identify(const kin::Geometry& design, const std::vector<Measurement>& measurements,
                        const IdentifyOptions& options) {
  kin::Geometry model = design;
  model.errors.setZero();
  const bool tracker = options.frame == MeasurementFrame::kTracker;
  Identification out;
  out.frame = options.frame;
  std::vector<int> params = options.parameters;
  if (params.empty()) params = identifiable_parameters(model, options.frame, &out.absorbed);
  const int m = static_cast<int>(params.size());
  const int n_x = m + (tracker ? kFrameDof : 0);
  check_pose_count(static_cast<int>(measurements.size()), n_x);

  const DesignPoses poses = design_poses(model, measurements);
  const RigidTransform t0 = tracker ? tracker_start(poses) : RigidTransform{};
  out.registration_rms_m = registration_rms(t0, poses, measurements, tracker);
  const double cond = start_condition(model, poses, params, t0, tracker, options.max_condition);

  if (!(options.prior_sigma >= 0.0) || !(options.noise_m > 0.0)) {
    throw std::invalid_argument("identification: prior sigma must be >= 0 and noise > 0");
  }
  const double w = options.prior_sigma > 0.0 ? options.noise_m / options.prior_sigma : 0.0;
  const TcpResidual f(model.nominal, params, measurements, poses.start, t0, tracker, w);
  const LmResult lm = levenberg_marquardt(f, Eigen::VectorXd::Zero(n_x), options.lm);

  out.parameters = params;
  out.estimate = lm.x.head(m);
  out.condition = cond;
  out.iterations = lm.iterations;
  out.converged = lm.converged;
  add_fit_statistics(f, lm.x, out);
  out.tracker = tracker ? t0 * from_pose6(lm.x.tail(kFrameDof)) : RigidTransform{};
  out.calibrated = model;
  for (int i = 0; i < m; ++i) out.calibrated.errors(params[static_cast<std::size_t>(i)]) = lm.x(i);
  return out;
}

std::vector<double> compensated_errors(const kin::Geometry& model, const kin::Geometry& real,
                                       const std::vector<kin::Vec3>& targets) {
  std::vector<double> out;
  out.reserve(targets.size());
  for (const kin::Vec3& x : targets) {
    // The joint limits are not the question here: the model's inverse is commanded as is.
    const kin::FullIkResult inv = kin::full_ik(model, x, {.start = kin::IkStart::kTcpOffsetPose});
    if (inv.status != kin::Status::kOk && inv.status != kin::Status::kOutsideJointLimits) {
      throw std::runtime_error("inverse of the model failed: " +
                               std::string(kin::to_string(inv.status)));
    }
    const kin::FullFkResult fk = kin::full_fk(real, inv.theta_rad);
    if (fk.status != kin::Status::kOk) {
      throw std::runtime_error("forward kinematics of the real robot failed: " +
                               std::string(kin::to_string(fk.status)));
    }
    out.push_back((fk.tcp_m - x).norm());
  }
  return out;
}

}  // namespace tau::calib
