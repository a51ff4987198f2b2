#pragma once
// Sensor error models. Every model is reported in the canonical affine form of
// docs/spec/conventions.md:
//
//     x = M · y + b        y: raw counts (3), x: calibrated SI value in frame S
//
// Parameter layout of AffineModel: M row-major (9), then b (3). All-zero
// *corrections* — M = identity·scale, b = 0 — give the identity mapping up to scale;
// AffineModel::identity() is M = I, b = 0.

#include <Eigen/Core>
#include <Eigen/LU>
#include <random>

#include <imucal/export.hpp>

namespace imucal {

struct AffineModel {
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();  // SI per count
  Eigen::Vector3d b = Eigen::Vector3d::Zero();      // SI

  static AffineModel identity() { return {}; }

  // raw counts → calibrated SI
  Eigen::Vector3d apply(const Eigen::Vector3d& raw) const { return M * raw + b; }
  // calibrated SI → raw counts (real-valued, before rounding). M must be invertible.
  Eigen::Vector3d invert(const Eigen::Vector3d& value) const { return M.lu().solve(value - b); }

  // A plausible sensor for tests: per-axis scale `nominal_scale`·(1 ± scale_spread),
  // axis misalignment up to `misalign_rad`, a mounting rotation up to `mount_rad`
  // about each axis, offset up to `offset` (SI).
  IMUCAL_EXPORT static AffineModel random(std::mt19937_64& rng, double nominal_scale,
                                          double scale_spread, double misalign_rad,
                                          double mount_rad, double offset);
};

// Errors of an estimate against the truth, in the terms the acceptance tests use:
// E = M_est·M_true⁻¹ − I; its diagonal is the relative scale error of each axis,
// its off-diagonal the small-angle misalignment (rad) of each axis pair.
struct AffineError {
  Eigen::Vector3d scale_rel;     // diag(E), 1 = 100 %
  Eigen::Matrix3d misalign_rad;  // off-diagonal of E (diagonal zero)
  Eigen::Vector3d offset;        // b_est − b_true, SI
  double max_scale_ppm() const { return scale_rel.cwiseAbs().maxCoeff() * 1e6; }
  double max_misalign_rad() const { return misalign_rad.cwiseAbs().maxCoeff(); }
  double max_offset() const { return offset.cwiseAbs().maxCoeff(); }
};
IMUCAL_EXPORT AffineError compare(const AffineModel& estimate, const AffineModel& truth);

// Physical reading of an affine M (used by tables and reports):
//   M = diag(scale) · N · R
// `scale` per axis (SI per count) = norm of each row of M; N unit-row lower-triangular
// non-orthogonality (small angles, rad), R the sensor's mounting rotation against S
// (from the polar factor), given as the seed's Euler angles, DCM = Rx·Ry·Rz.
struct AffineDecomposition {
  Eigen::Vector3d scale;                 // SI per count, per calibrated axis
  Eigen::Vector3d nonorthogonality_rad;  // angles of axis pairs (x,y), (x,z), (y,z) off 90°
  Eigen::Vector3d mount_euler_xyz_rad;   // rotation of the raw axes into S
};
IMUCAL_EXPORT AffineDecomposition decompose(const Eigen::Matrix3d& M);

}  // namespace imucal
