// Affine sensor model: apply/invert round trip, identity, decomposition.
#include <gtest/gtest.h>

#include <imucal/kinematics.hpp>
#include <imucal/rotation.hpp>
#include <imucal/sensor_model.hpp>

using namespace imucal;

TEST(AffineModel, IdentityMapsRawToItself) {
  const Eigen::Vector3d y(1, -2, 3);
  EXPECT_EQ(AffineModel::identity().apply(y), y);
}

TEST(AffineModel, ApplyInvertRoundTripOverRandomModels) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 rng(seed);
    const auto m = AffineModel::random(rng, 1.2e-3, 0.03, 0.02, 0.05, 0.5);
    const Eigen::Vector3d y(1234, -5678, 8191);
    EXPECT_NEAR((m.invert(m.apply(y)) - y).norm(), 0.0, 1e-9) << "seed " << seed;
  }
}

TEST(AffineModel, CompareReportsScaleAndMisalignment) {
  AffineModel truth;
  truth.M = 1e-3 * Eigen::Matrix3d::Identity();
  AffineModel est = truth;
  est.M(0, 0) *= 1.0 + 200e-6;  // 200 ppm on x
  est.M(1, 0) = 1e-3 * 0.5e-3;  // 0.5 mrad of x leaking into y
  est.b = Eigen::Vector3d(0.01, 0, 0);
  const AffineError e = compare(est, truth);
  EXPECT_NEAR(e.max_scale_ppm(), 200.0, 1e-6);
  EXPECT_NEAR(e.max_misalign_rad(), 0.5e-3, 1e-12);
  EXPECT_NEAR(e.max_offset(), 0.01, 1e-15);
}

TEST(AffineModel, DecomposeRecoversTheSeedModel) {
  // Seed model: M = diag(s)·DCM(ϑ); a pure rotation has no non-orthogonality.
  const Eigen::Vector3d s(1.52e-4, 1.59e-4, 1.53e-4), euler(0.026, 0.022, -0.011);
  const Eigen::Matrix3d M = s.asDiagonal() * dcm_xyz<double>(euler);
  const AffineDecomposition d = decompose(M);
  EXPECT_NEAR((d.scale - s).norm(), 0.0, 1e-15);
  EXPECT_NEAR((d.mount_euler_xyz_rad - euler).norm(), 0.0, 1e-12);
  EXPECT_NEAR(d.nonorthogonality_rad.norm(), 0.0, 1e-12);
}
