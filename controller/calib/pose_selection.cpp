#include "tau/calib/pose_selection.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <utility>

#include "tau/calib/calibration.hpp"
#include "tau/calib/measurements.hpp"
#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"

namespace tau::calib {

namespace {

constexpr const char* kPosesHeader = "theta1,theta2,theta3";

double wrap(double a) {
  return std::remainder(a, 2.0 * 3.14159265358979323846);
}

bool within_margin(const kin::Geometry& g, const kin::Vec3& t, double m) {
  const kin::JointLimits& l = g.limits;
  for (int i = 0; i < 3; ++i) {
    if (!(t(i) >= l.theta_min_rad + m && t(i) <= l.theta_max_rad - m)) return false;
  }
  for (int i = 1; i < 3; ++i) {
    const double rel = wrap(t(i) - t(0));
    if (!(rel >= l.relative_min_rad + m && rel <= l.relative_max_rad - m)) return false;
  }
  return true;
}

// Rows of the identification Jacobian at one pose over the chosen columns (3 × m).
Eigen::MatrixXd pose_rows(const kin::Geometry& design, const kin::Vec3& theta,
                          const std::vector<int>& cols) {
  const Eigen::MatrixXd full = identification_jacobian(design, {theta});
  Eigen::MatrixXd out(3, static_cast<Eigen::Index>(cols.size()));
  for (std::size_t i = 0; i < cols.size(); ++i) {
    out.col(static_cast<Eigen::Index>(i)) = full.col(cols[i]);
  }
  return out;
}

// Index of the information matrix M = JᵀJ of K poses (eigenvalues λ = σ²).
double index_of(const Eigen::MatrixXd& M, int poses, ObservabilityIndex index) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(M, Eigen::EigenvaluesOnly);
  const Eigen::VectorXd lam = es.eigenvalues().cwiseMax(0.0);  // ascending
  const double smin = std::sqrt(lam(0));
  const double smax = std::sqrt(lam(lam.size() - 1));
  switch (index) {
    case ObservabilityIndex::kO3:
      return smin;
    case ObservabilityIndex::kO4:
      return smax > 0.0 ? smin * smin / smax : 0.0;
    case ObservabilityIndex::kO1:
    case ObservabilityIndex::kPredictionVariance:
      break;
  }
  double log_sum = 0.0;
  for (Eigen::Index i = 0; i < lam.size(); ++i) log_sum += 0.5 * std::log(std::max(lam(i), 1e-300));
  return std::exp(log_sum / static_cast<double>(lam.size())) /
         std::sqrt(static_cast<double>(poses));
}

}  // namespace

ObservabilityIndex parse_observability_index(const std::string& text) {
  if (text == "o1") return ObservabilityIndex::kO1;
  if (text == "o3") return ObservabilityIndex::kO3;
  if (text == "o4") return ObservabilityIndex::kO4;
  if (text == "pv") return ObservabilityIndex::kPredictionVariance;
  throw std::invalid_argument("--index: expected o1, o3, o4 or pv, got '" + text + "'");
}

const char* to_string(ObservabilityIndex index) noexcept {
  switch (index) {
    case ObservabilityIndex::kO1:
      return "o1";
    case ObservabilityIndex::kO3:
      return "o3";
    case ObservabilityIndex::kO4:
      return "o4";
    case ObservabilityIndex::kPredictionVariance:
      return "pv";
  }
  return "?";
}

double Observability::value(ObservabilityIndex index) const noexcept {
  switch (index) {
    case ObservabilityIndex::kO1:
      return o1;
    case ObservabilityIndex::kO3:
      return o3;
    case ObservabilityIndex::kO4:
      return o4;
    case ObservabilityIndex::kPredictionVariance:
      return 0.0;
  }
  return 0.0;
}

