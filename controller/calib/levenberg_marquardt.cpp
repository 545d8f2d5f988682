#include "tau/calib/levenberg_marquardt.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <cmath>
#include <stdexcept>

namespace tau::calib {

LmResult levenberg_marquardt(const ResidualFunction& f, const Eigen::VectorXd& x0,
                             const LmOptions& options) {
  LmResult res;
  Eigen::VectorXd x = x0;
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  if (!f(x, r, &J)) throw std::runtime_error("identification: the model cannot be evaluated at the start point");
  const Eigen::Index m = r.size();
  const Eigen::Index n = x.size();
  if (m <= n) {
    throw std::runtime_error("identification: " + std::to_string(m) + " residuals for " +
                             std::to_string(n) + " parameters; need more measurements");
  }
  res.initial_rms = std::sqrt(r.squaredNorm() / static_cast<double>(m));
  double cost = r.squaredNorm();
  double lambda = options.initial_lambda;
  Eigen::VectorXd r_try;
  for (int it = 0; it < options.max_iterations; ++it) {
    res.iterations = it + 1;
    const Eigen::MatrixXd JtJ = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    bool accepted = false;
    for (int attempt = 0; attempt < 30 && !accepted; ++attempt) {
      Eigen::MatrixXd A = JtJ;
      for (Eigen::Index i = 0; i < n; ++i) A(i, i) += lambda * std::max(JtJ(i, i), 1e-30);
      const Eigen::VectorXd step = A.ldlt().solve(-g);
      if (!step.allFinite()) {
        lambda *= 10.0;
        continue;
      }
      const Eigen::VectorXd x_try = x + step;
      if (f(x_try, r_try, nullptr) && r_try.squaredNorm() < cost) {
        const double new_cost = r_try.squaredNorm();
        const double decrease = (cost - new_cost) / std::max(cost, 1e-300);
        const double rel_step = step.norm() / std::max(x.norm(), 1e-12);
        x = x_try;
        cost = new_cost;
        lambda = std::max(lambda / 10.0, 1e-12);
        accepted = true;
        if (!f(x, r, &J)) throw std::runtime_error("identification: model evaluation failed");
        if (decrease < options.tolerance || rel_step < options.tolerance) res.converged = true;
      } else {
        lambda *= 10.0;
      }
    }
    if (!accepted) {  // no descent direction left: at the minimum to machine precision
      res.converged = true;
      break;
    }
    if (res.converged) break;
  }
  res.x = x;
  res.residual = r;
  res.rms = std::sqrt(cost / static_cast<double>(m));
  const double sigma2 = cost / static_cast<double>(m - n);
  const Eigen::MatrixXd JtJ = J.transpose() * J;
  res.covariance = sigma2 * JtJ.inverse();
  res.stddev = res.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
  return res;
}

}  // namespace tau::calib
