#pragma once
// A small dense Levenberg–Marquardt for the methods' few-parameter problems
// (≤ 20 unknowns). The problem supplies residuals and their Jacobian.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <functional>

namespace imucal::detail {

// Fills r (m) and, when J is not null, J (m×n) at x. Returns false when x is not
// admissible (the step is then rejected).
using ResidualFunction = std::function<bool(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J)>;

struct LmResult {
  Eigen::VectorXd x;
  double cost = 0;  // ½·|r|²
  int iterations = 0;
  bool converged = false;
  bool failed = false;  // the start point was not admissible
  Eigen::MatrixXd JtJ;  // at the solution, for covariances
  std::size_t residuals = 0;
};

inline LmResult levenberg_marquardt(const ResidualFunction& f, Eigen::VectorXd x, int max_iterations = 50,
                                    double rel_tol = 1e-10) {
  LmResult out;
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  if (!f(x, r, &J) || !r.allFinite() || !J.allFinite()) {
    out.x = x;
    out.failed = true;
    return out;
  }
  double cost = 0.5 * r.squaredNorm();
  double lambda = 1e-4;
  Eigen::VectorXd r_new;
  for (int it = 0; it < max_iterations; ++it) {
    out.iterations = it + 1;
    const Eigen::MatrixXd A = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    bool accepted = false;
    for (int tries = 0; tries < 12 && !accepted; ++tries) {
      Eigen::MatrixXd Ad = A;
      Ad.diagonal() += lambda * A.diagonal().cwiseMax(1e-300);  // Marquardt scaling
      const Eigen::VectorXd step = Ad.ldlt().solve(-g);
      const Eigen::VectorXd x_new = x + step;
      if (step.allFinite() && f(x_new, r_new, nullptr) && r_new.allFinite()) {
        const double c_new = 0.5 * r_new.squaredNorm();
        if (c_new <= cost) {
          const bool small_step = step.norm() <= rel_tol * (x.norm() + rel_tol);
          const bool small_gain = cost - c_new <= rel_tol * cost;
          x = x_new;
          cost = c_new;
          lambda = std::max(lambda / 10, 1e-12);
          accepted = true;
          f(x, r, &J);
          if (small_step || small_gain) out.converged = true;
          break;
        }
      }
      lambda *= 10;
    }
    if (!accepted) {  // no descent direction left: a minimum to working precision
      out.converged = g.norm() <= 1e-6 * (1 + cost) || lambda > 1e6;
      break;
    }
    if (out.converged) break;
  }
  out.x = x;
  out.cost = cost;
  out.JtJ = J.transpose() * J;
  out.residuals = static_cast<std::size_t>(r.size());
  return out;
}

}  // namespace imucal::detail