Observability observability(const Eigen::MatrixXd& J) {
  if (J.rows() == 0 || J.cols() == 0) throw std::invalid_argument("observability: empty Jacobian");
  const Eigen::MatrixXd M = J.transpose() * J;
  const int poses = static_cast<int>(J.rows() / 3);
  Observability o;
  o.o1 = index_of(M, poses, ObservabilityIndex::kO1);
  o.o3 = index_of(M, poses, ObservabilityIndex::kO3);
  o.o4 = index_of(M, poses, ObservabilityIndex::kO4);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(M, Eigen::EigenvaluesOnly);
  const double lmin = std::max(es.eigenvalues()(0), 0.0);
  const double lmax = es.eigenvalues()(es.eigenvalues().size() - 1);
  o.condition = lmin > 0.0 ? std::sqrt(lmax / lmin) : std::numeric_limits<double>::infinity();
  return o;
}

std::vector<kin::Vec3> candidate_poses(const kin::Geometry& geometry,
                                       const PoseSelectionOptions& options) {
  if (options.candidates <= 0) {
    throw std::invalid_argument("the number of candidates must be positive");
  }
  kin::Geometry design = geometry;
  design.errors.setZero();
  std::vector<kin::Vec3> out;
  for (const kin::Vec3& x : random_workspace_points(design, options.candidates, options.seed)) {
    const kin::IkResult ik = kin::nominal_ik(design, x);
    if (ik.status != kin::Status::kOk ||
        !within_margin(design, ik.theta_rad, options.limit_margin_rad)) {
      continue;
    }
    const kin::FullFkResult fk = kin::full_fk(design, ik.theta_rad);
    if (fk.status != kin::Status::kOk) continue;
    kin::Mat3 jt;
    if (kin::joint_jacobian(design.actual(), ik.theta_rad, fk.pose, jt) != kin::Status::kOk) {
      continue;
    }
    // The condition number from JᵀJ's eigenvalues (ascending): σmax/σmin = √(λmax/λmin). (A
    // fixed-size JacobiSVD here drew GCC 12's -Wmaybe-uninitialized from inside Eigen.)
    const Eigen::SelfAdjointEigenSolver<kin::Mat3> eig(jt.transpose() * jt, Eigen::EigenvaluesOnly);
    const double c = std::sqrt(eig.eigenvalues()(2) / eig.eigenvalues()(0));
    if (!(c <= options.max_joint_condition)) continue;
    out.push_back(ik.theta_rad);
  }
  return out;
}

