#include <gimbal/identification.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>
#include <Eigen/Dense>

namespace gimbal {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
using cd = std::complex<double>;

bool on_grid(double f, double period_s) {
  const double k = f * period_s;
  return k >= 0.5 && std::abs(k - std::round(k)) < 1e-6;
}

}  // namespace

std::optional<std::string> MultisineOptions::validate() const {
  if (!(period_s > 0.0) || !std::isfinite(period_s)) return "period_s must be > 0";
  if (!(sample_rate_hz > 0.0) || !std::isfinite(sample_rate_hz)) return "sample_rate_hz must be > 0";
  if (lines_hz.empty()) return "lines_hz is empty";
  for (double f : lines_hz) {
    if (!on_grid(f, period_s)) return fmt::format("line {:g} Hz is not a multiple of 1/period_s", f);
    if (f >= 0.5 * sample_rate_hz) return fmt::format("line {:g} Hz is not below the Nyquist frequency", f);
  }
  if (!(corner_hz > 0.0)) return "corner_hz must be > 0";
  if (!(peak_accel_rad_s2 > 0.0) || !std::isfinite(peak_accel_rad_s2)) return "peak_accel_rad_s2 must be > 0";
  if (!std::isfinite(offset_rad_s)) return "offset_rad_s must be finite";
  return std::nullopt;
}

double Multisine::rate(double t) const noexcept {
  double v = offset_rad_s;
  for (std::size_t i = 0; i < lines_hz.size(); ++i)
    v += amplitude_rad_s[i] * std::cos(kTwoPi * lines_hz[i] * t + phase_rad[i]);
  return v;
}

double Multisine::accel(double t) const noexcept {
  double v = 0.0;
  for (std::size_t i = 0; i < lines_hz.size(); ++i)
    v -= amplitude_rad_s[i] * kTwoPi * lines_hz[i] * std::sin(kTwoPi * lines_hz[i] * t + phase_rad[i]);
  return v;
}

Multisine make_multisine(const MultisineOptions& o) {
  if (auto e = o.validate()) throw std::invalid_argument("make_multisine: " + *e);
  Multisine m;
  m.period_s = o.period_s;
  m.offset_rad_s = o.offset_rad_s;
  m.lines_hz = o.lines_hz;
  std::sort(m.lines_hz.begin(), m.lines_hz.end());
  const std::size_t n = m.lines_hz.size();
  // Schroeder phases for equal power per line: φ_k = −π k(k−1)/n.
  for (std::size_t k = 0; k < n; ++k) {
    const double f = m.lines_hz[k];
    m.amplitude_rad_s.push_back(f <= o.corner_hz ? 1.0 : o.corner_hz / f);
    m.phase_rad.push_back(-std::numbers::pi * static_cast<double>(k * (k + 1)) / static_cast<double>(n));
  }
  // Peaks on a grid 8x finer than the references.
  const auto peaks = [&] {
    const auto steps = static_cast<std::size_t>(std::ceil(o.period_s * o.sample_rate_hz * 8.0));
    double pr = 0.0, pa = 0.0;
    for (std::size_t i = 0; i < steps; ++i) {
      const double t = o.period_s * static_cast<double>(i) / static_cast<double>(steps);
      pr = std::max(pr, std::abs(m.rate(t)));
      pa = std::max(pa, std::abs(m.accel(t)));
    }
    return std::pair{pr, pa};
  };
  const double scale = o.peak_accel_rad_s2 / peaks().second;
  for (double& a : m.amplitude_rad_s) a *= scale;
  std::tie(m.peak_rate_rad_s, m.peak_accel_rad_s2) = peaks();
  return m;
}

