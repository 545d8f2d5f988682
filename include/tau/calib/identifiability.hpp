#pragma once
// SVD identifiability analysis (paper §5, design note §7) and the error budget (paper eq. 12,
// Table 3). Generic over the stacked identification Jacobian: rows are measured coordinates
// (3 per pose for TCP positions), columns are the model parameters.
#include <Eigen/Core>

#include <string>
#include <vector>

namespace tau::calib {

struct IdentifiabilityOptions {
  /// Singular values below rank_tolerance · σ_max count as zero (numerical rank).
  double rank_tolerance = 1e-8;
  /// Parameters are removed until the remaining columns' condition number is at most this.
  double condition_limit = 1e6;
  /// Columns never removed (e.g. a tracker frame that must be estimated): when the dominant
  /// entry of the last right singular vector is one of them, the largest other entry goes.
  std::vector<int> keep;
};

struct Identifiability {
  int rank = 0;                    ///< numerical rank of the whole Jacobian
  std::vector<int> identifiable;   ///< kept column indices, ascending
  std::vector<int> redundant;      ///< removed column indices, in the order they were removed
  Eigen::VectorXd singular_values; ///< of the whole Jacobian, descending
  Eigen::VectorXd identifiable_singular_values;  ///< of the kept columns, descending
  double condition = 0.0;          ///< σ_max / σ_min of the kept columns
};

/// Rank and singular values of J, then the paper's elimination: while the kept columns are rank
/// deficient or worse conditioned than the limit, take the right singular vector of the smallest
/// singular value and remove the parameter with the dominant entry. Throws std::invalid_argument
/// for an empty or non-finite J.
Identifiability analyze_identifiability(const Eigen::MatrixXd& J,
                                        const IdentifiabilityOptions& options = {});

/// Condition number σ_max/σ_min of the columns `cols` of J (infinity when rank deficient).
double condition_number(const Eigen::MatrixXd& J, const std::vector<int>& cols);

struct BudgetEntry {
  int parameter = 0;           ///< column index
  double alone = 0.0;          ///< tolerance if only this parameter is in error [m or rad]
  double shared = 0.0;         ///< tolerance when all budgeted parameters use it at once [m or rad]
  double worst_sensitivity = 0.0;  ///< max over poses of |∂TCP/∂g_i| [m/m or m/rad]
};

/// Error budget for the columns `cols` of a stacked TCP-position Jacobian (3 rows per pose):
/// eq. 12, dg = V·Uᵀ·dX / S, for each parameter's 3×1 block at each pose gives the tolerance
/// that keeps the TCP within `accuracy_m` there; the budget is the smallest over the poses
/// (`alone`). `shared` splits the accuracy over all parameters by root-sum-square
/// (alone / √n), so that every parameter at its tolerance keeps the TCP within the accuracy.
std::vector<BudgetEntry> error_budget(const Eigen::MatrixXd& J, const std::vector<int>& cols,
                                      double accuracy_m);

}  // namespace tau::calib
