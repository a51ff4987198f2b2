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
  for (int a = 0; a < 2; ++a) {
    if (!axes_[a]) continue;
    for (int k = 1; k <= K_; ++k)
      for (int s = 0; s < 2; ++s) axis_.push_back(a), order_.push_back(k), sin_.push_back(s == 1);
  }
  Q_ = static_cast<int>(axis_.size());
}

void EncoderSelfCal::add_log(const RunLog& log, const Motion& motion, const ReferenceOptions& ref) {
  const std::size_t n = motion.size();
  LogBasis lb;
  lb.base = motion.state;
  lb.d.assign(n * static_cast<std::size_t>(Q_) * 3, 0.0);
  const RunLog::Column* col[2] = {&log.at("x_angle_meas"), &log.at("y_angle_meas")};
  std::vector<double> phi(n), b(n);
  for (int a = 0; a < 2; ++a) {
    if (!axes_[a]) continue;
    for (std::size_t k = 0; k < n; ++k) phi[k] = (*col[a])[motion.row[k]] * kDegToRad;
    for (int q = 0; q < Q_; ++q) {
      if (axis_[q] != a) continue;
      const double kk = order_[q];
      for (std::size_t r = 0; r < n; ++r) b[r] = sin_[q] ? std::sin(kk * phi[r]) : std::cos(kk * phi[r]);
      const Derivatives d = smooth_derivatives(motion.t_s, b, ref.differentiator);
      for (std::size_t r = 0; r < n; ++r) {
        double* o = lb.d.data() + (r * Q_ + q) * 3;
        o[0] = d.value[r];
        o[1] = d.rate[r];
        o[2] = d.accel[r];
      }
    }
  }
  logs_.push_back(std::move(lb));
}

void EncoderSelfCal::apply(const Eigen::VectorXd& p, std::vector<Motion*> motions) const {
  for (std::size_t L = 0; L < motions.size() && L < logs_.size(); ++L) {
    Motion& m = *motions[L];
    const LogBasis& lb = logs_[L];
    for (std::size_t r = 0; r < m.size(); ++r) {
      GimbalState<double> s = lb.base[r];
      const double* o = lb.d.data() + r * Q_ * 3;
      for (int q = 0; q < Q_; ++q, o += 3) {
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

void EncoderSelfCal::state_jacobian(std::size_t L, const Motion& m, std::size_t hint, double t,
                                    Eigen::Matrix<double, 6, Eigen::Dynamic>& J) const {
  // The interval and basis of state_at(), applied to the series −D[b_j].
  const HermiteBasis hb = hermite_basis(m, hint, t);
  const std::size_t j = hb.j;
  const double h = hb.h, u = hb.u, h00 = hb.h00, h10 = hb.h10, h01 = hb.h01, h11 = hb.h11;
  J.setZero(6, Q_);
  const double* a = logs_[L].d.data() + j * Q_ * 3;
  const double* b = a + Q_ * 3;
  for (int q = 0; q < Q_; ++q, a += 3, b += 3) {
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
  // evaluate_reference's directional derivatives along each state component.
  Eigen::Matrix<double, 9, 6> P;
  const Eigen::Matrix<double, 3, 2> no_tilt = Eigen::Matrix<double, 3, 2>::Zero();
  for (int c = 0; c < 6; ++c) {
    ShiftedState d;
    d.s = st.s;
    double* field[6] = {&d.d_outer_rad, &d.d_inner_rad, &d.d_outer_rate, &d.d_inner_rate, &d.d_outer_accel,
                        &d.d_inner_accel};
    *field[c] = 1.0;
    ReferenceAt r;
    evaluate_reference(d, up_W, no_tilt, g, true, r);
    P.block<3, 1>(0, c) = r.d_omega;
    P.block<3, 1>(3, c) = r.d_alpha;
    P.block<3, 1>(6, c) = r.d_g_up;
  }
  return P;
}

void add_encoder_columns(Eigen::MatrixXd& N, Eigen::VectorXd& R, const int* idx, const double* val, int nnz, int q0,
                         const double* v, int Q, double w, double rhs) {
  for (int a = 0; a < Q; ++a) {
    const double wa = w * v[a];
    R[q0 + a] += wa * rhs;
    for (int b = 0; b < nnz; ++b) {
      if (idx[b] < 0) continue;
      const double c = wa * val[b];
      N(q0 + a, idx[b]) += c;
      N(idx[b], q0 + a) += c;
    }
    for (int b = 0; b < Q; ++b) N(q0 + a, q0 + b) += wa * v[b];
  }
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
                                                     std::vector<std::string>& warnings) {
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
  auto e = std::make_shared<EncoderSelfCal>(o.encoder_harmonics, axes);
  for (std::size_t L = 0; L < logs.size(); ++L) e->add_log(logs[L], samples[L].motion, o.reference);
  return e;
}

void report_encoder_selfcal(const RunOutput& ro, const EncoderSelfCal& e, const FitOptions& o, FitSummary& sum,
                            Calibration& cal) {
  const Layout& ly = ro.layout;
  if (ly.encoder < 0) return;
  const bool have_cov = ro.cov_x.size() > 0;
  const int K = e.harmonics();
  using Json = nlohmann::ordered_json;
  Json all = Json::object();
  int q = 0;
  for (int a = 0; a < 2; ++a) {
    if (!e.axis_active(a)) continue;
    EncoderAxisReport rep;
    rep.axis = kAxisName[a];
    rep.coverage = 1.0;
    Eigen::VectorXd coef(2 * K);
    Json j = Json::object();
    Json orders = Json::array(), cs = Json::array(), sn = Json::array(), amp = Json::array(), ph = Json::array(),
         amp_sd = Json::array();
    for (int k = 1; k <= K; ++k, q += 2) {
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