std::vector<double> multisine_lines(double period_s, double f_max_hz, std::size_t count) {
  std::vector<double> out;
  const double df = 1.0 / period_s;
  if (f_max_hz < df || count == 0) return out;
  const double r = count > 1 ? std::pow(f_max_hz / df, 1.0 / static_cast<double>(count - 1)) : 1.0;
  double last = 0.0;
  for (std::size_t i = 0; i < count; ++i) {
    const double k = std::max(std::round(std::pow(r, static_cast<double>(i))), last + 1.0);
    if (k * df > f_max_hz + 1e-9) break;
    out.push_back(k * df);
    last = k;
  }
  return out;
}

imucal::Result<std::vector<FrfPoint>> estimate_frf(std::span<const double> u, std::span<const double> y,
                                                   double sample_rate_hz, std::size_t period_samples,
                                                   std::span<const double> lines_hz) {
  using imucal::Errc;
  if (u.size() != y.size()) return imucal::fail(Errc::invalid_data, "estimate_frf: u and y differ in length");
  if (period_samples < 4) return imucal::fail(Errc::invalid_data, "estimate_frf: a period needs at least 4 samples");
  const std::size_t periods = u.size() / period_samples;
  if (periods < 2)
    return imucal::fail(Errc::invalid_data, fmt::format("estimate_frf: {} samples hold fewer than two periods of {}",
                                                        u.size(), period_samples));
  std::vector<FrfPoint> out;
  for (double f : lines_hz) {
    if (!(f > 0.0) || f >= 0.5 * sample_rate_hz)
      return imucal::fail(Errc::invalid_data, fmt::format("estimate_frf: line {:g} Hz outside (0, Nyquist)", f));
    cd syu = 0.0;
    double suu = 0.0, syy = 0.0;
    const double w = kTwoPi * f / sample_rate_hz;
    for (std::size_t p = 0; p < periods; ++p) {
      cd U = 0.0, Y = 0.0;
      for (std::size_t i = 0; i < period_samples; ++i) {
        const std::size_t n = p * period_samples + i;
        const cd e = std::polar(1.0, -w * static_cast<double>(n));
        U += u[n] * e;
        Y += y[n] * e;
      }
      syu += Y * std::conj(U);
      suu += std::norm(U);
      syy += std::norm(Y);
    }
    if (!(suu > 0.0)) return imucal::fail(Errc::invalid_data, fmt::format("estimate_frf: no excitation at {:g} Hz", f));
    FrfPoint pt;
    pt.f_hz = f;
    pt.h = syu / suu;
    pt.coherence = syy > 0.0 ? std::clamp(std::norm(syu) / (suu * syy), 0.0, 1.0) : 0.0;
    const double mag = std::abs(pt.h);
    const double g2 = std::max(pt.coherence, 1e-12);
    pt.sigma = std::max(mag * std::sqrt((1.0 - g2) / (2.0 * static_cast<double>(periods) * g2)), 1e-4 * mag + 1e-12);
    out.push_back(pt);
  }
  return out;
}

std::complex<double> RateLoopModel::response(double f_hz) const noexcept {
  const double w = kTwoPi * f_hz;
  const cd e = std::polar(1.0, -w * delay_s);
  if (order == 1) return gain * wn_rad_s / cd(wn_rad_s, w) * e;
  const cd d(wn_rad_s * wn_rad_s - w * w, 2.0 * zeta * wn_rad_s * w);
  return gain * wn_rad_s * wn_rad_s / d * e;
}

double second_order_bandwidth_hz(double wn, double zeta) noexcept {
  const double a = 1.0 - 2.0 * zeta * zeta;
  return wn * std::sqrt(a + std::sqrt(a * a + 1.0)) / kTwoPi;
}