namespace {

// Enough poses for m parameters of 3 coordinates each.
void check_pose_count(int count, int m) {
  const int k_min = (m + 2) / 3;
  if (count < k_min) {
    throw std::invalid_argument(
        std::to_string(count) + " poses cannot identify " + std::to_string(m) +
        " parameters (3 coordinates each): choose at least " + std::to_string(k_min) +
        " (identify wants " + std::to_string((3 * m + 1) / 2 / 3 + 1) + ")");
  }
}

// kPredictionVariance: A = mean J_xᵀJ_x over workspace points (m × m); zero for the others.
Eigen::MatrixXd prediction_weights(const kin::Geometry& design, const std::vector<int>& parameters,
                                   const PoseSelectionOptions& options) {
  const auto m = static_cast<Eigen::Index>(parameters.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(m, m);
  if (options.index != ObservabilityIndex::kPredictionVariance) return A;
  int n = 0;
  for (const kin::Vec3& x :
       random_workspace_points(design, options.workspace_points, options.seed + 7)) {
    const kin::IkResult ik = kin::nominal_ik(design, x);
    if (ik.status != kin::Status::kOk && ik.status != kin::Status::kOutsideJointLimits) continue;
    const Eigen::MatrixXd r = pose_rows(design, ik.theta_rad, parameters);
    A += r.transpose() * r;
    ++n;
  }
  A /= std::max(n, 1);
  return A;
}

// The choice of select_poses among candidates given by their Jacobian rows (3 × m each).
//
// Greedy on the regularised information: gain of adding pose c to M is
// log det(I + J_c·M⁻¹·J_cᵀ) (matrix determinant lemma), M⁻¹ kept up to date by Woodbury.
// kPredictionVariance: A = mean J_xᵀJ_x over workspace points; adding c lowers trace(A·M⁻¹)
// by trace(S⁻¹·J_c·Q·J_cᵀ), Q = M⁻¹·A·M⁻¹, S = I + J_c·M⁻¹·J_cᵀ.
// Then exchange: for each chosen pose, the candidate that most improves the index in its place.
class PoseChooser {
 public:
  PoseChooser(const std::vector<Eigen::MatrixXd>& rows, int m, int count,
              const PoseSelectionOptions& options, Eigen::MatrixXd A)
      : rows_(rows),
        options_(options),
        count_(count),
        pv_(options.index == ObservabilityIndex::kPredictionVariance),
        A_(std::move(A)),
        used_(rows.size(), 0) {
    const double w = options.prior_sigma > 0.0 ? options.noise_m / options.prior_sigma : 1e-6;
    P_ = Eigen::MatrixXd::Identity(m, m) / (w * w);
  }

  // Chooses count poses one by one, each the candidate of the largest gain.
  void choose_greedily() {
    for (int k = 0; k < count_; ++k) {
      refresh(P_);
      double best = -1.0;
      std::size_t best_c = 0;
      for (std::size_t c = 0; c < rows_.size(); ++c) {
        if (used_[c]) continue;
        const double gc = gain(P_, c);
        if (gc > best) {
          best = gc;
          best_c = c;
        }
      }
      used_[best_c] = 1;
      chosen_.push_back(static_cast<int>(best_c));
      add(P_, best_c, 1.0);
    }
  }

  // Up to options.exchange_passes passes over the chosen poses (stops at a pass without a
  // swap); returns the number of swaps.
  int exchange() {
    const auto m = static_cast<Eigen::Index>(P_.rows());
    M_ = Eigen::MatrixXd::Zero(m, m);
    for (int c : chosen_) {
      M_ += rows_[static_cast<std::size_t>(c)].transpose() * rows_[static_cast<std::size_t>(c)];
    }
    int exchanges = 0;
    for (int pass = 0; pass < options_.exchange_passes; ++pass) {
      int swaps = 0;
      for (std::size_t slot = 0; slot < chosen_.size(); ++slot) {
        const auto old_c = static_cast<std::size_t>(chosen_[slot]);
        const std::size_t best_c = options_.index == ObservabilityIndex::kO1 || pv_
                                       ? best_by_gain(old_c)
                                       : best_by_index(old_c);
        if (best_c != old_c) {
          M_ += rows_[best_c].transpose() * rows_[best_c] - rows_[old_c].transpose() * rows_[old_c];
          used_[old_c] = 0;
          used_[best_c] = 1;
          chosen_[slot] = static_cast<int>(best_c);
          ++swaps;
        }
      }
      exchanges += swaps;
      if (swaps == 0) break;
    }
    return exchanges;
  }

  [[nodiscard]] const std::vector<int>& chosen() const { return chosen_; }

 private:
  void refresh(const Eigen::MatrixXd& p_m) {
    if (pv_) Q_ = p_m * A_ * p_m;
  }

  [[nodiscard]] double gain(const Eigen::MatrixXd& p_m, std::size_t c) const {
    const Eigen::Matrix3d S = Eigen::Matrix3d::Identity() + rows_[c] * p_m * rows_[c].transpose();
    if (pv_) return (S.inverse() * (rows_[c] * Q_ * rows_[c].transpose())).trace();
    return std::log(S.determinant());
  }

  // p_m = M⁻¹ after adding (sign 1) or removing (sign −1) candidate c (Woodbury).
  void add(Eigen::MatrixXd& p_m, std::size_t c, double sign) const {
    const Eigen::MatrixXd pj_t = p_m * rows_[c].transpose();  // m × 3
    const Eigen::Matrix3d S = sign * Eigen::Matrix3d::Identity() + rows_[c] * pj_t;
    p_m -= pj_t * S.inverse() * pj_t.transpose();
  }

  // o1 and pv are additive in the pose: compare the gains against M without this pose; on a
  // swap P follows.
  std::size_t best_by_gain(std::size_t old_c) {
    std::size_t best_c = old_c;
    Eigen::MatrixXd p_m = P_;
    add(p_m, old_c, -1.0);
    refresh(p_m);
    double best = gain(p_m, old_c) * (1.0 + 1e-9) + 1e-12;
    for (std::size_t c = 0; c < rows_.size(); ++c) {
      if (used_[c]) continue;
      const double gc = gain(p_m, c);
      if (gc > best) {
        best = gc;
        best_c = c;
      }
    }
    if (best_c != old_c) {
      P_ = p_m;
      add(P_, best_c, 1.0);
    }
    return best_c;
  }

  // o3, o4: the index evaluated exactly with each shortlisted candidate in place of old_c.
  std::size_t best_by_index(std::size_t old_c) const {
    std::size_t best_c = old_c;
    const Eigen::MatrixXd m_m = M_ - rows_[old_c].transpose() * rows_[old_c];
    double best = index_of(M_, count_, options_.index) * (1.0 + 1e-9);
    for (std::size_t c : shortlist(m_m)) {
      const double v = index_of(m_m + rows_[c].transpose() * rows_[c], count_, options_.index);
      if (v > best) {
        best = v;
        best_c = c;
      }
    }
    return best_c;
  }

  // The unused candidates worth an exact evaluation against m_m (M without one pose). Screens
  // them to first order (the smallest eigenvalues λ_i of m_m rise by |J_c·v_i|²) and keeps the
  // best options.screen: an eigen solver per candidate is what makes o3/o4 slow. 0: all.
  [[nodiscard]] std::vector<std::size_t> shortlist(const Eigen::MatrixXd& m_m) const {
    std::vector<std::size_t> out;
    if (options_.screen <= 0) {
      for (std::size_t c = 0; c < rows_.size(); ++c) {
        if (!used_[c]) out.push_back(c);
      }
      return out;
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(m_m);
    const int k = std::min<int>(3, static_cast<int>(m_m.rows()));
    std::vector<std::pair<double, std::size_t>> scored;
    for (std::size_t c = 0; c < rows_.size(); ++c) {
      if (used_[c]) continue;
      double score = std::numeric_limits<double>::infinity();
      for (int i = 0; i < k; ++i) {
        score = std::min(score,
                         es.eigenvalues()(i) + (rows_[c] * es.eigenvectors().col(i)).squaredNorm());
      }
      scored.emplace_back(-score, c);
    }
    const std::size_t keep =
        std::min<std::size_t>(static_cast<std::size_t>(options_.screen), scored.size());
    std::partial_sort(scored.begin(), scored.begin() + static_cast<std::ptrdiff_t>(keep),
                      scored.end());
    for (std::size_t i = 0; i < keep; ++i) out.push_back(scored[i].second);
    return out;
  }

  const std::vector<Eigen::MatrixXd>& rows_;
  const PoseSelectionOptions& options_;
  int count_;
  bool pv_;
  Eigen::MatrixXd A_;  // kPredictionVariance: mean J_xᵀJ_x over the workspace
  Eigen::MatrixXd P_;  // M⁻¹ (regularised) of the chosen poses
  Eigen::MatrixXd Q_;  // kPredictionVariance: M⁻¹·A·M⁻¹ of the last refresh
  Eigen::MatrixXd M_;  // JᵀJ of the chosen poses (exchange)
  std::vector<char> used_;
  std::vector<int> chosen_;
};

}  // namespace

PoseSelection select_poses(const kin::Geometry& geometry, int count,
                           const PoseSelectionOptions& options) {
  kin::Geometry design = geometry;
  design.errors.setZero();
  PoseSelection out;
  out.parameters = analyze(design).identifiable;
  const int m = static_cast<int>(out.parameters.size());
  check_pose_count(count, m);
  const std::vector<kin::Vec3> cand = candidate_poses(design, options);
  out.candidates = static_cast<int>(cand.size());
  if (count > out.candidates) {
    throw std::invalid_argument("only " + std::to_string(out.candidates) +
                                " usable candidate poses for " + std::to_string(count) +
                                ": raise --candidates");
  }
  std::vector<Eigen::MatrixXd> rows;
  rows.reserve(cand.size());
  for (const kin::Vec3& t : cand) rows.push_back(pose_rows(design, t, out.parameters));

  PoseChooser chooser(rows, m, count, options, prediction_weights(design, out.parameters, options));
  chooser.choose_greedily();
  out.exchanges = chooser.exchange();

  const std::vector<int>& chosen = chooser.chosen();
  Eigen::MatrixXd J(3 * count, m);
  for (int k = 0; k < count; ++k) {
    out.theta_rad.push_back(cand[static_cast<std::size_t>(chosen[static_cast<std::size_t>(k)])]);
    J.middleRows(3 * static_cast<Eigen::Index>(k), 3) =
        rows[static_cast<std::size_t>(chosen[static_cast<std::size_t>(k)])];
  }
  out.chosen = observability(J);
  return out;
}

std::vector<kin::Vec3> read_poses_csv(const std::string& path, std::vector<int>* lines_out) {
  std::ifstream in(path);
  if (!in) throw CsvError(path, 0, "cannot open the poses file");
  std::vector<kin::Vec3> out;
  std::vector<int> lines;
  std::string text;
  int line_no = 0;
  bool header = false;
  while (std::getline(in, text)) {
    ++line_no;
    const auto b = text.find_first_not_of(" \t\r");
    if (b == std::string::npos || text[b] == '#') continue;
    std::string line = text.substr(b);
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) {
      line.pop_back();
    }
    if (!header) {
      check_csv_header(path, line_no, line, kPosesHeader);
      header = true;
      continue;
    }
    const std::vector<std::string_view> fields = csv_fields(line);
    if (fields.size() > 3) {
      throw CsvError(path, line_no,
                     std::string("too many columns: expected 3 (") + kPosesHeader + ")");
    }
    kin::Vec3 t;
    int col = 0;
    for (const std::string_view field : fields) {
      const CsvNumber n = parse_csv_number(field);
      if (!n.problem.empty()) {
        throw CsvError(path, line_no, "column theta" + std::to_string(col + 1) + n.problem);
      }
      t(col++) = n.value;
    }
    if (col != 3) {
      throw CsvError(
          path, line_no,
          std::string("expected 3 columns (") + kPosesHeader + "), got " + std::to_string(col));
    }
    for (std::size_t i = 0; i < out.size(); ++i) {
      if ((out[i] - t).cwiseAbs().maxCoeff() < 1e-9) {
        throw CsvError(path, line_no,
                       "duplicate pose: the same joint angles as line " + std::to_string(lines[i]));
      }
    }
    out.push_back(t);
    lines.push_back(line_no);
  }
  if (!header) {
    throw CsvError(path, line_no,
                   std::string("empty file: expected the header '") + kPosesHeader + "'");
  }
  if (out.empty()) throw CsvError(path, line_no, "no poses after the header");
  if (lines_out) *lines_out = lines;
  return out;
}

void write_poses_csv(const std::string& path, const std::vector<kin::Vec3>& theta_rad) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw std::runtime_error(path + ": cannot open for writing");
  out << kPosesHeader << '\n';
  out.precision(17);
  for (const kin::Vec3& t : theta_rad) out << t(0) << ',' << t(1) << ',' << t(2) << '\n';
  out.close();
  if (!out) throw std::runtime_error(path + ": write failed");
}

