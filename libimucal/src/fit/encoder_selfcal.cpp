// Encoder self-calibration inside the fit (encoder_selfcal.hpp).

#include "encoder_selfcal.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include <imucal/differentiator.hpp>
#include <imucal/kinematics.hpp>

#include "engine.hpp"

namespace imucal::detail {

EncoderSelfCal::EncoderSelfCal(int harmonics, std::array<bool, 2> axes) : K_(harmonics), axes_(axes) {
  if (harmonics < 1) throw std::invalid_argument("EncoderSelfCal: harmonics must be >= 1");
  for (int k = 1; k <= K_; ++k)
    for (int a = 0; a < 2; ++a) {
      if (!axes_[a]) continue;
      for (int s = 0; s < 2; ++s) axis_.push_back(a), order_.push_back(k), sin_.push_back(s == 1);
    }
  Q_ = static_cast<int>(axis_.size());
}

int EncoderSelfCal::index(int order, int axis, bool sin) const {
  if (!axes_[axis] || order < 1 || order > K_) return -1;
  const int slot = axis == 1 && axes_[0] ? 1 : 0;
  return 2 * active_axes() * (order - 1) + 2 * slot + (sin ? 1 : 0);
}

void EncoderSelfCal::add_log(const RunLog& log, const Motion& motion, const ReferenceOptions& ref) {
  const std::size_t n = motion.size();
  differentiator_ = ref.differentiator;
  LogBasis lb;
  lb.base = motion.state;
  lb.t_s = motion.t_s;
  lb.d.assign(n * static_cast<std::size_t>(Q_) * 3, 0.0);
  const RunLog::Column* col[2] = {&log.at("x_angle_meas"), &log.at("y_angle_meas")};
  for (int a = 0; a < 2; ++a) {
    if (!axes_[a]) continue;
    lb.phi[a].resize(n);
    for (std::size_t k = 0; k < n; ++k) lb.phi[a][k] = (*col[a])[motion.row[k]] * kDegToRad;
  }
  // The chain-rule basis for every column (see the header).
  for (std::size_t r = 0; r < n; ++r) {
    const GimbalState<double>& st = lb.base[r];
    for (int q = 0; q < Q_; ++q) {
      const bool outer = axis_[q] == 0;
      const double ang = outer ? st.outer_rad : st.inner_rad, w = outer ? st.outer_rate_rad_s : st.inner_rate_rad_s;
      const double al = outer ? st.outer_accel_rad_s2 : st.inner_accel_rad_s2, kk = order_[q];
      const double c = std::cos(kk * ang), sn = std::sin(kk * ang);
      const double b = sin_[q] ? sn : c, db = sin_[q] ? kk * c : -kk * sn, ddb = -kk * kk * b;
      double* o = lb.d.data() + (r * Q_ + q) * 3;
      o[0] = b;
      o[1] = db * w;
      o[2] = ddb * w * w + db * al;
    }
  }
  for (int q = 0; q < prefix(exact_); ++q) exact_column(lb, q);
  logs_.push_back(std::move(lb));
}

void EncoderSelfCal::exact_column(LogBasis& lb, int q) const {
  const std::vector<double>& phi = lb.phi[axis_[q]];
  const std::size_t n = phi.size();
  const double kk = order_[q];
  std::vector<double> b(n);
  for (std::size_t r = 0; r < n; ++r) b[r] = sin_[q] ? std::sin(kk * phi[r]) : std::cos(kk * phi[r]);
  const Derivatives d = smooth_derivatives(lb.t_s, b, differentiator_);
  for (std::size_t r = 0; r < n; ++r) {
    double* o = lb.d.data() + (r * Q_ + q) * 3;
    o[0] = d.value[r];
    o[1] = d.rate[r];
    o[2] = d.accel[r];
  }
}

void EncoderSelfCal::prepare(int orders) {
  orders = std::clamp(orders, 0, K_);
  if (orders <= exact_) return;
  for (LogBasis& lb : logs_)
    for (int q = prefix(exact_); q < prefix(orders); ++q) exact_column(lb, q);
  exact_ = orders;
}

void EncoderSelfCal::apply(const Eigen::VectorXd& p, std::vector<Motion*> motions, int nq) const {
  if (nq < 0 || nq > Q_) nq = Q_;
  for (std::size_t L = 0; L < motions.size() && L < logs_.size(); ++L) {
    Motion& m = *motions[L];
    const LogBasis& lb = logs_[L];
    for (std::size_t r = 0; r < m.size(); ++r) {
      GimbalState<double> s = lb.base[r];
      const double* o = lb.d.data() + r * Q_ * 3;
      for (int q = 0; q < nq; ++q, o += 3) {
        const double v = p[q];
        if (axis_[q] == 0) {
          s.outer_rad -= v * o[0], s.outer_rate_rad_s -= v * o[1], s.outer_accel_rad_s2 -= v * o[2];
        } else {
          s.inner_rad -= v * o[0], s.inner_rate_rad_s -= v * o[1], s.inner_accel_rad_s2 -= v * o[2];
        }
      }
      m.state[r] = s;
    }
  }
}

void EncoderSelfCal::state_jacobian(std::size_t L, const Motion& m, std::size_t hint, double t, int nq,
                                    Eigen::Matrix<double, 6, Eigen::Dynamic>& J) const {
  // The interval and basis of state_at(), applied to the series −D[b_j].
  const HermiteBasis hb = hermite_basis(m, hint, t);
  const std::size_t j = hb.j;
  const double h = hb.h, u = hb.u, h00 = hb.h00, h10 = hb.h10, h01 = hb.h01, h11 = hb.h11;
  J.setZero(6, nq);
  const double* a = logs_[L].d.data() + j * Q_ * 3;
  const double* b = a + Q_ * 3;
  for (int q = 0; q < nq; ++q, a += 3, b += 3) {
    const double angle = h00 * a[0] + h10 * h * a[1] + h01 * b[0] + h11 * h * b[1];
    const double rate = h00 * a[1] + h10 * h * a[2] + h01 * b[1] + h11 * h * b[2];
    const double accel = (1 - u) * a[2] + u * b[2];
    const int ax = axis_[q];
    J(0 + ax, q) = -angle;
    J(2 + ax, q) = -rate;
    J(4 + ax, q) = -accel;
  }
}

double EncoderSelfCal::coverage(const RunLog& log, const Motion& motion, int axis) {
  constexpr int kBins = 36;
  std::array<bool, kBins> seen{};
  const RunLog::Column& c = log.at(axis == 0 ? "x_angle_meas" : "y_angle_meas");
  for (std::size_t r = 0; r < motion.size(); ++r) {
    double deg = std::fmod(c[motion.row[r]], 360.0);
    if (deg < 0) deg += 360.0;
    seen[std::min(kBins - 1, static_cast<int>(deg / (360.0 / kBins)))] = true;
  }
  return static_cast<double>(std::count(seen.begin(), seen.end(), true)) / kBins;
}

Eigen::Matrix<double, 9, 6> reference_state_partials(const ShiftedState& st, const Eigen::Vector3d& up_W, double g) {
  // evaluate_reference's directional derivatives along each state component, in
  // closed form (one set of sines and cosines instead of six evaluations).
  const auto& s = st.s;
  const double c = std::cos(s.inner_rad), sn = std::sin(s.inner_rad);
  const double co = std::cos(s.outer_rad), so = std::sin(s.outer_rad);
  const double wo = s.outer_rate_rad_s, wi = s.inner_rate_rad_s, ao = s.outer_accel_rad_s2;
  const double ww = wi * wo;
  Eigen::Matrix3d rx, ry, drx, dry;
  rx << 1, 0, 0, 0, co, so, 0, -so, co;
  ry << c, 0, -sn, 0, 1, 0, sn, 0, c;
  drx << 0, 0, 0, 0, -so, co, 0, -co, -so;
  dry << -sn, 0, -c, 0, 0, 0, c, 0, -sn;
  Eigen::Matrix<double, 9, 6> P = Eigen::Matrix<double, 9, 6>::Zero();
  // Columns: θ_out, θ_in, ω_out, ω_in, α_out, α_in; rows ω (3), α (3), g_up (3).
  P.block<3, 1>(6, 0) = g * (ry * (drx * up_W));
  P.block<3, 1>(0, 1) << -sn * wo, 0, c * wo;
  P.block<3, 1>(3, 1) << -sn * ao - c * ww, 0, c * ao - sn * ww;
  P.block<3, 1>(6, 1) = g * (dry * (rx * up_W));
  P.block<3, 1>(0, 2) << c, 0, sn;
  P.block<3, 1>(3, 2) << -sn * wi, 0, c * wi;
  P(1, 3) = 1;
  P.block<3, 1>(3, 3) << -sn * wo, 0, c * wo;
  P.block<3, 1>(3, 4) << c, 0, sn;
  P(4, 5) = 1;
  return P;
}

EncoderLut encoder_lut_from_harmonics(const Eigen::VectorXd& coef_rad, int K, const EncoderLut* base,
                                      EncoderLutProvenance provenance) {
  const int n = base ? base->counts_per_rev() : kEncoderCountsPerRev;
  const double counts_per_rad = n / (2 * kPi);
  std::vector<double> e(static_cast<std::size_t>(n), 0.0);
  for (int c = 0; c < n; ++c) {
    const double phi = 2 * kPi * c / n;
    double v = base ? base->correction_counts()[static_cast<std::size_t>(c)] : 0.0;
    for (int k = 1; k <= K; ++k)
      v += counts_per_rad * (coef_rad[2 * (k - 1)] * std::cos(k * phi) + coef_rad[2 * (k - 1) + 1] * std::sin(k * phi));
    e[static_cast<std::size_t>(c)] = v;
  }
  return EncoderLut(std::move(e), std::move(provenance));
}

}  // namespace imucal::detail