namespace {

// Order 2: q = [K, ln ωn, ln ζ, T]; order 1: q = [K, ln ωc, T].
struct Fitter {
  std::span<const FrfPoint> pts;
  int order = 2;
  Eigen::Index n() const { return order == 2 ? 4 : 3; }
  void eval(const Eigen::VectorXd& q, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    const double K = q[0], wn = std::exp(q[1]);
    const double z = order == 2 ? std::exp(q[2]) : 0.0, T = q[n() - 1];
    r.resize(static_cast<Eigen::Index>(2 * pts.size()));
    if (J) J->resize(r.size(), n());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const double w = kTwoPi * pts[i].f_hz;
      const cd E = std::polar(1.0, -w * T);
      std::array<cd, 4> d{};
      cd H;
      if (order == 2) {
        const cd D(wn * wn - w * w, 2.0 * z * wn * w);
        H = K * wn * wn / D * E;
        d = {wn * wn / D * E, H * (2.0 / wn - cd(2.0 * wn, 2.0 * z * w) / D) * wn, -H * cd(0.0, 2.0 * z * wn * w) / D,
             H * cd(0.0, -w)};
      } else {
        const cd D(wn, w);
        H = K * wn / D * E;
        d = {wn / D * E, H * (1.0 / wn - 1.0 / D) * wn, H * cd(0.0, -w), 0.0};
      }
      const cd res = (H - pts[i].h) / pts[i].sigma;
      const auto row = static_cast<Eigen::Index>(2 * i);
      r[row] = res.real();
      r[row + 1] = res.imag();
      if (!J) continue;
      for (Eigen::Index k = 0; k < n(); ++k) {
        (*J)(row, k) = d[static_cast<std::size_t>(k)].real() / pts[i].sigma;
        (*J)(row + 1, k) = d[static_cast<std::size_t>(k)].imag() / pts[i].sigma;
      }
    }
  }
  double solve(Eigen::VectorXd& q) const {
    Eigen::VectorXd r, rn;
    Eigen::MatrixXd J;
    eval(q, r, &J);
    double cost = r.squaredNorm(), lambda = 1e-3;
    for (int it = 0; it < 300; ++it) {
      const Eigen::MatrixXd A = J.transpose() * J;
      const Eigen::VectorXd g = J.transpose() * r;
      Eigen::MatrixXd Ad = A;
      for (Eigen::Index k = 0; k < n(); ++k) Ad(k, k) += lambda * std::max(A(k, k), 1e-12);
      const Eigen::VectorXd step = Ad.ldlt().solve(-g);
      Eigen::VectorXd qn = q + step;
      qn[1] = std::clamp(qn[1], -5.0, 12.0);
      if (order == 2) qn[2] = std::clamp(qn[2], -6.0, 4.0);
      eval(qn, rn, nullptr);
      const double cn = rn.squaredNorm();
      if (std::isfinite(cn) && cn < cost) {
        const double gain = cost - cn;
        q = qn;
        eval(q, r, &J);
        cost = cn;
        lambda = std::max(lambda / 3.0, 1e-9);
        if (gain < 1e-13 * (1.0 + cost) && step.norm() < 1e-10 * (1.0 + q.norm())) break;
      } else {
        lambda *= 4.0;
        if (lambda > 1e12) break;
      }
    }
    return cost;
  }
};