std::vector<double> predicted_errors(const kin::Geometry& geometry,
                                     const std::vector<kin::Vec3>& theta_rad,
                                     const std::vector<int>& parameters,
                                     const std::vector<kin::Vec3>& targets, double noise_m,
                                     double prior_sigma) {
  kin::Geometry design = geometry;
  design.errors.setZero();
  const auto m = static_cast<Eigen::Index>(parameters.size());
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(m, m);
  for (const kin::Vec3& t : theta_rad) {
    const Eigen::MatrixXd r = pose_rows(design, t, parameters);
    N += r.transpose() * r;
  }
  if (prior_sigma > 0.0) N.diagonal().array() += (noise_m / prior_sigma) * (noise_m / prior_sigma);
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(N);
  std::vector<double> out;
  out.reserve(targets.size());
  for (const kin::Vec3& x : targets) {
    const kin::IkResult ik = kin::nominal_ik(design, x);
    if (ik.status != kin::Status::kOk && ik.status != kin::Status::kOutsideJointLimits) {
      throw std::runtime_error("predicted_errors: nominal IK failed inside the workspace");
    }
    const Eigen::MatrixXd Jx = pose_rows(design, ik.theta_rad, parameters);
    const Eigen::MatrixXd X = ldlt.solve(Jx.transpose());
    out.push_back(noise_m * std::sqrt(std::max((Jx * X).trace(), 0.0)));
  }
  return out;
}

}  // namespace tau::calib