// ------------------------------------------------------------------ fit glue

namespace imucal::detail {

namespace {
// Below this 1σ a harmonic's amplitude is useful for a table (budget ≈ 0.05°).
constexpr double kMaxHarmonicStdDeg = 0.05;
constexpr char kAxisName[] = {'x', 'y'};
}  // namespace

std::shared_ptr<EncoderSelfCal> make_encoder_selfcal(std::span<const RunLog> logs,
                                                     const std::vector<LogSamples>& samples, const FitOptions& o,
                                                     int K, std::vector<std::string>& warnings) {
  std::array<bool, 2> axes{true, true};
  for (int a = 0; a < 2; ++a) {
    double worst = 1.0;
    for (std::size_t L = 0; L < logs.size(); ++L)
      worst = std::min(worst, EncoderSelfCal::coverage(logs[L], samples[L].motion, a));
    // A partial revolution leaves low harmonics confounded with the angle's zero
    // (tilt, mounting) and with each other.
    if (worst < 1.0) {
      axes[a] = false;
      warnings.push_back(fmt::format(
          "encoder {}: {}the run covers only {:.0f} % of the revolution (10 deg bins); its harmonics are not "
          "self-calibrated",
          kAxisName[a], logs.size() > 1 ? "one of " : "", worst * 100));
    }
  }
  if (!axes[0] && !axes[1]) return nullptr;
  auto e = std::make_shared<EncoderSelfCal>(K, axes);
  for (std::size_t L = 0; L < logs.size(); ++L) e->add_log(logs[L], samples[L].motion, o.reference);
  if (o.encoder_harmonics > 0) e->prepare(K);  // forced: all of them fitted
  return e;
}

void report_encoder_selfcal(const RunOutput& ro, const EncoderSelfCal& e, const FitOptions& o, FitSummary& sum,
                            Calibration& cal) {
  const Layout& ly = ro.layout;
  if (ly.encoder < 0) return;
  const bool have_cov = ro.cov_x.size() > 0;
  const int K = ly.encoder_orders;
  if (K < 1) return;
  using Json = nlohmann::ordered_json;
  Json all = Json::object();
  for (int a = 0; a < 2; ++a) {
    if (!e.axis_active(a)) continue;
    EncoderAxisReport rep;
    rep.axis = kAxisName[a];
    rep.coverage = 1.0;
    Eigen::VectorXd coef(2 * K);
    Json j = Json::object();
    Json orders = Json::array(), cs = Json::array(), sn = Json::array(), amp = Json::array(), ph = Json::array(),
         amp_sd = Json::array();
    for (int k = 1; k <= K; ++k) {
      const int q = e.index(k, a, false);
      const double c = ro.state.encoder[q], s = ro.state.encoder[q + 1];
      coef[2 * (k - 1)] = c, coef[2 * (k - 1) + 1] = s;
      HarmonicEstimate h;
      h.order = k;
      h.cos_deg = c * kRadToDeg;
      h.sin_deg = s * kRadToDeg;
      double sc = 0, ss = 0, csd = 0;
      if (have_cov) {
        const int i = ly.encoder + q;
        sc = ro.cov_x(i, i), ss = ro.cov_x(i + 1, i + 1), csd = ro.cov_x(i, i + 1);
      }
      const double A2 = c * c + s * s;
      const double var_a = A2 > 0 ? (c * c * sc + s * s * ss + 2 * c * s * csd) / A2 : 0.5 * (sc + ss);
      rep.harmonics.push_back(h);
      rep.cos_stddev_deg.push_back(std::sqrt(std::max(sc, 0.0)) * kRadToDeg);
      rep.sin_stddev_deg.push_back(std::sqrt(std::max(ss, 0.0)) * kRadToDeg);
      rep.amplitude_stddev_deg.push_back(std::sqrt(std::max(var_a, 0.0)) * kRadToDeg);
      if (rep.amplitude_stddev_deg.back() > kMaxHarmonicStdDeg)
        sum.warnings.push_back(fmt::format("encoder {}: harmonic {} poorly determined (1 sigma {:.3f} deg)",
                                           rep.axis, k, rep.amplitude_stddev_deg.back()));
      orders.push_back(k);
      cs.push_back(h.cos_deg);
      sn.push_back(h.sin_deg);
      amp.push_back(h.amplitude_deg());
      ph.push_back(h.phase_rad());
      amp_sd.push_back(rep.amplitude_stddev_deg.back());
    }
    const auto& given = a == 0 ? o.reference.encoder_lut_x : o.reference.encoder_lut_y;
    EncoderLutProvenance prov;
    prov.axis = std::string(1, rep.axis);
    prov.estimator = fmt::format("imucal fit self-calibration K={}{}", K, given ? " + given table" : "");
    rep.lut = std::make_shared<const EncoderLut>(encoder_lut_from_harmonics(coef, K, given.get(), prov));
    j["orders"] = orders;
    j["cos_deg"] = cs;
    j["sin_deg"] = sn;
    j["amplitude_deg"] = amp;
    j["phase_rad"] = ph;
    if (have_cov) j["amplitude_stddev_deg"] = amp_sd;
    j["includes_given_table"] = static_cast<bool>(given);
    all[std::string(1, rep.axis)] = j;
    sum.encoder.push_back(std::move(rep));
  }
  cal.extra["encoder_harmonics"] = all.dump();
}

}  // namespace imucal::detail

namespace imucal {

std::string encoder_harmonics_table(const FitSummary& sum) {
  std::string s;
  if (sum.encoder.empty()) return s;
  s += fmt::format("{:<8} {:>2} {:>10} {:>8} {:>10} {:>10} {:>8} {:>10} {:>8}\n", "encoder", "k", "ampl[deg]", "±",
                   "phase[deg]", "cos[deg]", "±", "sin[deg]", "±");
  for (const auto& r : sum.encoder)
    for (std::size_t i = 0; i < r.harmonics.size(); ++i) {
      const auto& h = r.harmonics[i];
      s += fmt::format("{:<8} {:>2} {:>10.4f} {:>8.4f} {:>+10.2f} {:>+10.4f} {:>8.4f} {:>+10.4f} {:>8.4f}\n",
                       i == 0 ? std::string("servo ") + r.axis : "", h.order, h.amplitude_deg(),
                       r.amplitude_stddev_deg[i], h.phase_rad() * kRadToDeg, h.cos_deg, r.cos_stddev_deg[i], h.sin_deg,
                       r.sin_stddev_deg[i]);
    }
  return s;
}

}  // namespace imucal
