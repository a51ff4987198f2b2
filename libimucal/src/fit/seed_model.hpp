#pragma once
// The seed's sensor models as maps onto the affine parameter block, with their
// Jacobians. Private to libimucal.
//
// Affine block p (12, accelerometers 15): M row-major (9), b (3), [lever arm r (3)].
// Seed block θ (9, accelerometers 12): Euler ϑ (3, DCM = Rx·Ry·Rz), scale s (3),
// offset o (3), [r (3)]:
//   seed1: M = diag(s)·DCM(ϑ), b = diag(s)·o   (o in counts)
//   seed2: M = diag(s)·DCM(ϑ), b = o           (o in SI)
// Both span the same set of (M, b) — M with orthogonal rows, b free — so their
// minima coincide; they differ only in parametrisation (what the seed's fminunc saw).

#include <Eigen/Core>

#include <imucal/fit.hpp>

namespace imucal::detail {

inline int affine_block_size(bool accel) { return accel ? 15 : 12; }
inline int model_block_size(FitModel m, bool accel) {
  return (m == FitModel::affine ? 12 : 9) + (accel ? 3 : 0);
}

// θ → p; J (p.size() × θ.size()) when not null.
void seed_to_affine(FitModel m, bool accel, const double* theta, double* p, Eigen::MatrixXd* J);
// p → θ from the polar split of M (the nearest diag(s)·rotation), b mapped to o.
void seed_from_affine(FitModel m, bool accel, const double* p, double* theta);

}  // namespace imucal::detail
