#pragma once
// The reference motion at a shifted time t_k + τ and its derivative with respect
// to τ. Private to libimucal.
//
// The per-row motion (reference.hpp) is smooth (a local polynomial fit), so it is
// interpolated between rows: the angle by a cubic Hermite from angle and rate, the
// rate by a cubic Hermite from rate and acceleration, the acceleration linearly.
// d(state)/dτ is the derivative of these interpolants (exact for the function fitted).
// New parameters that act on the state (e.g. encoder corrections) enter the same
// way: their Jacobian d(state)/dp chained through the reference's Jacobian.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include <imucal/kinematics.hpp>
#include <imucal/reference.hpp>

namespace imucal::detail {

struct ShiftedState {
  GimbalState<double> s;
  // d/dt of the interpolated angle, rate and acceleration (not the state's own rate
  // and acceleration: the derivative must be that of the function the fit evaluates,
  // or Gauss–Newton's fixed point is biased).
  double d_outer_rad = 0, d_outer_rate = 0, d_outer_accel = 0;
  double d_inner_rad = 0, d_inner_rate = 0, d_inner_accel = 0;
};

// The row interval [j, j+1] holding t (clamped to the run's ends; `hint` is a row
// near t) and the cubic Hermite basis at t: value = h00·p0 + h10·h·m0 + h01·p1 + h11·h·m1.
struct HermiteBasis {
  std::size_t j = 0;
  double u = 0, h = 0, h00 = 0, h10 = 0, h01 = 0, h11 = 0;
};

inline HermiteBasis hermite_basis(const Motion& m, std::size_t hint, double t) {
  const std::size_t n = m.size();
  HermiteBasis b;
  std::size_t j = std::min(hint, n - 2);
  while (j + 2 < n && m.t_s[j + 1] <= t) ++j;
  while (j > 0 && m.t_s[j] > t) --j;
  b.j = j;
  b.h = m.t_s[j + 1] - m.t_s[j];
  b.u = std::clamp((t - m.t_s[j]) / b.h, 0.0, 1.0);
  const double u = b.u, u2 = u * u, u3 = u2 * u;
  b.h00 = 2 * u3 - 3 * u2 + 1, b.h10 = u3 - 2 * u2 + u, b.h01 = -2 * u3 + 3 * u2, b.h11 = u3 - u2;
  return b;
}

// `hint` is a row near t; returns the state at t (clamped to the run's ends).
inline ShiftedState state_at(const Motion& m, std::size_t hint, double t) {
  const HermiteBasis hb = hermite_basis(m, hint, t);
  const std::size_t j = hb.j;
  const double h = hb.h, u = hb.u, u2 = u * u;
  const double h00 = hb.h00, h10 = hb.h10, h01 = hb.h01, h11 = hb.h11;
  // d/dt of the basis (÷h applied below).
  const double d00 = 6 * u2 - 6 * u, d10 = 3 * u2 - 4 * u + 1, d01 = -6 * u2 + 6 * u, d11 = 3 * u2 - 2 * u;
  const auto& a = m.state[j];
  const auto& b = m.state[j + 1];
  const auto herm = [&](double p0, double m0, double p1, double m1, double& value, double& deriv) {
    value = h00 * p0 + h10 * h * m0 + h01 * p1 + h11 * h * m1;
    deriv = (d00 * p0 + d10 * h * m0 + d01 * p1 + d11 * h * m1) / h;
  };
  ShiftedState r;
  auto& s = r.s;
  herm(a.outer_rad, a.outer_rate_rad_s, b.outer_rad, b.outer_rate_rad_s, s.outer_rad, r.d_outer_rad);
  herm(a.inner_rad, a.inner_rate_rad_s, b.inner_rad, b.inner_rate_rad_s, s.inner_rad, r.d_inner_rad);
  herm(a.outer_rate_rad_s, a.outer_accel_rad_s2, b.outer_rate_rad_s, b.outer_accel_rad_s2, s.outer_rate_rad_s,
       r.d_outer_rate);
  herm(a.inner_rate_rad_s, a.inner_accel_rad_s2, b.inner_rate_rad_s, b.inner_accel_rad_s2, s.inner_rate_rad_s,
       r.d_inner_rate);
  s.outer_accel_rad_s2 = (1 - u) * a.outer_accel_rad_s2 + u * b.outer_accel_rad_s2;
  s.inner_accel_rad_s2 = (1 - u) * a.inner_accel_rad_s2 + u * b.inner_accel_rad_s2;
  r.d_outer_accel = (b.outer_accel_rad_s2 - a.outer_accel_rad_s2) / h;
  r.d_inner_accel = (b.inner_accel_rad_s2 - a.inner_accel_rad_s2) / h;
  return r;
}

// Everything the residual rows of one sample need, computed once for all sensors.
struct ReferenceAt {
  Eigen::Vector3d omega, alpha;             // ω_S, α_S
  Eigen::Vector3d d_omega, d_alpha;         // their derivatives along the interpolated state (d/dτ)
  Eigen::Vector3d d_g_up;                   // d(g_up)/dτ
  Eigen::Matrix3d C;                        // C_SW
  Eigen::Matrix3d K;                        // lever-arm matrix [ω]×² + [α]×
  Eigen::Matrix3d dK;                       // dK/dτ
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
  const double dti = st.d_inner_rad, dwo = st.d_outer_rate, dwi = st.d_inner_rate;
  out.omega = Eigen::Vector3d(c * wo, wi, sn * wo);
  out.alpha = Eigen::Vector3d(c * ao - sn * wi * wo, ai, sn * ao + c * wi * wo);
  out.d_omega = Eigen::Vector3d(-sn * dti * wo + c * dwo, dwi, c * dti * wo + sn * dwo);
  if (!need_accel) return;
  const double dao = st.d_outer_accel, dai = st.d_inner_accel;
  const double ww = wi * wo, dww = dwi * wo + wi * dwo;
  out.d_alpha = Eigen::Vector3d(-sn * dti * ao + c * dao - c * dti * ww - sn * dww, dai,
                                c * dti * ao + sn * dao - sn * dti * ww + c * dww);
  const double co = std::cos(s.outer_rad), so = std::sin(s.outer_rad);
  // C_SW = Ry(θ_in)·Rx(θ_out)
  Eigen::Matrix3d rx, ry, drx, dry;
  rx << 1, 0, 0, 0, co, so, 0, -so, co;
  ry << c, 0, -sn, 0, 1, 0, sn, 0, c;
  drx << 0, 0, 0, 0, -so, co, 0, -co, -so;
  dry << -sn, 0, -c, 0, 0, 0, c, 0, -sn;
  out.C = ry * rx;
  const Eigen::Matrix3d wx = skew(out.omega);
  out.K = wx * wx + skew(out.alpha);
  const Eigen::Matrix3d dwx = skew(out.d_omega);
  out.dK = dwx * wx + wx * dwx + skew(out.d_alpha);
  out.g_up = g * (out.C * up_W);
  out.g_up_tilt = g * (out.C * up_J);
  out.d_g_up = g * ((dry * rx * dti + ry * drx * st.d_outer_rad) * up_W);
}

// d(specific force at lever arm r)/dτ along the interpolated state.
inline Eigen::Vector3d specific_force_rate(const ReferenceAt& ref, const Eigen::Vector3d& r) {
  return ref.dK * r + ref.d_g_up;
}

// The accelerometer reference split for the matched filter (samples.hpp): terms that
// are functions of the angles and rates are filtered with the measurement's kernel;
// the part linear in the axes' angular accelerations (c·a_out, a_in, s·a_out) is
// not, because the differentiator's acceleration already carries that smoothing —
// but the sample sees k∗(c·a_out), not c·(k∗a_out): that product is filtered too
// (filter_accel_reference), else an error of order the kernel's second moment times
// (c·a_out)″ biases the arms (≈ 0.25 mm at the 0.24 s window, rotating inner axis).
struct SmoothAccelTerms {
  Eigen::Matrix3d K_rate, dK_rate;  // [ω]×² + [α_ωω]× and d/dτ
  Eigen::Vector3d g_up, d_g_up;
  Eigen::Matrix<double, 3, 2> g_up_tilt;
  Eigen::Vector2d cs, d_cs;         // cos, sin of the inner angle and d/dτ
  Eigen::Vector2d csa, d_csa;       // (cos, sin)·α̂_out and d/dτ
  double ao = 0, d_ao = 0;          // α̂_out and d/dτ
};

inline Eigen::Vector2d inner_cos_sin(const ShiftedState& st, Eigen::Vector2d* d_cs) {
  const double c = std::cos(st.s.inner_rad), sn = std::sin(st.s.inner_rad);
  if (d_cs) *d_cs = Eigen::Vector2d(-sn * st.d_inner_rad, c * st.d_inner_rad);
  return Eigen::Vector2d(c, sn);
}

inline Eigen::Vector3d axis_accel_part(const ShiftedState& st, const Eigen::Vector2d& cs, const Eigen::Vector2d& d_cs,
                                       Eigen::Vector3d* d_part) {
  const auto& s = st.s;
  const double ao = s.outer_accel_rad_s2, ai = s.inner_accel_rad_s2;
  if (d_part)
    *d_part = Eigen::Vector3d(d_cs[0] * ao + cs[0] * st.d_outer_accel, st.d_inner_accel,
                              d_cs[1] * ao + cs[1] * st.d_outer_accel);
  return Eigen::Vector3d(cs[0] * ao, ai, cs[1] * ao);
}

inline SmoothAccelTerms smooth_accel_terms(const ShiftedState& st, const ReferenceAt& ref) {
  SmoothAccelTerms t;
  t.cs = inner_cos_sin(st, &t.d_cs);
  t.ao = st.s.outer_accel_rad_s2, t.d_ao = st.d_outer_accel;
  t.csa = t.cs * t.ao, t.d_csa = t.d_cs * t.ao + t.cs * t.d_ao;
  Eigen::Vector3d d_lin;
  const Eigen::Vector3d lin = axis_accel_part(st, t.cs, t.d_cs, &d_lin);
  t.K_rate = ref.K - skew(lin);
  t.dK_rate = ref.dK - skew(d_lin);
  t.g_up = ref.g_up;
  t.d_g_up = ref.d_g_up;
  t.g_up_tilt = ref.g_up_tilt;
  return t;
}

// Replaces ref's accelerometer terms at motion row k by the matched-filtered ones;
// rows k ± half must exist.
inline void filter_accel_reference(const std::vector<SmoothAccelTerms>& terms, std::size_t k,
                                   const std::vector<double>& kernel, const ShiftedState& st, ReferenceAt& ref) {
  const int half = static_cast<int>(kernel.size() / 2);
  SmoothAccelTerms f;
  f.K_rate.setZero(), f.dK_rate.setZero(), f.g_up.setZero(), f.d_g_up.setZero(), f.g_up_tilt.setZero();
  f.cs.setZero(), f.d_cs.setZero(), f.csa.setZero(), f.d_csa.setZero();
  for (int j = -half; j <= half; ++j) {
    const SmoothAccelTerms& t = terms[k + j];
    const double w = kernel[j + half];
    f.K_rate += w * t.K_rate, f.dK_rate += w * t.dK_rate;
    f.g_up += w * t.g_up, f.d_g_up += w * t.d_g_up, f.g_up_tilt += w * t.g_up_tilt;
    f.cs += w * t.cs, f.d_cs += w * t.d_cs, f.csa += w * t.csa, f.d_csa += w * t.d_csa;
    f.ao += w * t.ao, f.d_ao += w * t.d_ao;
  }
  // k∗(c·α_out) ≈ k∗(c·α̂_out) + (k∗c)·(α̂_out − k∗α̂_out): exact when c or α_out is
  // constant over the window, and it keeps their covariance there.
  const double ao = st.s.outer_accel_rad_s2, d_ao = st.d_outer_accel;
  const Eigen::Vector2d cs_a = f.csa + f.cs * (ao - f.ao);
  const Eigen::Vector2d d_cs_a = f.d_csa + f.d_cs * (ao - f.ao) + f.cs * (d_ao - f.d_ao);
  const Eigen::Vector3d lin(cs_a[0], st.s.inner_accel_rad_s2, cs_a[1]);
  const Eigen::Vector3d d_lin(d_cs_a[0], st.d_inner_accel, d_cs_a[1]);
  ref.K = f.K_rate + skew(lin);
  ref.dK = f.dK_rate + skew(d_lin);
  ref.g_up = f.g_up;
  ref.d_g_up = f.d_g_up;
  ref.g_up_tilt = f.g_up_tilt;
}

}  // namespace imucal::detail
