#include "seed_model.hpp"

#include <Eigen/SVD>
#include <cmath>

#include <imucal/rotation.hpp>

namespace imucal::detail {

namespace {

Eigen::Matrix3d drot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d r;
  r << 0, 0, 0, 0, -s, c, 0, -c, -s;
  return r;
}
Eigen::Matrix3d drot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d r;
  r << -s, c, 0, -c, -s, 0, 0, 0, 0;
  return r;
}

}  // namespace

void seed_to_affine(FitModel m, bool accel, const double* th, double* p, Eigen::MatrixXd* J) {
  const Eigen::Vector3d e(th[0], th[1], th[2]);
  const Eigen::Vector3d s(th[3], th[4], th[5]);
  const Eigen::Vector3d o(th[6], th[7], th[8]);
  const Eigen::Matrix3d Rx = rot_x(e[0]), Ry = rot_y(e[1]), Rz = rot_z(e[2]);
  const Eigen::Matrix3d D = Rx * Ry * Rz;
  const Eigen::Matrix3d M = s.asDiagonal() * D;
  const bool one = m == FitModel::seed1;
  const Eigen::Vector3d b = one ? Eigen::Vector3d(s.cwiseProduct(o)) : o;
  for (int i = 0; i < 3; ++i)
    for (int c = 0; c < 3; ++c) p[3 * i + c] = M(i, c);
  for (int i = 0; i < 3; ++i) p[9 + i] = b[i];
  if (accel)
    for (int i = 0; i < 3; ++i) p[12 + i] = th[9 + i];
  if (!J) return;
  J->setZero(affine_block_size(accel), model_block_size(m, accel));
  const Eigen::Matrix3d dD[3] = {drot_x(e[0]) * Ry * Rz, Rx * rot_y_derivative(e[1]) * Rz, Rx * Ry * drot_z(e[2])};
  for (int k = 0; k < 3; ++k) {
    const Eigen::Matrix3d dM = s.asDiagonal() * dD[k];
    for (int i = 0; i < 3; ++i)
      for (int c = 0; c < 3; ++c) (*J)(3 * i + c, k) = dM(i, c);
  }
  for (int i = 0; i < 3; ++i) {
    for (int c = 0; c < 3; ++c) (*J)(3 * i + c, 3 + i) = D(i, c);
    if (one) {
      (*J)(9 + i, 3 + i) = o[i];
      (*J)(9 + i, 6 + i) = s[i];
    } else {
      (*J)(9 + i, 6 + i) = 1.0;
    }
  }
  if (accel)
    for (int i = 0; i < 3; ++i) (*J)(12 + i, 9 + i) = 1.0;
}

void seed_from_affine(FitModel m, bool accel, const double* p, double* th) {
  Eigen::Matrix3d M;
  for (int i = 0; i < 3; ++i)
    for (int c = 0; c < 3; ++c) M(i, c) = p[3 * i + c];
  // Nearest diag(s)·R: R the polar factor of M (proper), s_i = (M·Rᵀ)_ii.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  Eigen::Matrix3d R = U * svd.matrixV().transpose();
  if (R.determinant() < 0) {
    U.col(2) = -U.col(2);
    R = U * svd.matrixV().transpose();
  }
  const Eigen::Vector3d s = (M * R.transpose()).diagonal();
  const Eigen::Vector3d e = euler_xyz_from_dcm<double>(R);
  const Eigen::Vector3d b(p[9], p[10], p[11]);
  const Eigen::Vector3d o = m == FitModel::seed1 ? Eigen::Vector3d(b.cwiseQuotient(s)) : b;
  for (int i = 0; i < 3; ++i) th[i] = e[i], th[3 + i] = s[i], th[6 + i] = o[i];
  if (accel)
    for (int i = 0; i < 3; ++i) th[9 + i] = p[12 + i];
}

}  // namespace imucal::detail
