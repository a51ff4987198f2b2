// The calibration engine (fit.hpp): sample selection, the Gauss–Newton / IRLS
// loop over one or several logs, the model sub-problems and the covariance.

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>

#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>

#include "engine.hpp"
#include "normal_equations.hpp"
#include "reference_eval.hpp"
#include "seed_model.hpp"

namespace imucal {

std::string_view to_string(Termination t) noexcept {
  switch (t) {
    case Termination::converged: return "converged";
    case Termination::max_iterations: return "max_iterations";
    case Termination::numerical_failure: return "numerical_failure";
    case Termination::invalid_input: return "invalid_input";
  }
  return "?";
}

std::string_view to_string(FitModel m) noexcept {
  switch (m) {
    case FitModel::affine: return "affine";
    case FitModel::seed1: return "seed1";
    case FitModel::seed2: return "seed2";
    case FitModel::best: return "best";
  }
  return "?";
}

std::optional<FitModel> parse_fit_model(std::string_view s) noexcept {
  for (FitModel m : {FitModel::affine, FitModel::seed1, FitModel::seed2, FitModel::best})
    if (s == to_string(m)) return m;
  return std::nullopt;
}

std::string_view to_string(RobustLoss l) noexcept {
  switch (l) {
    case RobustLoss::none: return "none";
    case RobustLoss::huber: return "huber";
    case RobustLoss::cauchy: return "cauchy";
  }
  return "?";
}

std::optional<RobustLoss> parse_robust_loss(std::string_view s) noexcept {
  for (RobustLoss l : {RobustLoss::none, RobustLoss::huber, RobustLoss::cauchy})
    if (s == to_string(l)) return l;
  return std::nullopt;
}

std::string FitOptions::validate() const {
  if (!(gravity_m_s2 > 0) || !std::isfinite(gravity_m_s2)) return "gravity must be a positive number (m/s^2)";
  if (!(trim_start_s >= 0) || !(trim_end_s >= 0)) return "trim times must be >= 0";
  if (!(settle_s >= 0) || !std::isfinite(settle_s)) return "settle_s must be >= 0";
  if (!(time_offset_bound_s >= 0 && time_offset_bound_s <= 1.0)) return "time_offset_bound_s must be in [0, 1] s";
  if (!std::isfinite(time_offset_s) || std::abs(time_offset_s) > std::max(time_offset_bound_s, 0.0) + 1e-12)
    return "time_offset_s must lie within the bound time_offset_bound_s";
  if (!(loss_scale >= 0) || !std::isfinite(loss_scale)) return "loss_scale must be >= 0 (0: the loss's default)";
  if (!(correlation_block_s > 0) || !std::isfinite(correlation_block_s)) return "correlation_block_s must be > 0";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (encoder_harmonics != kAutoEncoderHarmonics && (encoder_harmonics < 0 || encoder_harmonics > 16))
    return "encoder_harmonics must be in [0, 16], or kAutoEncoderHarmonics (-1) for the automatic choice";
  if (encoder_harmonics > 0 && reference.rate_source != RateSource::encoder)
    return "encoder self-calibration needs the reference rates from the encoder (rate_source encoder)";
  for (const auto& s : sensors)
    if (!find_sensor(s)) return "unknown sensor '" + s + "' (expected acc1, acc2, gyr1, gyr2 or comp)";
  if (auto e = terms.validate(); !e.empty()) return e;
  return reference.validate();
}

namespace detail {

namespace {

constexpr double kHuberK = 1.345;   // 95 % efficiency at the normal distribution
constexpr double kCauchyC = 2.385;  // same
constexpr double kMadToSigma = 1.482602218505602;
// Below this reciprocal condition the equilibrated system cannot be trusted at all.
constexpr double kMinRcond = 1e-13;

double loss_weight(RobustLoss l, double u, double c) {
  switch (l) {
    case RobustLoss::none: return 1.0;
    case RobustLoss::huber: return std::abs(u) <= c ? 1.0 : c / std::abs(u);
    case RobustLoss::cauchy: return 1.0 / (1.0 + (u / c) * (u / c));
  }
  return 1.0;
}

// 2ρ(u): equals u² for small u.
double loss_value(RobustLoss l, double u, double c) {
  switch (l) {
    case RobustLoss::none: return u * u;
    case RobustLoss::huber: return std::abs(u) <= c ? u * u : 2.0 * c * std::abs(u) - c * c;
    case RobustLoss::cauchy: return c * c * std::log1p((u / c) * (u / c));
  }
  return u * u;
}

}  // namespace

// ------------------------------------------------------------------ one pass

void Engine::pass(const State& st, bool weighted, bool final, PassResult& out, int nq_accumulate,
                  bool enc_normal, int stride) const {
  const int P = layout_.P;
  if (out.ne.unknowns() != P) out.ne = NormalEquations(P);
  out.ne.clear();
  const std::size_t nb = layout_.blocks.size();
  out.cost.assign(nb, 0.0);
  out.sum_abs.assign(nb, Eigen::Vector3d::Zero());
  out.sum_sq.assign(nb, Eigen::Vector3d::Zero());
  out.n.assign(nb, 0);
  out.downweighted = 0;
  const bool robust = options_.loss != RobustLoss::none;
  if (robust) {
    out.abs_residuals.resize(3 * nb);
    for (auto& v : out.abs_residuals) v.clear();
  }
  if (final) {
    out.scores.clear();
    out.score_log.clear();
    out.ref_sum.assign(nb, Eigen::Vector3d::Zero());
    out.ref_sq.assign(nb, Eigen::Matrix3d::Zero());
  }
  const double c = options_.loss_scale > 0 ? options_.loss_scale
                   : options_.loss == RobustLoss::cauchy ? kCauchyC
                                                         : kHuberK;
  const double g = options_.gravity_m_s2;
  const Eigen::Vector3d up = up_base<double>(st.tilt);
  const Eigen::Matrix<double, 3, 2> upJ = up_jacobian(st.tilt);
  const bool any_accel = layout_.any_accel;
  Eigen::VectorXd score;
  if (final) score = Eigen::VectorXd::Zero(P);
  // Encoder self-calibration: nq extra columns per residual row (encoder_selfcal.hpp).
  const int nq = !selfcal_ || layout_.encoder < 0 ? 0
                 : nq_accumulate < 0                ? layout_.encoder_active
                                                    : std::min(nq_accumulate, layout_.encoder_n);
  const int q0 = layout_.encoder;
  Eigen::Matrix<double, 6, Eigen::Dynamic> encJ(6, nq);
  // The encoder columns act through the six state components (angle, rate and
  // acceleration of each axis): a row's columns are d6ᵀ·encJ with d6 its derivative
  // along the state (3×6 per block, D6), so the encoder block itself is accumulated
  // as Σ encJᵀ·W6·encJ with W6 = Σ w·d6·d6ᵀ over the sample's rows (6×6), not as a
  // rank update with every row's nq columns.
  Eigen::Matrix<double, 9, 6> P9;
  Eigen::Matrix<double, 3, 6> D6;
  Eigen::Matrix<double, 6, 6> W6;
  Eigen::Matrix<double, 3, Eigen::Dynamic> encD(3, nq);
  Eigen::Matrix<double, 1, Eigen::Dynamic> encV(1, nq);
  // Their sums in the structure of the rows, as the sensor blocks': per block and axis
  // against z = [y, 1] (4 × nq), per block against its shared columns (6 × nq; a gyro
  // uses row 0, τ), and the encoder block itself from the rows of each sample
  // (√w-scaled, a rank update). Scattered into N with the rest at the end of each log.
  struct EncAcc {
    Eigen::Matrix<double, 4, Eigen::Dynamic> Z[3];
    Eigen::Matrix<double, 6, Eigen::Dynamic> S;
  };
  std::vector<EncAcc> eacc(nq > 0 ? nb : 0);
  for (auto& a : eacc) {
    for (auto& z : a.Z) z.setZero(4, nq);
    a.S.setZero(6, nq);
  }
  Eigen::MatrixXd encEE = Eigen::MatrixXd::Zero(nq, nq);
  Eigen::VectorXd encR_rhs = Eigen::VectorXd::Zero(nq);
  // encJ's nonzeros per column, and W6·encJ's rows of each axis (x: encV6, y: encV6x).
  Eigen::Matrix<double, 3, Eigen::Dynamic> encU(3, nq), encV6(3, nq), encV6x(3, nq);
  bool enc_rows = false;
  std::vector<int> axis(static_cast<std::size_t>(nq));
  for (int q = 0; q < nq; ++q) axis[static_cast<std::size_t>(q)] = selfcal_->axis_of(q);

  // Normal equations per sensor block in their structure: the three rows of a sample
  // share z = [y, 1]; s_i holds the shared columns (accelerometer: lever arm, tilt, τ;
  // gyro: τ). Sums per block and log, scattered into N at the end of each log.
  struct GyroAcc {
    Eigen::Matrix4d A[3];
    Eigen::Vector4d B[3], rz[3];
    double C = 0, rs = 0;
  };
  struct AccelAcc {
    Eigen::Matrix4d A[3];
    Eigen::Matrix<double, 4, 6> B[3];
    Eigen::Vector4d rz[3];
    Eigen::Matrix<double, 6, 6> C;
    Eigen::Matrix<double, 6, 1> rs;
  };
  std::vector<GyroAcc> gacc(nb);
  std::vector<AccelAcc> aacc(nb);
  std::vector<TermAcc> tacc(nb);
  TermRows trows;
  const auto reset = [&] {
    for (std::size_t b = 0; b < nb; ++b) {
      for (int i = 0; i < 3; ++i) {
        gacc[b].A[i].setZero(), gacc[b].B[i].setZero(), gacc[b].rz[i].setZero();
        aacc[b].A[i].setZero(), aacc[b].B[i].setZero(), aacc[b].rz[i].setZero();
      }
      gacc[b].C = gacc[b].rs = 0;
      aacc[b].C.setZero();
      aacc[b].rs.setZero();
      if (layout_.blocks[b].terms.ne) tacc[b].reset(layout_.blocks[b].terms.ne);
    }
    for (auto& a : eacc) {
      for (auto& z : a.Z) z.setZero();
      a.S.setZero();
    }
    encEE.setZero();
    encR_rhs.setZero();
  };
  Eigen::MatrixXd& N = out.ne.matrix_mut();
  Eigen::VectorXd& R = out.ne.rhs_mut();
  const auto scatter = [&](int xt) {
    for (std::size_t b = 0; b < nb; ++b) {
      const Block& blk = layout_.blocks[b];
      int sidx[6];
      int ns;
      if (blk.accel) {
        sidx[0] = blk.x0 + 12, sidx[1] = blk.x0 + 13, sidx[2] = blk.x0 + 14;
        sidx[3] = layout_.tilt, sidx[4] = layout_.tilt >= 0 ? layout_.tilt + 1 : -1, sidx[5] = xt;
        ns = 6;
      } else {
        sidx[0] = xt;
        ns = 1;
      }
      for (int i = 0; i < 3; ++i) {
        const int m[4] = {blk.x0 + 3 * i, blk.x0 + 3 * i + 1, blk.x0 + 3 * i + 2, blk.x0 + 9 + i};
        const Eigen::Matrix4d& A = blk.accel ? aacc[b].A[i] : gacc[b].A[i];
        const Eigen::Vector4d& rz = blk.accel ? aacc[b].rz[i] : gacc[b].rz[i];
        for (int r = 0; r < 4; ++r) {
          R[m[r]] += rz[r];
          for (int q = 0; q < 4; ++q) N(m[r], m[q]) += A(r, q);
          for (int q = 0; q < ns; ++q) {
            if (sidx[q] < 0) continue;
            const double v = blk.accel ? aacc[b].B[i](r, q) : gacc[b].B[i][r];
            N(m[r], sidx[q]) += v;
            N(sidx[q], m[r]) += v;
          }
        }
      }
      if (blk.terms.ne) tacc[b].scatter(blk.terms, blk.x0, sidx, ns, N, R);
      if (nq > 0 && enc_normal) {
        const EncAcc& ea = eacc[b];
        for (int i = 0; i < 3; ++i) {
          const int m[4] = {blk.x0 + 3 * i, blk.x0 + 3 * i + 1, blk.x0 + 3 * i + 2, blk.x0 + 9 + i};
          for (int r = 0; r < 4; ++r) {
            N.block(m[r], q0, 1, nq) += ea.Z[i].row(r);
            N.block(q0, m[r], nq, 1) += ea.Z[i].row(r).transpose();
          }
        }
        for (int r = 0; r < ns; ++r) {
          if (sidx[r] < 0) continue;
          N.block(sidx[r], q0, 1, nq) += ea.S.row(r);
          N.block(q0, sidx[r], nq, 1) += ea.S.row(r).transpose();
        }
      }
      for (int r = 0; r < ns; ++r) {
        if (sidx[r] < 0) continue;
        R[sidx[r]] += blk.accel ? aacc[b].rs[r] : gacc[b].rs;
        for (int q = 0; q < ns; ++q)
          if (sidx[q] >= 0) N(sidx[r], sidx[q]) += blk.accel ? aacc[b].C(r, q) : gacc[b].C;
      }
    }
    if (nq > 0 && enc_normal) {
      encEE.triangularView<Eigen::StrictlyUpper>() = encEE.transpose();
      N.block(q0, q0, nq, nq) += encEE;
    }
    if (nq > 0) R.segment(q0, nq) += encR_rhs;
  };
  // One residual row's encoder columns: against z (4), the shared columns sv (ns), the
  // right-hand side and (directly into N, rare) the optional terms' columns of trows.
  const auto encoder_row = [&](std::size_t b, const Block& blk, int i, const Eigen::Vector4d& wz, const double* sv,
                               int ns, double w, double rhs, double ei) {
    encV = -encD.row(i);
    if (final) score.segment(q0, nq) += (w * ei) * encV.transpose();
    if (!enc_normal) {
      // Without the encoder rows of N, the gradient −Σ w·v·e; the caller adds the
      // kept rows times the current parameters to make it the right-hand side.
      encR_rhs -= (w * ei) * encV.transpose();
      return;
    }
    encR_rhs += (w * rhs) * encV.transpose();
    EncAcc& ea = eacc[b];
    ea.Z[i].noalias() += wz * encV;
    for (int r = 0; r < ns; ++r) ea.S.row(r) += (w * sv[r]) * encV;
    W6.noalias() += (w * D6.row(i).transpose()) * D6.row(i);
    enc_rows = true;
    if (blk.terms.ne)
      for (int a = 0; a < trows.n[i]; ++a) {
        const int col = blk.terms.xe + trows.idx[i][a];
        const double wv = w * trows.v[i][a];
        N.block(col, q0, 1, nq) += wv * encV;
        N.block(q0, col, nq, 1) += wv * encV.transpose();
      }
  };
  for (std::size_t L = 0; L < logs_.size(); ++L) {
    const LogSamples& ls = logs_[L];
    const Motion& m = ls.motion;
    const double tau = st.tau[L];
    const int xt = layout_.tau[L];
    reset();
    // Matched filter: the smooth accelerometer terms of every row, filtered per sample below.
    const std::vector<double>& kernel = ls.accel_kernel;
    const bool matched = any_accel && !kernel.empty();
    const std::size_t half = kernel.size() / 2;
    // Kept across passes: a fresh 48 MB vector per pass (10 min at 250 Hz) was zeroed
    // and page-faulted in every pass, a third of a plain fit's time.
    std::vector<SmoothAccelTerms>& terms = accel_terms_;
    const std::size_t nj = ls.k.size();
    // A thinned pass (stride > 1) takes every stride-th chunk of consecutive samples,
    // so that the filter windows of a chunk overlap and few rows need the terms.
    const std::size_t chunk = stride > 1 ? kThinChunk : nj;
    const std::size_t step = chunk * static_cast<std::size_t>(std::max(stride, 1));
    if (matched) {
      if (terms.size() < m.size()) terms.resize(m.size());
      std::size_t done = 0;  // rows below this already hold this pass's terms
      for (std::size_t j0 = 0; j0 < nj; j0 += step) {
        const std::size_t j1 = std::min(j0 + chunk, nj) - 1;
        const std::size_t lo = std::max(done, ls.k[j0] >= half ? ls.k[j0] - half : 0);
        const std::size_t hi = std::min(m.size(), ls.k[j1] + half + 1);
        for (std::size_t k = lo; k < hi; ++k) {
          const ShiftedState ss = state_at(m, k, m.t_s[k] + tau);
          ReferenceAt ref;
          evaluate_reference(ss, up, upJ, g, true, ref);
          terms[k] = smooth_accel_terms(ss, ref);
        }
        done = std::max(done, hi);
      }
    }
    long block_id = std::numeric_limits<long>::min();
    for (std::size_t j = 0; j < nj; ++j) {
      if (j % step == chunk) {
        j += step - chunk - 1;  // skip to the next chunk
        continue;
      }
      const std::size_t k = ls.k[j];
      if (final) {
        const long id = static_cast<long>(std::floor((m.t_s[k] - m.t_s.front()) / options_.correlation_block_s));
        if (id != block_id) {
          if (block_id != std::numeric_limits<long>::min()) {
            out.scores.push_back(score);
            out.score_log.push_back(static_cast<int>(L));
            score.setZero();
          }
          block_id = id;
        }
      }
      const ShiftedState ss = state_at(m, k, m.t_s[k] + tau);
      ReferenceAt ref;
      evaluate_reference(ss, up, upJ, g, any_accel || layout_.need_force, ref);
      if (nq > 0) {
        selfcal_->state_jacobian(L, m, k, m.t_s[k] + tau, nq, encJ);
        P9 = reference_state_partials(ss, up, g);  // d(ω, α, g_up)/d(state)
        W6.setZero();
        enc_rows = false;
      }
      // The unfiltered reference is kept for the residual statistics of the unfiltered
      // samples, and for the gyros' g-sensitivity (their kernel is not the accelerometers').
      const bool filtered = matched && k >= half && k + half < m.size();
      ReferenceAt ref_raw;
      if (filtered) {
        ref_raw = ref;
        filter_accel_reference(terms, k, kernel, ss, ref);
      }
      // d f(a)/dp, the specific force at the point a along the encoder parameters.
      // d f(a)/d(state component s), the specific force at the point a.
      const auto force_partial = [&](const Eigen::Vector3d& w, const Eigen::Vector3d& a, int s) -> Eigen::Vector3d {
        const Eigen::Vector3d dw = P9.block<3, 1>(0, s), da = P9.block<3, 1>(3, s);
        return dw.cross(w.cross(a)) + w.cross(dw.cross(a)) + da.cross(a) + P9.block<3, 1>(6, s);
      };
      for (std::size_t b = 0; b < nb; ++b) {
        const Block& blk = layout_.blocks[b];
        const Eigen::Vector3d& y = ls.y[blk.sensor][j];
        if (!std::isfinite(y[0])) continue;
        Eigen::Vector3d refv, dref;
        if (blk.accel) {
          refv = ref.K * blk.r + ref.g_up;
          dref = specific_force_rate(ref, blk.r);
        } else {
          refv = ref.omega;
          dref = ref.d_omega;
        }
        const bool with_terms = blk.terms.ne > 0;
        const double temp_c = ls.temperature_c.empty() ? 0.0 : ls.temperature_c[blk.sensor][j];
        if (with_terms) term_rows(blk.terms, blk.accel, blk.accel || !filtered ? ref : ref_raw, y, temp_c, trows);
        // The terms are increments in x: their current value leaves the right-hand side.
        const Eigen::Vector3d vterm = with_terms ? trows.value : Eigen::Vector3d::Zero();
        const Eigen::Vector3d dterm = with_terms ? trows.d_tau : Eigen::Vector3d::Zero();
        const Eigen::Vector3d e = blk.map.M * y + blk.map.b - refv + vterm;
        if (nq > 0) {
          const Eigen::Vector3d& w = ref.omega;
          if (blk.accel) {
            // Size effect: axes y and z sense the force at r + δ_y, r + δ_z.
            Eigen::Vector3d arm[3] = {blk.r, blk.r, blk.r};
            if (with_terms && blk.terms.es >= 0)
              for (int i = 1; i < 3; ++i) arm[i] += blk.terms.p.segment<3>(blk.terms.es + 3 * (i - 1));
            for (int q = 0; q < 6; ++q) {
              const Eigen::Vector3d d0 = force_partial(w, arm[0], q);
              for (int i = 0; i < 3; ++i) D6(i, q) = arm[i] == arm[0] ? d0[i] : force_partial(w, arm[i], q)[i];
            }
          } else {
            D6 = P9.topRows<3>();
            if (with_terms && blk.terms.eg >= 0) {
              // ω_cal gains G·f: its part along p.
              Eigen::Matrix3d G;
              for (int i = 0; i < 3; ++i) G.row(i) = blk.terms.p.segment<3>(blk.terms.eg + 3 * i).transpose();
              for (int q = 0; q < 6; ++q) D6.col(q) -= G * force_partial(w, blk.terms.g_position, q);
            }
          }
          encD.noalias() = D6 * encJ;
        }
        const Eigen::Vector4d z(y[0], y[1], y[2], 1.0);
        for (int i = 0; i < 3; ++i) {
          const double u = e[i] / blk.sigma[i];
          const double w = weighted ? loss_weight(options_.loss, u, c) : 1.0;
          out.cost[b] += weighted ? blk.sigma[i] * blk.sigma[i] * loss_value(options_.loss, u, c) : e[i] * e[i];
          if (w < 0.5) ++out.downweighted;
          const Eigen::Vector4d wz = w * z;
          if (blk.accel) {
            Eigen::Matrix<double, 6, 1> sv;
            sv << -ref.K(i, 0), -ref.K(i, 1), -ref.K(i, 2), -ref.g_up_tilt(i, 0), -ref.g_up_tilt(i, 1),
                -dref[i] + dterm[i];
            const double rhs = ref.g_up[i] - vterm[i];
            if (with_terms) tacc[b].add(i, trows, w, z, sv.data(), 6, rhs);
            AccelAcc& acc = aacc[b];
            acc.A[i].noalias() += wz * z.transpose();
            acc.B[i].noalias() += wz * sv.transpose();
            acc.C.noalias() += (w * sv) * sv.transpose();
            acc.rz[i] += wz * rhs;
            acc.rs += (w * rhs) * sv;
            if (nq > 0) encoder_row(b, blk, i, wz, sv.data(), 6, w, rhs, e[i]);
            if (final) {
              const double we = w * e[i];
              score[blk.x0 + 3 * i] += we * z[0], score[blk.x0 + 3 * i + 1] += we * z[1];
              score[blk.x0 + 3 * i + 2] += we * z[2], score[blk.x0 + 9 + i] += we;
              for (int col = 0; col < 3; ++col) score[blk.x0 + 12 + col] += we * sv[col];
              if (layout_.tilt >= 0) score[layout_.tilt] += we * sv[3], score[layout_.tilt + 1] += we * sv[4];
              if (xt >= 0) score[xt] += we * sv[5];
            }
          } else {
            const double sv = -dref[i] + dterm[i], rhs = ref.omega[i] - vterm[i];
            if (with_terms) tacc[b].add(i, trows, w, z, &sv, 1, rhs);
            GyroAcc& acc = gacc[b];
            acc.A[i].noalias() += wz * z.transpose();
            acc.B[i] += wz * sv;
            acc.C += w * sv * sv;
            acc.rz[i] += wz * rhs;
            acc.rs += w * rhs * sv;
            if (nq > 0) encoder_row(b, blk, i, wz, &sv, 1, w, rhs, e[i]);
            if (final) {
              const double we = w * e[i];
              score[blk.x0 + 3 * i] += we * z[0], score[blk.x0 + 3 * i + 1] += we * z[1];
              score[blk.x0 + 3 * i + 2] += we * z[2], score[blk.x0 + 9 + i] += we;
              if (xt >= 0) score[xt] += we * sv;
            }
          }
          if (final && with_terms)
            for (int a = 0; a < trows.n[i]; ++a) score[blk.terms.xe + trows.idx[i][a]] += w * e[i] * trows.v[i][a];
        }
        if (ls.y_raw.empty()) {
          out.sum_abs[b] += e.cwiseAbs();
          out.sum_sq[b] += e.cwiseAbs2();
        } else {
          const Eigen::Vector3d& y_raw = ls.y_raw[blk.sensor][j];
          const ReferenceAt& rr = filtered ? ref_raw : ref;
          const Eigen::Vector3d raw_ref = blk.accel ? Eigen::Vector3d(rr.K * blk.r + rr.g_up) : ref.omega;
          Eigen::Vector3d e_raw = blk.map.M * y_raw + blk.map.b - raw_ref;
          if (with_terms) {
            term_rows(blk.terms, blk.accel, rr, y_raw, temp_c, trows);
            e_raw += trows.value;
          }
          out.sum_abs[b] += e_raw.cwiseAbs();
          out.sum_sq[b] += e_raw.cwiseAbs2();
        }
        ++out.n[b];
        if (robust)
          for (int i = 0; i < 3; ++i) out.abs_residuals[3 * b + i].push_back(std::abs(e[i]));
        if (final) {
          out.ref_sum[b] += refv;
          out.ref_sq[b] += refv * refv.transpose();
        }
      }
      if (enc_rows) {
        // encJ has three nonzeros per column, (angle, rate, acceleration) of its axis:
        // E(q, p) = Σ_st U(s, q)·W6(2s + a_q, 2t + a_p)·U(t, p); the lower triangle only.
        for (int q = 0; q < nq; ++q)
          for (int si = 0; si < 3; ++si) encU(si, q) = encJ(2 * si + axis[q], q);
        for (int p = 0; p < nq; ++p)
          for (int a = 0; a < 2; ++a)
            for (int si = 0; si < 3; ++si) {
              double v = 0;
              for (int t = 0; t < 3; ++t) v += W6(2 * si + a, 2 * t + axis[p]) * encU(t, p);
              (a == 0 ? encV6 : encV6x)(si, p) = v;
            }
        for (int p = 0; p < nq; ++p)
          for (int q = p; q < nq; ++q) {
            const auto& v = axis[q] == 0 ? encV6 : encV6x;
            encEE(q, p) += encU(0, q) * v(0, p) + encU(1, q) * v(1, p) + encU(2, q) * v(2, p);
          }
      }
    }
    scatter(xt);
    if (final && block_id != std::numeric_limits<long>::min()) {
      out.scores.push_back(score);
      out.score_log.push_back(static_cast<int>(L));
      score.setZero();
    }
  }
}

// ------------------------------------------------------------------ layout

Engine::Engine(std::vector<LogSamples> logs, std::vector<SensorSpec> sensors, const FitOptions& o)
    : logs_(std::move(logs)), sensors_(std::move(sensors)), options_(o) {}

void Engine::make_layout(const std::vector<FitModel>& models) {
  layout_ = Layout{};
  int x = 0, t = 0;
  for (std::size_t s = 0; s < sensors_.size(); ++s) {
    Block b;
    b.sensor = s;
    b.name = sensors_[s].name;
    b.kind = sensors_[s].kind;
    b.accel = b.kind == SensorKind::accel;
    b.model = models[s];
    b.x0 = x;
    b.t0 = t;
    b.nt = model_block_size(b.model, b.accel);
    x += affine_block_size(b.accel);
    t += b.nt;
    layout_.any_accel = layout_.any_accel || b.accel;
    layout_.blocks.push_back(std::move(b));
  }
  layout_.tail_x0 = x;
  layout_.tail_t0 = t;
  if (layout_.any_accel && options_.fit_base_tilt) layout_.tilt = x, x += 2;
  layout_.tau.assign(logs_.size(), -1);
  if (options_.fit_time_offset && options_.time_offset_bound_s > 0)
    for (auto& v : layout_.tau) v = x++;
  if (selfcal_ && selfcal_->size() > 0) {
    layout_.encoder = x, layout_.encoder_n = selfcal_->size(), x += selfcal_->size();
    layout_.encoder_orders = std::clamp(encoder_orders_, 0, selfcal_->harmonics());
    layout_.encoder_active = selfcal_->prefix(layout_.encoder_orders);
  }
  for (Block& b : layout_.blocks) {
    configure_terms(b.terms, b.name, b.accel, b.sensor, logs_, options_.terms);
    if (b.terms.ne) b.terms.xe = x, x += b.terms.ne;
    layout_.need_force = layout_.need_force || b.terms.eg >= 0;
  }
  layout_.P = x;
  layout_.T = t + (x - layout_.tail_x0);
}

// θ → x and (optionally) J = ∂x/∂θ.
void Engine::theta_to_x(const Eigen::VectorXd& theta, Eigen::VectorXd& x, Eigen::MatrixXd* J) const {
  x.resize(layout_.P);
  if (J) J->setZero(layout_.P, layout_.T);
  Eigen::MatrixXd Jb;
  for (const Block& b : layout_.blocks) {
    const int na = affine_block_size(b.accel);
    if (b.model == FitModel::affine) {
      x.segment(b.x0, na) = theta.segment(b.t0, na);
      if (J) J->block(b.x0, b.t0, na, na).setIdentity();
    } else {
      seed_to_affine(b.model, b.accel, theta.data() + b.t0, x.data() + b.x0, J ? &Jb : nullptr);
      if (J) J->block(b.x0, b.t0, na, b.nt) = Jb;
    }
  }
  const int tail = layout_.P - layout_.tail_x0;
  x.segment(layout_.tail_x0, tail) = theta.segment(layout_.tail_t0, tail);
  if (J) J->block(layout_.tail_x0, layout_.tail_t0, tail, tail).setIdentity();
}

void Engine::x_to_theta_start(const Eigen::VectorXd& x, Eigen::VectorXd& theta) const {
  theta.resize(layout_.T);
  for (const Block& b : layout_.blocks) {
    const int na = affine_block_size(b.accel);
    if (b.model == FitModel::affine) theta.segment(b.t0, na) = x.segment(b.x0, na);
    else seed_from_affine(b.model, b.accel, x.data() + b.x0, theta.data() + b.t0);
  }
  const int tail = layout_.P - layout_.tail_x0;
  theta.segment(layout_.tail_t0, tail) = x.segment(layout_.tail_x0, tail);
}

// ------------------------------------------------------------------ solve

namespace {

struct Equilibrated {
  Eigen::VectorXd d;  // x = d ⊙ z
  Eigen::LDLT<Eigen::MatrixXd> ldlt;
  double rcond = 0;
  bool ok = false;
};

Equilibrated equilibrate(const Eigen::MatrixXd& N) {
  Equilibrated e;
  const Eigen::Index n = N.rows();
  e.d.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) e.d[i] = N(i, i) > 0 ? 1.0 / std::sqrt(N(i, i)) : 0.0;
  const Eigen::MatrixXd S = e.d.asDiagonal() * N * e.d.asDiagonal();
  e.ldlt.compute(S);
  e.ok = e.ldlt.info() == Eigen::Success && e.ldlt.isPositive();
  if (e.ok) e.rcond = e.ldlt.rcond();
  e.ok = e.ok && e.rcond > kMinRcond && (e.d.array() > 0).all();
  return e;
}

}  // namespace

bool Engine::solve_affine(const NormalEquations& ne, Eigen::VectorXd& x, double& rcond) const {
  const Equilibrated e = equilibrate(ne.matrix());
  rcond = e.rcond;
  if (!e.ok) return false;
  x = e.d.asDiagonal() * e.ldlt.solve(e.d.asDiagonal() * ne.rhs());
  return x.allFinite();
}

// ------------------------------------------------------------------ the loop

// The current point in x: absolute sensor parameters, the tail (increments) zero.
Eigen::VectorXd Engine::current_x() const {
  Eigen::VectorXd xc = Eigen::VectorXd::Zero(layout_.P);
  for (const Block& blk : layout_.blocks) {
    for (int i = 0; i < 3; ++i) {
      xc.segment<3>(blk.x0 + 3 * i) = blk.map.M.row(i).transpose();
      xc[blk.x0 + 9 + i] = blk.map.b[i];
    }
    if (blk.accel) xc.segment<3>(blk.x0 + 12) = blk.r;
  }
  return xc;
}

int Engine::thin_stride() const {
  std::size_t n = 0;
  for (const auto& l : logs_) n += l.k.size();
  return n >= 4 * kThinSamples ? static_cast<int>(n / kThinSamples) : 1;
}

namespace {

// Encoder columns held at zero: decoupled unit rows, so the solve leaves them at zero.
void hold_inactive_encoder_columns(const Layout& ly, Eigen::MatrixXd& N, Eigen::VectorXd* R) {
  for (int q = ly.encoder_active; q < ly.encoder_n; ++q) {
    const int i = ly.encoder + q;
    N.row(i).setZero();
    N.col(i).setZero();
    N(i, i) = 1.0;
    if (R) (*R)[i] = 0.0;
  }
}

}  // namespace

RunOutput Engine::run(const std::vector<FitModel>& models, const RunOutput* warm) {
  make_layout(models);
  RunOutput out;
  State st;
  st.tilt.setZero();
  st.tau.assign(logs_.size(), options_.time_offset_s);
  st.encoder = Eigen::VectorXd::Zero(layout_.encoder_n);
  for (Block& b : layout_.blocks) {
    b.map = AffineModel::identity();
    b.map.M.setZero();
    b.r.setZero();
    b.sigma.setOnes();
    b.terms.p.setZero(b.terms.ne);
  }
  if (warm) {
    st.tilt = warm->state.tilt;
    st.tau = warm->state.tau;
    for (int q = 0; q < std::min<int>(layout_.encoder_active, static_cast<int>(warm->state.encoder.size())); ++q)
      st.encoder[q] = warm->state.encoder[q];
    for (std::size_t b = 0; b < layout_.blocks.size() && b < warm->layout.blocks.size(); ++b) {
      const Block& w = warm->layout.blocks[b];
      Block& blk = layout_.blocks[b];
      blk.map = w.map, blk.r = w.r, blk.sigma = w.sigma;
      if (w.terms.ne == blk.terms.ne) blk.terms.p = w.terms.p;
    }
  }
  std::vector<Motion*> motions;
  for (auto& l : logs_) motions.push_back(&l.motion);
  if (selfcal_) selfcal_->apply(st.encoder, motions);
  const double bound = options_.time_offset_bound_s;
  const bool robust = options_.loss != RobustLoss::none;
  PassResult pr;
  Eigen::VectorXd theta;
  bool have_theta = false;
  double prev_cost = std::numeric_limits<double>::infinity();
  int it = 0;
  bool converged = false;
  // The encoder columns' rows of N (cross terms and their own block) cost most of a
  // pass and change little near the solution: they are accumulated in the first two
  // passes from a cold start (none from a warm start that brings them), then kept,
  // while every pass recomputes the residuals, the gradient (right-hand side) and the
  // sensor blocks. The fixed point is the exact one (the gradient is exact); the step
  // is a chord step. Refreshed every 10 iterations if it has not converged by then.
  const int qa = layout_.encoder_active, qe = layout_.encoder;
  Eigen::MatrixXd enc_rows;  // qa × P
  int full_left = 2;
  int thin_iterations = 0;
  Eigen::VectorXd prev_step;  // the last step of the tail
  bool thin_switched = false;
  if (qa > 0 && warm && warm->final_all_orders && warm->final_stride == 1 && warm->layout.P == layout_.P &&
      warm->final_pass.ne.unknowns() == layout_.P)
    enc_rows = warm->final_pass.ne.matrix().middleRows(qe, qa), full_left = 0;
  // Warm-up on a thinned subset: a long log's first iterations, far from the
  // solution, run on every stride-th chunk of samples; then the full passes start
  // from its solution and need two or three steps instead of five to seven.
  int stride = thin_stride();
  for (; it < options_.max_iterations && !converged; ++it) {
    const bool thin = stride > 1;
    const bool weighted = robust && (it > 0 || warm);
    if (!thin && it > 0 && it % 10 == 0) full_left = std::max(full_left, 1);
    const bool enc_full = thin || qa == 0 || full_left > 0;
    if (!thin && full_left > 0) --full_left;
    pass(st, weighted, false, pr, -1, enc_full, stride);
    if (qa > 0 && !thin) {
      Eigen::MatrixXd& Nm = pr.ne.matrix_mut();
      if (enc_full) {
        enc_rows = Nm.middleRows(qe, qa);
      } else {
        Nm.middleRows(qe, qa) = enc_rows;
        Nm.middleCols(qe, qa) = enc_rows.transpose();
        // Right-hand side Σ w·v·rhs = (Σ w·v·aᵀ)·x − Σ w·v·e with the kept cross terms,
        // x the current absolute sensor parameters (the tail is in increments, zero):
        // the fixed point then satisfies the exact condition Σ w·v·e = 0.
        pr.ne.rhs_mut().segment(qe, qa) += enc_rows * current_x();
      }
    }
    hold_inactive_encoder_columns(layout_, pr.ne.matrix_mut(), &pr.ne.rhs_mut());
    double cost = 0;
    for (double v : pr.cost) cost += v;
    if (robust) {
      // Robust scale per sensor axis from this pass's residuals (MAD), for the next pass.
      for (std::size_t b = 0; b < layout_.blocks.size(); ++b)
        for (int i = 0; i < 3; ++i) {
          auto& r = pr.abs_residuals[3 * b + i];
          if (r.empty()) continue;
          std::nth_element(r.begin(), r.begin() + static_cast<long>(r.size() / 2), r.end());
          const double s = kMadToSigma * r[r.size() / 2];
          if (s > 0) layout_.blocks[b].sigma[i] = s;
        }
    }
    Eigen::VectorXd xs;
    double rcond = 0;
    if (!solve_affine(pr.ne, xs, rcond)) {
      out.termination = Termination::numerical_failure;
      out.message = fmt::format("the normal equations are singular (rcond {:.1e}): the motion does not excite "
                                "every parameter",
                                rcond);
      out.iterations = it + 1;
      return out;
    }
    out.rcond = rcond;
    // Keep τ inside its bound: clamp the step (a Gauss–Newton step that leaves is cut).
    for (std::size_t L = 0; L < logs_.size(); ++L)
      if (layout_.tau[L] >= 0) {
        double& dt = xs[layout_.tau[L]];
        dt = std::clamp(dt, -bound - st.tau[L], bound - st.tau[L]);
      }
    Eigen::VectorXd x = xs;
    bool all_affine = true;
    for (const Block& b : layout_.blocks) all_affine = all_affine && b.model == FitModel::affine;
    if (!all_affine) {
      x = solve_seed(pr.ne, xs, st, have_theta ? &theta : nullptr, theta, it == 0);
      have_theta = true;
    } else {
      theta = xs;
    }
    // Update the state.
    const Eigen::VectorXd x_before = current_x();
    double max_dtau = 0, max_dtilt = 0;
    for (Block& b : layout_.blocks) {
      for (int i = 0; i < 3; ++i) {
        b.map.M.row(i) = x.segment<3>(b.x0 + 3 * i).transpose();
        b.map.b[i] = x[b.x0 + 9 + i];
      }
      if (b.accel) b.r = x.segment<3>(b.x0 + 12);
      if (b.terms.ne) b.terms.p += x.segment(b.terms.xe, b.terms.ne);
    }
    // The steps of the state (tilt, τ, encoder). Gauss–Newton converges only linearly
    // in τ (on the gimbal's runs each step is a near-constant fraction r ≈ 0.12 of the
    // last, with or without the matched filter and the encoder terms). Where a
    // component's step is such a fraction of its last one, it is stretched to the
    // geometric sum, 1/(1 − r) (Aitken's Δ², component-wise); the next step shows
    // whether that was right, and Gauss–Newton corrects it if not.
    const int ntail = layout_.P - layout_.tail_x0;
    Eigen::VectorXd stretch = Eigen::VectorXd::Ones(ntail);
    const Eigen::VectorXd sstep = x.segment(layout_.tail_x0, ntail);
    bool any_stretch = false;
    if (!robust && !thin_switched && prev_step.size() == ntail) {
      const double global = sstep.dot(prev_step) / std::max(prev_step.squaredNorm(), 1e-300);
      for (int i = 0; i < ntail && global > -0.5 && global < 0.5; ++i) {
        if (prev_step[i] == 0) continue;
        const double r = sstep[i] / prev_step[i];
        if (r > 0.02 && r < 0.5) stretch[i] = 1.0 / (1.0 - r), any_stretch = true;
      }
    }
    // The step after a stretch has other ratios: start the comparison afresh.
    prev_step = any_stretch ? Eigen::VectorXd() : sstep;
    thin_switched = false;
    const auto stretched = [&](int xi) { return x[xi] * stretch[xi - layout_.tail_x0]; };
    if (layout_.tilt >= 0) {
      const Eigen::Vector2d step(stretched(layout_.tilt), stretched(layout_.tilt + 1));
      st.tilt += step;
      max_dtilt = step.cwiseAbs().maxCoeff();
    }
    for (std::size_t L = 0; L < logs_.size(); ++L)
      if (layout_.tau[L] >= 0) {
        const double step = stretched(layout_.tau[L]);
        st.tau[L] = std::clamp(st.tau[L] + step, -bound, bound);
        max_dtau = std::max(max_dtau, std::abs(step));
      }
    // Tail entries of θ are increments; they are zero at the new linearisation point.
    theta.segment(layout_.tail_t0, layout_.T - layout_.tail_t0).setZero();
    double max_denc = 0;
    if (layout_.encoder >= 0) {
      // A step beyond a few degrees is outside the linearisation; cut it.
      Eigen::VectorXd step(layout_.encoder_n);
      for (int q = 0; q < layout_.encoder_n; ++q) step[q] = stretched(layout_.encoder + q);
      const double limit = 5.0 * kDegToRad, big = step.cwiseAbs().maxCoeff();
      if (big > limit) step *= limit / big;
      st.encoder += step;
      max_denc = big;
      selfcal_->apply(st.encoder, motions, layout_.encoder_active);
    }
    // Converged: the steps are below absolute floors, or the whole step (sensor
    // parameters and state) moved the solution by at most 1 % of its standard error,
    // in the normal equations' own metric (ΔᵀNΔ / s² ≤ 1e-4); the distance left to the
    // fixed point is then a fraction r of that. The thinned warm-up stops at 10 %.
    Eigen::VectorXd dx = current_x() - x_before;
    for (int i = layout_.tail_x0; i < layout_.P; ++i) dx[i] = stretched(i);
    // The sensors' residuals are in their own units (rad/s, m/s²): the metric takes
    // the smallest residual variance of any sensor axis, the strictest scale.
    double s2 = std::numeric_limits<double>::infinity();
    for (std::size_t b = 0; b < pr.n.size(); ++b)
      if (pr.n[b] > 0) s2 = std::min(s2, pr.sum_sq[b].minCoeff() / static_cast<double>(pr.n[b]));
    // Noise-free data (s² = 0): only the floors apply.
    const double moved = s2 > 0 && std::isfinite(s2) ? dx.dot(pr.ne.matrix() * dx) / s2
                                                     : std::numeric_limits<double>::infinity();
    const bool steps_small = (max_dtau < 1e-8 && max_dtilt < 1e-10 && max_denc < 1e-9) ||
                             moved <= (thin ? 1e-2 : 1e-4);
    const bool cost_settled = std::abs(prev_cost - cost) <= 1e-9 * cost;
    converged = it >= 1 && steps_small && (!robust || cost_settled);
    prev_cost = cost;
    if (thin && (converged || ++thin_iterations >= kMaxThinIterations)) {
      if (thin_only_) {
        ++it;
        break;
      }
      // On to the full data: its first pass accumulates the encoder rows afresh (the
      // state has moved since any kept ones), and the cost is on another scale.
      stride = 1;
      converged = false;
      full_left = std::max(full_left, 1);
      prev_cost = std::numeric_limits<double>::infinity();
      thin_switched = true;
    }
  }
  out.iterations = it;
  out.state = st;
  out.theta = theta;
  // Final pass at the solution: residuals, H, scores, excitation.
  out.final_all_orders = final_all_orders_ && layout_.encoder_n > 0;
  out.final_stride = thin_only_ ? stride : 1;
  pass(st, robust, true, out.final_pass, out.final_all_orders ? layout_.encoder_n : -1, true, out.final_stride);
  out.termination = converged ? Termination::converged : Termination::max_iterations;
  out.message = converged ? fmt::format("converged in {} iterations", it)
                          : fmt::format("no convergence in {} iterations", it);
  for (std::size_t L = 0; L < logs_.size(); ++L)
    if (layout_.tau[L] >= 0 && std::abs(st.tau[L]) >= bound * (1 - 1e-9))
      out.warnings.push_back(fmt::format(
          "log {}: the time offset sits at its search bound ({:+.1f} ms); widen the bound or check the clocks",
          L + 1, st.tau[L] * 1e3));
  out.layout = layout_;
  if (options_.compute_stddev) covariance(out);
  return out;
}

// ------------------------------------------------------------------ covariance

void Engine::covariance(RunOutput& out) const {
  const Layout& ly = out.layout;
  const PassResult& pr = out.final_pass;
  const int P = ly.P, T = ly.T;
  Eigen::VectorXd x;
  Eigen::MatrixXd J;
  theta_to_x(out.theta, x, &J);
  Eigen::MatrixXd H = pr.ne.matrix();
  hold_inactive_encoder_columns(ly, H, nullptr);
  // Score covariance over time blocks, with the neighbouring blocks' cross terms at
  // Bartlett weight ½ (positive semi-definite) so correlation across a block edge counts.
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(P, P);
  for (std::size_t i = 0; i < pr.scores.size(); ++i) {
    S.noalias() += pr.scores[i] * pr.scores[i].transpose();
    if (i + 1 < pr.scores.size() && pr.score_log[i] == pr.score_log[i + 1]) {
      const Eigen::MatrixXd c = pr.scores[i] * pr.scores[i + 1].transpose();
      S.noalias() += 0.5 * (c + c.transpose());
    }
  }
  const double nblocks = static_cast<double>(pr.scores.size());
  if (nblocks > 2) S *= nblocks / (nblocks - 1.0);  // the scores sum to zero at the optimum
  const Eigen::MatrixXd A = J.transpose() * H * J;
  const Eigen::MatrixXd B = J.transpose() * S * J;
  Eigen::VectorXd a(T);
  for (int i = 0; i < T; ++i) a[i] = A(i, i) > 0 ? 1.0 / std::sqrt(A(i, i)) : 0.0;
  const Eigen::MatrixXd As = a.asDiagonal() * A * a.asDiagonal();
  // Pseudo-inverse: an unexcited direction gets a huge but finite variance, flagged later.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(As);
  const Eigen::VectorXd ev = es.eigenvalues();
  const double floor_ev = std::max(ev.maxCoeff(), 1.0) * 1e-15;
  Eigen::VectorXd inv(T);
  for (int i = 0; i < T; ++i) inv[i] = ev[i] > floor_ev ? 1.0 / ev[i] : 1.0 / floor_ev;
  const Eigen::MatrixXd Ainv = a.asDiagonal() * es.eigenvectors() * inv.asDiagonal() *
                               es.eigenvectors().transpose() * a.asDiagonal();
  out.cov_theta = Ainv * B * Ainv;
  out.cov_x = J * out.cov_theta * J.transpose();
}

// ------------------------------------------------------------------ choice of K

EncoderOrderChoice Engine::choose_encoder_orders(const RunOutput& ro) const {
  EncoderOrderChoice c;
  const Layout& ly = layout_;
  if (!selfcal_ || ly.encoder < 0) return c;
  const int Kmax = selfcal_->harmonics(), per = selfcal_->prefix(1), q0 = ly.encoder, Q = ly.encoder_n;
  c.orders = ly.encoder_orders;
  PassResult own;
  if (!ro.final_all_orders) pass(ro.state, options_.loss != RobustLoss::none, true, own, Q);
  const PassResult& pr = ro.final_all_orders ? ro.final_pass : own;
  const Equilibrated e = equilibrate(pr.ne.matrix());
  if (!e.ok || pr.scores.size() < 3) return c;
  // One Gauss–Newton step of the full model from the fitted state, and its sandwich
  // covariance N⁻¹·S·N⁻¹ with S from the time blocks' scores (as covariance()).
  const Eigen::VectorXd dx = e.d.asDiagonal() * e.ldlt.solve(e.d.asDiagonal() * pr.ne.rhs());
  const int P = ly.P;
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(P, P);
  for (std::size_t i = 0; i < pr.scores.size(); ++i) {
    S.noalias() += pr.scores[i] * pr.scores[i].transpose();
    if (i + 1 < pr.scores.size() && pr.score_log[i] == pr.score_log[i + 1]) {
      const Eigen::MatrixXd x = pr.scores[i] * pr.scores[i + 1].transpose();
      S.noalias() += 0.5 * (x + x.transpose());
    }
  }
  const double nblocks = static_cast<double>(pr.scores.size());
  S *= nblocks / (nblocks - 1.0);
  // Only the encoder rows of N⁻¹ are needed: N⁻¹·E (E the encoder columns of I).
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(P, Q);
  for (int q = 0; q < Q; ++q) E(q0 + q, q) = 1.0;
  const Eigen::MatrixXd NinvE = e.d.asDiagonal() * e.ldlt.solve(e.d.asDiagonal() * E);
  const Eigen::MatrixXd C = NinvE.transpose() * S * NinvE;  // Q × Q
  Eigen::VectorXd p = ro.state.encoder;
  if (p.size() != Q) p = Eigen::VectorXd::Zero(Q);
  p += dx.segment(q0, Q);
  c.wald.assign(static_cast<std::size_t>(Kmax), 0.0);
  for (int k = 1; k <= Kmax; ++k) {
    const int i0 = selfcal_->prefix(k - 1);
    const Eigen::MatrixXd Ck = C.block(i0, i0, per, per);
    const Eigen::VectorXd pk = p.segment(i0, per);
    Eigen::LDLT<Eigen::MatrixXd> l(Ck);
    if (l.info() != Eigen::Success || !l.isPositive()) continue;
    const double w = pk.dot(l.solve(pk));
    c.wald[static_cast<std::size_t>(k - 1)] = std::isfinite(w) ? std::max(w, 0.0) : 0.0;
  }
  c.penalty_per_order = per * std::log(nblocks);
  c.criterion.assign(static_cast<std::size_t>(Kmax + 1), 0.0);
  double best = std::numeric_limits<double>::infinity();
  for (int K = 0; K <= Kmax; ++K) {
    double ic = K * c.penalty_per_order;
    for (int k = K + 1; k <= Kmax; ++k) ic += c.wald[static_cast<std::size_t>(k - 1)];
    c.criterion[static_cast<std::size_t>(K)] = ic;
    if (ic < best) best = ic, c.orders = K;
  }
  c.ok = true;
  return c;
}

// ------------------------------------------------------------------ result

Result<std::vector<SensorSpec>> sensor_specs(const RunLog& first, const FitOptions& o,
                                             std::vector<std::string>& warnings) {
  std::vector<std::string> names = o.sensors.empty() ? first.sensors() : o.sensors;
  // The magnetometer is fitted after the engine (calibrate.cpp), on its motion.
  (void)warnings;
  std::erase(names, std::string("comp"));
  if (names.empty())
    return fail(Errc::invalid_data, "the log has no gyroscope or accelerometer columns to fit (for the "
                                    "magnetometer alone: imucal-fit mag)");
  std::vector<SensorSpec> out;
  for (const auto& n : names) out.push_back({n, find_sensor(n)->kind});
  return out;
}

}  // namespace detail

}  // namespace imucal
