#include "tau/calib/identifiability.hpp"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace tau::calib {

namespace {

Eigen::MatrixXd columns(const Eigen::MatrixXd& J, const std::vector<int>& cols) {
  Eigen::MatrixXd out(J.rows(), static_cast<Eigen::Index>(cols.size()));
  for (std::size_t i = 0; i < cols.size(); ++i) out.col(static_cast<Eigen::Index>(i)) = J.col(cols[i]);
  return out;
}

double condition_of(const Eigen::VectorXd& s) {
  if (s.size() == 0) return std::numeric_limits<double>::infinity();
  const double smin = s(s.size() - 1);
  if (!(smin > 0.0)) return std::numeric_limits<double>::infinity();
  return s(0) / smin;
}

}  // namespace

double condition_number(const Eigen::MatrixXd& J, const std::vector<int>& cols) {
  const Eigen::MatrixXd A = columns(J, cols);
  if (A.rows() < A.cols()) return std::numeric_limits<double>::infinity();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A);
  return condition_of(svd.singularValues());
}

Identifiability analyze_identifiability(const Eigen::MatrixXd& J,
                                        const IdentifiabilityOptions& options) {
  if (J.rows() == 0 || J.cols() == 0) {
    throw std::invalid_argument("identifiability: empty Jacobian");
  }
  if (!J.allFinite()) throw std::invalid_argument("identifiability: Jacobian is not finite");
  Identifiability out;
  {
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(J);
    out.singular_values = svd.singularValues();
  }
  const double smax = out.singular_values(0);
  const double zero = options.rank_tolerance * smax;
  out.rank = static_cast<int>((out.singular_values.array() > zero).count());

  std::vector<int> kept(static_cast<std::size_t>(J.cols()));
  for (int i = 0; i < static_cast<int>(kept.size()); ++i) kept[static_cast<std::size_t>(i)] = i;
  for (;;) {
    const Eigen::MatrixXd A = columns(J, kept);
    // Fewer rows than columns: the missing singular values are zero, handled like any other.
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    Eigen::VectorXd s = Eigen::VectorXd::Zero(A.cols());
    s.head(svd.singularValues().size()) = svd.singularValues();
    const double smin = s(s.size() - 1);
    const double cond = smin > 0.0 ? s(0) / smin : std::numeric_limits<double>::infinity();
    if ((smin > zero && cond <= options.condition_limit) || kept.size() == 1) {
      out.identifiable_singular_values = s;
      out.condition = cond;
      break;
    }
    // The paper's "last column of V": its dominant entry names the most dependent parameter.
    const Eigen::VectorXd v = svd.matrixV().col(A.cols() - 1);
    Eigen::Index dominant = -1;
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      const int col = kept[static_cast<std::size_t>(i)];
      if (std::find(options.keep.begin(), options.keep.end(), col) != options.keep.end()) continue;
      if (dominant < 0 || std::abs(v(i)) > std::abs(v(dominant))) dominant = i;
    }
    if (dominant < 0) {
      out.identifiable_singular_values = s;
      out.condition = cond;
      break;
    }
    out.redundant.push_back(kept[static_cast<std::size_t>(dominant)]);
    kept.erase(kept.begin() + dominant);
  }
  out.identifiable = kept;
  return out;
}

std::vector<BudgetEntry> error_budget(const Eigen::MatrixXd& J, const std::vector<int>& cols,
                                      double accuracy_m) {
  if (!(accuracy_m > 0.0) || !std::isfinite(accuracy_m)) {
    throw std::invalid_argument("error budget: accuracy must be a positive number of metres");
  }
  if (J.rows() % 3 != 0 || J.rows() == 0) {
    throw std::invalid_argument("error budget: expected 3 rows (TCP x, y, z) per pose");
  }
  const double n = static_cast<double>(cols.size());
  std::vector<BudgetEntry> out;
  out.reserve(cols.size());
  for (int c : cols) {
    if (c < 0 || c >= J.cols()) throw std::invalid_argument("error budget: column out of range");
    BudgetEntry e;
    e.parameter = c;
    for (Eigen::Index k = 0; k < J.rows(); k += 3) {
      // eq. 12 for the 3×1 block: S = |b|, U = b/|b|, V = 1; the worst-case dX (along U)
      // gives dg = |dX| / S.
      const Eigen::Vector3d b = J.block<3, 1>(k, c);
      e.worst_sensitivity = std::max(e.worst_sensitivity, b.norm());
    }
    e.alone = e.worst_sensitivity > 0.0 ? accuracy_m / e.worst_sensitivity
                                        : std::numeric_limits<double>::infinity();
    e.shared = e.alone / std::sqrt(n);
    out.push_back(e);
  }
  return out;
}

}  // namespace tau::calib