RateLoopModel fit_order(std::span<const FrfPoint> pts, int order) {
  const double k0 = std::abs(pts.front().h);
  // Start ωn at the measured −3 dB crossing (else the top line).
  double f3 = pts.back().f_hz;
  for (const auto& p : pts)
    if (std::abs(p.h) < k0 / std::sqrt(2.0)) {
      f3 = p.f_hz;
      break;
    }
  Fitter fit{pts, order};
  Eigen::VectorXd best;
  double best_cost = std::numeric_limits<double>::infinity();
  const std::vector<double> zetas =
      order == 2 ? std::vector<double>{0.4, 0.7, 1.0, 1.6, 3.0} : std::vector<double>{1.0};
  for (double zs : zetas)
    for (double ws : {0.7, 1.0, 1.6, 3.0}) {
      Eigen::VectorXd q = Eigen::VectorXd::Zero(fit.n());
      q[0] = k0;
      q[1] = std::log(kTwoPi * f3 * ws);
      if (order == 2) q[2] = std::log(zs);
      const double c = fit.solve(q);
      if (c < best_cost) {
        best_cost = c;
        best = q;
      }
    }
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  fit.eval(best, r, &J);
  RateLoopModel m;
  m.order = order;
  m.gain = best[0];
  m.wn_rad_s = std::exp(best[1]);
  m.zeta = order == 2 ? std::exp(best[2]) : std::numeric_limits<double>::quiet_NaN();
  m.delay_s = best[fit.n() - 1];
  m.points = pts.size();
  m.chi2 = r.squaredNorm();
  const double dof = static_cast<double>(r.size() - fit.n());
  m.chi2_reduced = dof > 0 ? m.chi2 / dof : 0.0;
  const Eigen::MatrixXd cov = (J.transpose() * J).inverse() * std::max(1.0, m.chi2_reduced);
  const auto sd = [&](Eigen::Index k) { return std::sqrt(std::max(0.0, cov(k, k))); };
  m.sigma[0] = sd(0);
  m.sigma[1] = sd(1) * m.wn_rad_s;  // ∂ωn/∂ln ωn = ωn
  m.sigma[2] = order == 2 ? sd(2) * m.zeta : std::numeric_limits<double>::quiet_NaN();
  m.sigma[3] = sd(fit.n() - 1);
  if (order == 1) {
    m.bandwidth_hz = m.wn_rad_s / kTwoPi;
    m.bandwidth_sigma_hz = m.sigma[1] / kTwoPi;
  } else {
    m.bandwidth_hz = second_order_bandwidth_hz(m.wn_rad_s, m.zeta);
    // Its σ through the gradient in (ln ωn, ln ζ).
    const double h = 1e-6;
    Eigen::Vector2d g((second_order_bandwidth_hz(m.wn_rad_s * std::exp(h), m.zeta) - m.bandwidth_hz) / h,
                      (second_order_bandwidth_hz(m.wn_rad_s, m.zeta * std::exp(h)) - m.bandwidth_hz) / h);
    m.bandwidth_sigma_hz = std::sqrt(std::max(0.0, g.dot(cov.block<2, 2>(1, 1) * g)));
  }
  return m;
}

}  // namespace

imucal::Result<RateLoopModel> fit_rate_loop(std::span<const FrfPoint> all, double min_coherence, int order) {
  using imucal::Errc;
  std::vector<FrfPoint> pts;
  for (const auto& p : all)
    if (p.coherence >= min_coherence && std::isfinite(std::abs(p.h)) && p.sigma > 0.0) pts.push_back(p);
  if (pts.size() < 5)
    return imucal::fail(Errc::invalid_data, fmt::format("fit_rate_loop: {} of {} lines have coherence >= {:g} (need 5)",
                                                        pts.size(), all.size(), min_coherence));
  std::sort(pts.begin(), pts.end(), [](const FrfPoint& a, const FrfPoint& b) { return a.f_hz < b.f_hz; });
  RateLoopModel m;
  if (order == 1 || order == 2) {
    m = fit_order(pts, order);
  } else {
    const RateLoopModel m2 = fit_order(pts, 2), m1 = fit_order(pts, 1);
    // The second pole must earn its parameter (F-test at about 95 %) and be determined:
    // an overdamped ζ with a loose ωn is a far real pole the delay already stands for.
    const double dof2 = static_cast<double>(2 * pts.size() - 4);
    const bool second =
        m2.zeta < 1.5 && m2.sigma[1] < 0.1 * m2.wn_rad_s && (m1.chi2 - m2.chi2) / (m2.chi2 / dof2) > 4.0;
    m = second ? m2 : m1;
  }
  if (!std::isfinite(m.bandwidth_hz) || !std::isfinite(m.delay_s))
    return imucal::fail(Errc::invalid_data, "fit_rate_loop: the fit did not converge");
  return m;
}

