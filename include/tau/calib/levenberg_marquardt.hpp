#pragma once
// Levenberg–Marquardt for small dense least-squares problems (identification, paper §5).
#include <Eigen/Core>

#include <functional>

namespace tau::calib {

/// Evaluates the residual r(x) and, when J is non-null, its Jacobian ∂r/∂x. Returns false when
/// the model cannot be evaluated at x (e.g. the forward kinematics does not converge).
using ResidualFunction =
    std::function<bool(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J)>;

struct LmOptions {
  int max_iterations = 100;
  double initial_lambda = 1e-3;
  /// Stop when the relative cost decrease and the relative step are below this.
  double tolerance = 1e-12;
};

struct LmResult {
  Eigen::VectorXd x;             ///< estimate
  Eigen::VectorXd residual;      ///< r(x)
  Eigen::MatrixXd covariance;    ///< σ²·(JᵀJ)⁻¹ with σ² = |r|²/(m − n)
  Eigen::VectorXd stddev;        ///< √diag(covariance)
  double initial_rms = 0.0;      ///< RMS of r(x0)
  double rms = 0.0;              ///< RMS of r(x)
  int iterations = 0;
  bool converged = false;
};

/// Minimises |r(x)|² from x0. Throws std::runtime_error when r(x0) cannot be evaluated or there
/// are not more residuals than parameters.
LmResult levenberg_marquardt(const ResidualFunction& f, const Eigen::VectorXd& x0,
                             const LmOptions& options = {});

}  // namespace tau::calib
