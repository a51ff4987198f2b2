#pragma once
// The reference motion at a shifted time t_k + τ and its derivative with respect
// to τ. Private to libimucal.
//
// The per-row motion (reference.hpp) is smooth (a local polynomial fit), so it is
// interpolated between rows: the angle by a cubic Hermite from angle and rate, the
// rate by a cubic Hermite from rate and acceleration, the acceleration linearly.
// d(state)/dτ = (rate, accel, jerk) per axis, jerk the slope of the acceleration.
// New parameters that act on the state (e.g. encoder corrections) enter the same
// way: their Jacobian d(state)/dp chained through the reference's Jacobian.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>

#include <imucal/kinematics.hpp>
#include <imucal/reference.hpp>

namespace imucal::detail {

struct ShiftedState {
  GimbalState<double> s;
  double outer_jerk_rad_s3 = 0, inner_jerk_rad_s3 = 0;
};

// `hint` is a row near t; returns the state at t (clamped to the run's ends).
inline ShiftedState state_at(const Motion& m, std::size_t hint, double t) {
  const std::size_t n = m.size();
  std::size_t j = std::min(hint, n - 2);
  while (j + 2 < n && m.t_s[j + 1] <= t) ++j;
  while (j > 0 && m.t_s[j] > t) --j;
  const double h = m.t_s[j + 1] - m.t_s[j];
  const double u = std::clamp((t - m.t_s[j]) / h, 0.0, 1.0);
  const double u2 = u * u, u3 = u2 * u;
  const double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u, h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
  const auto& a = m.state[j];
  const auto& b = m.state[j + 1];
  ShiftedState r;
  auto& s = r.s;
  s.outer_rad = h00 * a.outer_rad + h10 * h * a.outer_rate_rad_s + h01 * b.outer_rad + h11 * h * b.outer_rate_rad_s;
  s.inner_rad = h00 * a.inner_rad + h10 * h * a.inner_rate_rad_s + h01 * b.inner_rad + h11 * h * b.inner_rate_rad_s;
  s.outer_rate_rad_s = h00 * a.outer_rate_rad_s + h10 * h * a.outer_accel_rad_s2 + h01 * b.outer_rate_rad_s +
                       h11 * h * b.outer_accel_rad_s2;
  s.inner_rate_rad_s = h00 * a.inner_rate_rad_s + h10 * h * a.inner_accel_rad_s2 + h01 * b.inner_rate_rad_s +
                       h11 * h * b.inner_accel_rad_s2;
  s.outer_accel_rad_s2 = (1 - u) * a.outer_accel_rad_s2 + u * b.outer_accel_rad_s2;
  s.inner_accel_rad_s2 = (1 - u) * a.inner_accel_rad_s2 + u * b.inner_accel_rad_s2;
  r.outer_jerk_rad_s3 = (b.outer_accel_rad_s2 - a.outer_accel_rad_s2) / h;
  r.inner_jerk_rad_s3 = (b.inner_accel_rad_s2 - a.inner_accel_rad_s2) / h;
  return r;
}

// Everything the residual rows of one sample need, computed once for all sensors.
struct ReferenceAt {
  Eigen::Vector3d omega, alpha, alpha_dot;  // ω_S, α_S = dω/dt, dα/dt
  Eigen::Matrix3d C;                        // C_SW
  Eigen::Matrix3d K;                        // lever-arm matrix [ω]×² + [α]×
  Eigen::Vector3d g_up;                     // g·C_SW·up_W (specific force of gravity)
  Eigen::Matrix<double, 3, 2> g_up_tilt;    // d(g_up)/d(tilt)
};

inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// d(up_base)/d(tilt) (3×2).
inline Eigen::Matrix<double, 3, 2> up_jacobian(const Eigen::Vector2d& tilt) {
  const double tx = tilt[0], ty = tilt[1];
  Eigen::Matrix<double, 3, 2> J;
  J << std::sin(ty) * std::sin(tx), -std::cos(ty) * std::cos(tx),  //
      std::cos(tx), 0.0,                                           //
      -std::cos(ty) * std::sin(tx), -std::sin(ty) * std::cos(tx);
  return J;
}

inline void evaluate_reference(const ShiftedState& st, const Eigen::Vector3d& up_W,
                               const Eigen::Matrix<double, 3, 2>& up_J, double g, bool need_accel,
                               ReferenceAt& out) {
  const auto& s = st.s;
  const double c = std::cos(s.inner_rad), sn = std::sin(s.inner_rad);
  const double wo = s.outer_rate_rad_s, wi = s.inner_rate_rad_s;
  const double ao = s.outer_accel_rad_s2, ai = s.inner_accel_rad_s2;
  out.omega = Eigen::Vector3d(c * wo, wi, sn * wo);
  out.alpha = Eigen::Vector3d(c * ao - sn * wi * wo, ai, sn * ao + c * wi * wo);
  if (!need_accel) return;
  const double jo = st.outer_jerk_rad_s3, ji = st.inner_jerk_rad_s3;
  // d/dt of α_S (conventions.md) along the motion.
  out.alpha_dot = Eigen::Vector3d(c * jo - 2 * sn * wi * ao - c * wi * wi * wo - sn * ai * wo, ji,
                                  sn * jo + 2 * c * wi * ao - sn * wi * wi * wo + c * ai * wo);
  const double co = std::cos(s.outer_rad), so = std::sin(s.outer_rad);
  // C_SW = Ry(θ_in)·Rx(θ_out)
  Eigen::Matrix3d rx, ry;
  rx << 1, 0, 0, 0, co, so, 0, -so, co;
  ry << c, 0, -sn, 0, 1, 0, sn, 0, c;
  out.C = ry * rx;
  const Eigen::Matrix3d wx = skew(out.omega);
  out.K = wx * wx + skew(out.alpha);
  out.g_up = g * (out.C * up_W);
  out.g_up_tilt = g * (out.C * up_J);
}

// d(specific force at lever arm r)/dτ: the time derivative of ω×(ω×r) + α×r + g·C·up,
// with dC_SW/dt = −[ω]×·C_SW.
inline Eigen::Vector3d specific_force_rate(const ReferenceAt& ref, const Eigen::Vector3d& r) {
  const Eigen::Vector3d& w = ref.omega;
  const Eigen::Vector3d& a = ref.alpha;
  return a.cross(w.cross(r)) + w.cross(a.cross(r)) + ref.alpha_dot.cross(r) - w.cross(ref.g_up);
}

}  // namespace imucal::detail
