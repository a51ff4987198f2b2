#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <Eigen/SVD>
#include <imucal/rotation.hpp>
#include <imucal/sensor_model.hpp>

namespace imucal {

AffineModel AffineModel::random(std::mt19937_64& rng, double nominal_scale, double scale_spread,
                                double misalign_rad, double mount_rad, double offset) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix3d N = Eigen::Matrix3d::Identity();  // small non-orthogonality, unit diagonal
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) N(i, j) = misalign_rad * u(rng);
  const Eigen::Vector3d euler(mount_rad * u(rng), mount_rad * u(rng), mount_rad * u(rng));
  Eigen::Vector3d scale;
  for (int i = 0; i < 3; ++i) scale[i] = nominal_scale * (1.0 + scale_spread * u(rng));
  AffineModel m;
  m.M = scale.asDiagonal() * N * dcm_xyz(euler);
  for (int i = 0; i < 3; ++i) m.b[i] = offset * u(rng);
  return m;
}

AffineError compare(const AffineModel& estimate, const AffineModel& truth) {
  const Eigen::Matrix3d E = estimate.M * truth.M.inverse() - Eigen::Matrix3d::Identity();
  AffineError e;
  e.scale_rel = E.diagonal();
  e.misalign_rad = E;
  e.misalign_rad.diagonal().setZero();
  e.offset = estimate.b - truth.b;
  return e;
}

AffineDecomposition decompose(const Eigen::Matrix3d& M) {
  AffineDecomposition d;
  for (int i = 0; i < 3; ++i) d.scale[i] = M.row(i).norm();
  // Unit-row matrix A = diag(1/s)·M. Its polar factor R (nearest rotation) is the
  // mounting; the angles between A's rows, off 90°, are the non-orthogonality.
  const Eigen::Matrix3d A = d.scale.cwiseInverse().asDiagonal() * M;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  if (R.determinant() < 0) {  // a mirrored sensor: keep R proper, the flip stays in A
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) = -U.col(2);
    R = U * svd.matrixV().transpose();
  }
  d.mount_euler_xyz_rad = euler_xyz_from_dcm<double>(R);
  const auto angle_off_90 = [&](int i, int j) { return std::asin(std::clamp(A.row(i).dot(A.row(j)), -1.0, 1.0)); };
  d.nonorthogonality_rad = Eigen::Vector3d(angle_off_90(0, 1), angle_off_90(0, 2), angle_off_90(1, 2));
  return d;
}

}  // namespace imucal
