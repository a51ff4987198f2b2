#pragma once
// Sparse-row accumulation of normal equations AᵀA·x = Aᵀb and their
// equilibrated solution. Private to libimucal.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <cstddef>

namespace imucal::detail {

class NormalEquations {
 public:
  explicit NormalEquations(int unknowns) : N_(Eigen::MatrixXd::Zero(unknowns, unknowns)), r_(Eigen::VectorXd::Zero(unknowns)) {}

  // Adds one residual row: Σ_j v[j]·x[idx[j]] − rhs, weight w.
  void add_row(const int* idx, const double* v, int nnz, double rhs, double w = 1.0) {
    for (int a = 0; a < nnz; ++a) {
      const double wa = w * v[a];
      r_[idx[a]] += wa * rhs;
      for (int b = 0; b < nnz; ++b) N_(idx[a], idx[b]) += wa * v[b];
    }
    rows_ += 1;
  }

  int unknowns() const { return static_cast<int>(r_.size()); }
  std::size_t rows() const { return rows_; }
  const Eigen::MatrixXd& matrix() const { return N_; }
  const Eigen::VectorXd& rhs() const { return r_; }
  // Bulk accumulation by callers that know the structure (fit engine); keep it symmetric.
  Eigen::MatrixXd& matrix_mut() { return N_; }
  Eigen::VectorXd& rhs_mut() { return r_; }
  void clear() {
    N_.setZero();
    r_.setZero();
    rows_ = 0;
  }

  struct Solution {
    Eigen::VectorXd x;
    double rcond = 0;  // reciprocal condition of the equilibrated matrix (1 = perfect)
    bool ok = false;
  };

  Solution solve() const {
    Solution s;
    const Eigen::Index n = r_.size();
    Eigen::VectorXd d(n);
    for (Eigen::Index i = 0; i < n; ++i) d[i] = N_(i, i) > 0 ? 1.0 / std::sqrt(N_(i, i)) : 0.0;
    const Eigen::MatrixXd S = d.asDiagonal() * N_ * d.asDiagonal();
    Eigen::LDLT<Eigen::MatrixXd> ldlt(S);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return s;
    s.rcond = ldlt.rcond();
    s.x = d.asDiagonal() * ldlt.solve(d.asDiagonal() * r_);
    s.ok = s.x.allFinite() && s.rcond > 1e-14;
    return s;
  }

 private:
  Eigen::MatrixXd N_;
  Eigen::VectorXd r_;
  std::size_t rows_ = 0;
};

}  // namespace imucal::detail