double peak_accel(std::span<const double> rate, double sample_rate_hz, double drop) {
  if (rate.size() < 2) return 0.0;
  std::vector<double> d;
  d.reserve(rate.size() - 1);
  for (std::size_t i = 1; i < rate.size(); ++i) d.push_back(std::abs(rate[i] - rate[i - 1]) * sample_rate_hz);
  const auto k = static_cast<std::size_t>(std::floor(static_cast<double>(d.size() - 1) * (1.0 - drop)));
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(k), d.end());
  return d[k];
}

double periodic_peak_accel(std::span<const double> y, double sample_rate_hz, std::size_t period_samples,
                           double f_max_hz) {
  const std::size_t periods = period_samples ? y.size() / period_samples : 0;
  if (periods == 0) return 0.0;
  std::vector<double> avg(period_samples, 0.0);
  for (std::size_t p = 0; p < periods; ++p)
    for (std::size_t i = 0; i < period_samples; ++i) avg[i] += y[p * period_samples + i] / static_cast<double>(periods);
  const double period_s = static_cast<double>(period_samples) / sample_rate_hz;
  const auto K = static_cast<std::size_t>(
      std::min(std::floor(f_max_hz * period_s), std::floor((static_cast<double>(period_samples) - 1.0) / 2.0)));
  std::vector<cd> c(K + 1);
  for (std::size_t k = 1; k <= K; ++k) {
    for (std::size_t i = 0; i < period_samples; ++i)
      c[k] += avg[i] * std::polar(1.0, -kTwoPi * static_cast<double>(k * i) / static_cast<double>(period_samples));
    // Lanczos σ factors: the truncated series would overshoot by Gibbs' 9 % where a limit
    // puts a corner into the rate.
    const double x = std::numbers::pi * static_cast<double>(k) / static_cast<double>(K + 1);
    c[k] *= 2.0 / static_cast<double>(period_samples) * std::sin(x) / x;
  }
  // d/dt of Σ Re(c_k e^{jω_k t}) on a grid 8x finer than the samples.
  double peak = 0.0;
  const std::size_t grid = 8 * period_samples;
  for (std::size_t g = 0; g < grid; ++g) {
    const double t = period_s * static_cast<double>(g) / static_cast<double>(grid);
    double a = 0.0;
    for (std::size_t k = 1; k <= K; ++k) {
      const double w = kTwoPi * static_cast<double>(k) / period_s;
      a += (c[k] * cd(0.0, w) * std::polar(1.0, w * t)).real();
    }
    peak = std::max(peak, std::abs(a));
  }
  return peak;
}

std::complex<double> sim_rate_loop_response(const ServoModelOptions& o, double f_hz, double sample_rate_hz) {
  // State x = [ω, ∫e, e_prev] in degrees, as the firmware keeps them; input r [deg/s].
  const double h = std::round(1e9 / o.control_rate_hz) * 1e-9;
  const double kp = o.rate_gains.kp, ki = o.rate_gains.ki, kd = o.rate_gains.kd;
  const double a = 1.0 / o.motor_time_constant_s + o.viscous_friction_per_s;
  const double b = o.no_load_rate_deg_s / o.motor_time_constant_s;
  // The plant's explicit Euler steps of at most 0.25 ms within one control period.
  double phi = 1.0, gam = 0.0;
  for (double left = h; left > 1e-12;) {
    const double hs = std::min(250e-6, left);
    gam = (1.0 - hs * a) * gam + hs * b;
    phi *= 1.0 - hs * a;
    left -= hs;
  }
  // One control step: e = r − ω; I += e·h; d = (kp e + ki I + kd (e − e_prev)/h)/1000.
  Eigen::Matrix3d A;
  Eigen::Vector3d B;
  const auto step = [&](const Eigen::Vector3d& x, double r) {
    const double e = r - x[0];
    const double I = x[1] + e * h;
    const double d = (kp * e + ki * I + kd * (e - x[2]) / h) / 1000.0;
    return Eigen::Vector3d(phi * x[0] + gam * d, I, e);
  };
  for (int k = 0; k < 3; ++k) A.col(k) = step(Eigen::Vector3d::Unit(k), 0.0);
  B = step(Eigen::Vector3d::Zero(), 1.0);
  // Lifted over one sample period. The gateway hands the servo the sample's reference
  // and then runs the control steps since the previous sample up to this one, so the
  // reference drives all M of them and the echoed sample is the last: its rate is
  // read after M − 1 steps of it (the sim's reference acts (M − 1) control periods
  // before the sample that echoes it).
  const int M = std::max(1, static_cast<int>(std::lround(o.control_rate_hz / sample_rate_hz)));
  Eigen::Matrix3d AM = Eigen::Matrix3d::Identity(), A_read = Eigen::Matrix3d::Identity();
  Eigen::Vector3d BM = Eigen::Vector3d::Zero(), B_read = Eigen::Vector3d::Zero();
  for (int i = 0; i < M; ++i) {
    if (i == M - 1) {
      A_read = AM;
      B_read = BM;
    }
    BM = A * BM + B;
    AM = A * AM;
  }
  const cd z = std::polar(1.0, kTwoPi * f_hz / sample_rate_hz);
  const Eigen::Matrix3cd Z = z * Eigen::Matrix3cd::Identity() - AM.cast<cd>();
  const Eigen::Vector3cd x = Z.partialPivLu().solve(BM.cast<cd>());  // block-start state per unit input
  return (A_read.cast<cd>() * x)(0) + B_read(0);
}

