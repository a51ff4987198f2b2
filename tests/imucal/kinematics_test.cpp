// Reference kinematics against analytic cases (docs/spec/conventions.md).
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <imucal/kinematics.hpp>
#include <random>

using namespace imucal;
using State = GimbalState<double>;

namespace {
constexpr double kG = kStandardGravity;
constexpr double kTight = 1e-12;  // pure trigonometry in double precision

Eigen::Vector3d f_at(const State& s, const Eigen::Vector3d& r = Eigen::Vector3d::Zero(),
                     const Eigen::Vector2d& tilt = Eigen::Vector2d::Zero()) {
  return specific_force_inner<double>(s, r, up_base<double>(tilt), kG);
}
}  // namespace

TEST(Rotation, ElementaryMatricesArePassive) {
  // Turning the frame by +90° about z makes the old x axis appear at -y.
  const Eigen::Vector3d v = rot_z(kPi / 2) * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(v.y(), -1.0, kTight);
  EXPECT_NEAR((rot_x(0.3) * rot_x(-0.3) - Eigen::Matrix3d::Identity()).norm(), 0.0, kTight);
  EXPECT_NEAR(rot_y(0.7).determinant(), 1.0, kTight);
}

TEST(Rotation, EulerXyzRoundTripsOverRandomAngles) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d e(u(rng) * 2, u(rng), u(rng) * 2);
    const Eigen::Vector3d back = euler_xyz_from_dcm<double>(dcm_xyz<double>(e));
    EXPECT_NEAR((back - e).norm(), 0.0, 1e-10) << "seed 42, sample " << i;
  }
}

TEST(Rotation, RotYDerivativeMatchesFiniteDifference) {
  const double a = 0.4, h = 1e-6;
  const Eigen::Matrix3d fd = (rot_y(a + h) - rot_y(a - h)) / (2 * h);
  EXPECT_NEAR((fd - rot_y_derivative(a)).norm(), 0.0, 1e-9);
}

TEST(Kinematics, LevelAtRestReadsPlusGOnTheUpAxis) {
  State s;
  const Eigen::Vector3d f = f_at(s);
  EXPECT_NEAR(f.x(), 0.0, kTight);
  EXPECT_NEAR(f.y(), 0.0, kTight);
  EXPECT_NEAR(f.z(), kG, kTight);
}

TEST(Kinematics, StaticPosesPutGravityOnTheExpectedAxes) {
  State s;
  s.outer_rad = kPi / 2;  // outer +90° about x: base z now lies along inner -y? C_SW·e_z = Rx(90°)·e_z = (0, 1, 0)
  EXPECT_NEAR((f_at(s) - Eigen::Vector3d(0, kG, 0)).norm(), 0.0, 1e-12);
  s = {};
  s.inner_rad = kPi / 2;  // inner +90° about y: Ry(90°)·e_z = (-1, 0, 0)
  EXPECT_NEAR((f_at(s) - Eigen::Vector3d(-kG, 0, 0)).norm(), 0.0, 1e-12);
  s.outer_rad = kPi;  // upside down about x first, then 90° about y: Ry(90°)·(0,0,-1) = (1, 0, 0)
  EXPECT_NEAR((f_at(s) - Eigen::Vector3d(kG, 0, 0)).norm(), 0.0, 1e-12);
}

TEST(Kinematics, ConstantOuterRateGivesOmegaSquaredRCentripetal) {
  State s;
  s.outer_rate_rad_s = 2.0;
  const Eigen::Vector3d r(0.0, 0.05, 0.0);  // 5 cm off the outer (x) axis
  const Eigen::Vector3d f = f_at(s, r) - f_at(s);
  EXPECT_NEAR(f.y(), -2.0 * 2.0 * 0.05, kTight);  // points to the axis
  EXPECT_NEAR(f.x(), 0.0, kTight);
  EXPECT_NEAR(f.z(), 0.0, kTight);
}

TEST(Kinematics, OmegaOfOuterRateRotatesWithInnerAngle) {
  State s;
  s.inner_rad = 0.5;
  s.outer_rate_rad_s = 1.0;
  s.inner_rate_rad_s = 0.25;
  const Eigen::Vector3d w = omega_inner(s);
  const Eigen::Vector3d expected = 0.25 * Eigen::Vector3d::UnitY() + rot_y(0.5) * Eigen::Vector3d::UnitX();
  EXPECT_NEAR((w - expected).norm(), 0.0, kTight);
}

TEST(Kinematics, AlphaMatchesFiniteDifferenceOfOmegaOnSmoothMotion) {
  // θ_out(t) = sin(1.3 t)·2, θ_in(t) = 0.7 t + 0.4 t²: analytic derivatives.
  const auto state = [](double t) {
    State s;
    s.outer_rad = 2 * std::sin(1.3 * t);
    s.outer_rate_rad_s = 2 * 1.3 * std::cos(1.3 * t);
    s.outer_accel_rad_s2 = -2 * 1.69 * std::sin(1.3 * t);
    s.inner_rad = 0.7 * t + 0.4 * t * t;
    s.inner_rate_rad_s = 0.7 + 0.8 * t;
    s.inner_accel_rad_s2 = 0.8;
    return s;
  };
  const double h = 1e-5;
  for (double t : {0.1, 0.9, 2.5, 4.0}) {
    const Eigen::Vector3d fd = (omega_inner(state(t + h)) - omega_inner(state(t - h))) / (2 * h);
    EXPECT_NEAR((fd - alpha_inner(state(t))).norm(), 0.0, 1e-8) << "t = " << t;
  }
}

TEST(Kinematics, LeverArmMatrixEqualsTheCrossProducts) {
  State s;
  s.inner_rad = 0.3, s.outer_rate_rad_s = 1.1, s.inner_rate_rad_s = -0.6;
  s.outer_accel_rad_s2 = 2.0, s.inner_accel_rad_s2 = -1.0;
  const Eigen::Vector3d r(0.04, -0.03, 0.02);
  const Eigen::Vector3d w = omega_inner(s), a = alpha_inner(s);
  EXPECT_NEAR((lever_arm_matrix(s) * r - (w.cross(w.cross(r)) + a.cross(r))).norm(), 0.0, kTight);
}

TEST(Kinematics, AnglesWrapCleanly) {
  State a, b;
  a.outer_rad = 0.2, a.inner_rad = -0.4;
  b.outer_rad = 0.2 + 4 * kPi, b.inner_rad = -0.4 - 2 * kPi;
  EXPECT_NEAR((f_at(a) - f_at(b)).norm(), 0.0, 1e-11);
}

TEST(Kinematics, BaseTiltTurnsUpInTheBaseFrame) {
  const Eigen::Vector3d up = up_base<double>(Eigen::Vector2d(0.01, 0.0));
  EXPECT_NEAR(up.y(), std::sin(0.01), kTight);  // tilt about x tips "up" towards +y
  EXPECT_NEAR(up.norm(), 1.0, kTight);
  // A tilt about x is indistinguishable from an outer angle offset, as it must be.
  State s;
  s.outer_rad = 0.01;
  EXPECT_NEAR((f_at(State{}, Eigen::Vector3d::Zero(), Eigen::Vector2d(0.01, 0)) - f_at(s)).norm(), 0.0, 1e-12);
}
