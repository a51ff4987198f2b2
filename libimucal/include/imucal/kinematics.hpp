#pragma once
// Gimbal reference kinematics, exactly as docs/spec/conventions.md defines them:
// what a perfect sensor bolted to the inner rotor (frame S, "inner") measures.
//
// Frames: base W (z up), outer O (turns about W's x by θ_out, servo X), inner S
// (turns about O's y by θ_in, servo Y). All angles rad, rates rad/s, accelerations
// rad/s², lever arms m, specific force m/s². Everything is templated on Scalar so
// the fit can differentiate through it.

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products
#include <cmath>

#include <imucal/rotation.hpp>

namespace imucal {

inline constexpr double kStandardGravity = 9.80665;  // m/s²
inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;

// Angles and their first two time derivatives for both gimbal axes.
template <class Scalar>
struct GimbalState {
  Scalar outer_rad{0}, outer_rate_rad_s{0}, outer_accel_rad_s2{0};  // θ_out, servo X
  Scalar inner_rad{0}, inner_rate_rad_s{0}, inner_accel_rad_s2{0};  // θ_in,  servo Y
};

// C_SW: re-expresses a base-frame vector in the inner frame, v_inner = C·v_base.
template <class Scalar>
Mat3<Scalar> C_inner_base(Scalar outer_rad, Scalar inner_rad) {
  return rot_y(inner_rad) * rot_x(outer_rad);
}

// ω_S = θ̇_in·e_y + Ry(θ_in)·(θ̇_out·e_x), rad/s in the inner frame.
template <class Scalar>
Vec3<Scalar> omega_inner(const GimbalState<Scalar>& s) {
  using std::cos, std::sin;
  const Scalar c = cos(s.inner_rad), sn = sin(s.inner_rad);
  // Ry(θ)·e_x = (cos θ, 0, sin θ)
  return Vec3<Scalar>(c * s.outer_rate_rad_s, s.inner_rate_rad_s, sn * s.outer_rate_rad_s);
}

// α_S = dω_S/dt = θ̈_in·e_y + Ry(θ_in)·(θ̈_out·e_x) + θ̇_in·Ry'(θ_in)·(θ̇_out·e_x), rad/s².
template <class Scalar>
Vec3<Scalar> alpha_inner(const GimbalState<Scalar>& s) {
  using std::cos, std::sin;
  const Scalar c = cos(s.inner_rad), sn = sin(s.inner_rad);
  // Ry'(θ)·e_x = (-sin θ, 0, cos θ)
  const Scalar cross = s.inner_rate_rad_s * s.outer_rate_rad_s;
  return Vec3<Scalar>(c * s.outer_accel_rad_s2 - sn * cross, s.inner_accel_rad_s2,
                      sn * s.outer_accel_rad_s2 + c * cross);
}

// Direction "up" (opposite to gravity) in the base frame for a base tilted by two
// small angles: the lab's level frame L is turned into W by C_WL = Ry(tilt_y)·Rx(tilt_x),
// so up_W = C_WL·e_z = (-sin ty·cos tx, sin tx, cos ty·cos tx). Zero tilt: (0, 0, 1).
template <class Scalar>
Vec3<Scalar> up_base(const Eigen::Matrix<Scalar, 2, 1>& base_tilt_rad) {
  using std::cos, std::sin;
  const Scalar tx = base_tilt_rad[0], ty = base_tilt_rad[1];
  return Vec3<Scalar>(-sin(ty) * cos(tx), sin(tx), cos(ty) * cos(tx));
}

// Specific force at lever arm r (m, in S) measured by a perfect accelerometer:
// f_S = ω×(ω×r) + α×r + C_SW·(−g_W), with −g_W = g·up_W.
template <class Scalar>
Vec3<Scalar> specific_force_inner(const GimbalState<Scalar>& s, const Vec3<Scalar>& lever_arm_m,
                                  const Vec3<Scalar>& up_W, Scalar gravity_m_s2) {
  const Vec3<Scalar> w = omega_inner(s);
  const Vec3<Scalar> a = alpha_inner(s);
  return w.cross(w.cross(lever_arm_m)) + a.cross(lever_arm_m) +
         gravity_m_s2 * (C_inner_base(s.outer_rad, s.inner_rad) * up_W);
}

// The lever-arm terms are linear in r: ω×(ω×r) + α×r = K·r with
// K = [ω]ײ + [α]×. The linear fit uses this matrix directly.
template <class Scalar>
Mat3<Scalar> lever_arm_matrix(const GimbalState<Scalar>& s) {
  const Vec3<Scalar> w = omega_inner(s);
  const Vec3<Scalar> a = alpha_inner(s);
  Mat3<Scalar> wx, ax;
  wx << Scalar(0), -w.z(), w.y(), w.z(), Scalar(0), -w.x(), -w.y(), w.x(), Scalar(0);
  ax << Scalar(0), -a.z(), a.y(), a.z(), Scalar(0), -a.x(), -a.y(), a.x(), Scalar(0);
  return wx * wx + ax;
}

}  // namespace imucal