namespace {

double wrap_pi(double a) {
  double r = std::fmod(a + std::numbers::pi, 2.0 * std::numbers::pi);
  if (r < 0) r += 2.0 * std::numbers::pi;
  return r - std::numbers::pi;
}

// Consecutive flagged SEQ samples of one axis and one kind become one issue.
struct RunOfSamples {
  std::size_t first = 0, last = 0, line = 0;
  double worst = 0.0;
  bool open = false;
};

}  // namespace

std::vector<ProfileIssue> check_profile(const Profile& p, const ServoCapability& cx, const ServoCapability& cy) {
  std::vector<ProfileIssue> out;
  const auto add = [&](std::size_t row, std::size_t line, char axis, std::string what) {
    for (const auto& i : out)
      if (i.row == row && i.axis == axis && i.what == what) return;
    out.push_back({row, line, axis, std::move(what)});
  };
  const auto accel_text = [](double a) { return fmt::format("{:.0f} deg/s^2", a * kRadToDeg); };
  const auto rate_text = [](double w) { return fmt::format("{:.1f} deg/s", w * kRadToDeg); };
  for (int ai = 0; ai < 2; ++ai) {
    const char axis = ai == 0 ? 'x' : 'y';
    const ServoCapability& c = ai == 0 ? cx : cy;
    if (p.kind == ProfileKind::periodic) {
      double prev_rate = 0.0;
      std::optional<double> prev_angle;
      const std::size_t n = p.rows.size();
      const std::size_t steps = p.repeat > 1 ? n + 1 : n;  // + the wrap to row 1 of the next pass
      for (std::size_t k = 0; k < steps; ++k) {
        const PeriodicRow& r = p.rows[k % n];
        const ServoCommand& cmd = ai == 0 ? r.command.x : r.command.y;
        const std::size_t row = k % n + 1;
        const double T = r.duration_s;
        switch (cmd.mode) {
          case ControlMode::rate: {
            const double w = cmd.value, dw = std::abs(w - prev_rate);
            if (std::abs(w) > c.rate_limit_rad_s)
              add(row, r.line, axis,
                  fmt::format("rate {} exceeds the rate limit of {}", rate_text(std::abs(w)),
                              rate_text(c.rate_limit_rad_s)));
            if (dw / T > c.accel_limit_rad_s2)
              add(row, r.line, axis,
                  fmt::format("ramp {} ({} in {:g} s) exceeds the acceleration limit of {}", accel_text(dw / T),
                              rate_text(dw), T, accel_text(c.accel_limit_rad_s2)));
            if (dw > 1e-9 && 0.5 / T > c.bandwidth_hz)
              add(row, r.line, axis,
                  fmt::format(
                      "a rate change held {:g} s asks for {:.1f} Hz, above the rate loop's bandwidth of {:.1f} Hz", T,
                      0.5 / T, c.bandwidth_hz));
            prev_rate = w;
            prev_angle.reset();
            break;
          }
          case ControlMode::angle: {
            if (prev_angle) {
              const double d = std::abs(wrap_pi(cmd.value - *prev_angle));
              const double t_min = 2.0 * std::sqrt(d / c.accel_limit_rad_s2);
              if (d / T > c.rate_limit_rad_s)
                add(row, r.line, axis,
                    fmt::format("move of {:.1f} deg in {:g} s needs {}, above the rate limit of {}", d * kRadToDeg, T,
                                rate_text(d / T), rate_text(c.rate_limit_rad_s)));
              if (t_min > T)
                add(row, r.line, axis,
                    fmt::format("move of {:.1f} deg takes at least {:.3f} s at the acceleration limit of {}, the row "
                                "lasts {:g} s",
                                d * kRadToDeg, t_min, accel_text(c.accel_limit_rad_s2), T));
            }
            prev_angle = cmd.value;
            prev_rate = 0.0;
            break;
          }
          default:
            prev_rate = 0.0;
            prev_angle.reset();
            break;
        }
      }
      continue;
    }
    // SEQ_*: samples held 1/rate_hz each.
    const double dt = 1.0 / p.rate_hz;
    RunOfSamples ramp, fast;
    const auto flush = [&](RunOfSamples& run, const std::string& what) {
      if (!run.open) return;
      add(run.first, run.line, axis,
          run.first == run.last ? what : fmt::format("samples {}..{}: {}", run.first, run.last, what));
      run = {};
    };
    const auto mark = [](RunOfSamples& run, std::size_t row, std::size_t line, double v) {
      if (!run.open) run = {row, row, line, v, true};
      run.last = row;
      run.worst = std::max(run.worst, v);
    };
    const auto ramp_text = [&](const RunOfSamples& r) {
      return fmt::format("ramp up to {} exceeds the acceleration limit of {}", accel_text(r.worst),
                         accel_text(c.accel_limit_rad_s2));
    };
    const auto fast_text = [&](const RunOfSamples& r) {
      return fmt::format("rate up to {} exceeds the rate limit of {}", rate_text(r.worst),
                         rate_text(c.rate_limit_rad_s));
    };
    double prev_rate = 0.0;
    for (std::size_t k = 0; k < p.samples.size(); ++k) {
      const double v = p.samples[k][static_cast<std::size_t>(ai)];
      const std::size_t line = k < p.sample_lines.size() ? p.sample_lines[k] : 0;
      double w = v;
      if (p.kind == ProfileKind::seq_angle)
        w = k == 0 ? 0.0 : wrap_pi(v - p.samples[k - 1][static_cast<std::size_t>(ai)]) / dt;
      // The servo is brought to the first sample (and, for angles, the first rate) before
      // the sequence: only the steps within it are ramps.
      const bool first = k == 0 || (p.kind == ProfileKind::seq_angle && k == 1);
      const double a = first ? 0.0 : std::abs(w - prev_rate) / dt;
      prev_rate = w;
      if (a > c.accel_limit_rad_s2)
        mark(ramp, k + 1, line, a);
      else if (ramp.open)
        flush(ramp, ramp_text(ramp));
      if (std::abs(w) > c.rate_limit_rad_s)
        mark(fast, k + 1, line, std::abs(w));
      else if (fast.open)
        flush(fast, fast_text(fast));
    }
    if (ramp.open) flush(ramp, ramp_text(ramp));
    if (fast.open) flush(fast, fast_text(fast));
  }
  std::stable_sort(out.begin(), out.end(), [](const ProfileIssue& a, const ProfileIssue& b) { return a.row < b.row; });
  return out;
}

}  // namespace gimbal
