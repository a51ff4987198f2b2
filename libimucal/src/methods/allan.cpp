// Overlapping Allan deviation and the IEEE 952 noise terms (allan.hpp).

#include <fmt/format.h>
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <imucal/allan.hpp>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>

namespace imucal {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kFlickerFactor = 2.0 * 0.69314718055994531 / kPi;  // 2 ln2/π: σ² floor per B²
constexpr int kTerms = 4;                                           // Q, N, B, K
}  // namespace

std::string AllanOptions::validate() const {
  if (points_per_decade < 1 || points_per_decade > 100) return "points_per_decade must be in [1, 100]";
  if (!(max_tau_fraction > 0 && max_tau_fraction <= 0.5)) return "max_tau_fraction must be in (0, 0.5]";
  return {};
}

AllanCurve allan_deviation(std::span<const double> x, double rate_hz, const AllanOptions& o) {
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) throw std::invalid_argument("allan_deviation: rate_hz must be > 0");
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("allan_deviation: " + err);
  AllanCurve c;
  const std::size_t n = x.size();
  if (n < 8) return c;
  const double tau0 = 1.0 / rate_hz;
  double mean = 0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(n);
  // θ_k = τ0·Σ_{i<k}(x_i − mean): the mean cancels in the second differences, and
  // removing it keeps θ small for raw counts.
  std::vector<double> theta(n + 1, 0.0);
  for (std::size_t i = 0; i < n; ++i) theta[i + 1] = theta[i] + (x[i] - mean) * tau0;
  const auto m_max = std::max<std::size_t>(1, static_cast<std::size_t>(o.max_tau_fraction * static_cast<double>(n)));
  std::size_t last = 0;
  for (int j = 0;; ++j) {
    const auto m = static_cast<std::size_t>(std::llround(std::pow(10.0, static_cast<double>(j) / o.points_per_decade)));
    if (m > m_max || 2 * m > n) break;
    if (m == last) continue;
    last = m;
    const std::size_t terms = n + 1 - 2 * m;
    double s = 0;
    for (std::size_t k = 0; k < terms; ++k) {
      const double d = theta[k + 2 * m] - 2 * theta[k + m] + theta[k];
      s += d * d;
    }
    const double tau = static_cast<double>(m) * tau0;
    c.tau_s.push_back(tau);
    c.adev.push_back(std::sqrt(s / (2.0 * tau * tau * static_cast<double>(terms))));
    const double clusters = static_cast<double>(n) / static_cast<double>(m);
    c.rel_err.push_back(1.0 / std::sqrt(2.0 * std::max(clusters - 1.0, 1.0)));
  }
  return c;
}

double NoiseTerms::adev(double tau) const {
  const double q = quantisation.value, w = white.value, b = bias_instability.value, k = random_walk.value;
  return std::sqrt(3 * q * q / (tau * tau) + w * w / tau + kFlickerFactor * b * b + k * k * tau / 3);
}

namespace {

double basis(int term, double tau) {
  switch (term) {
    case 0:
      return 3.0 / (tau * tau);
    case 1:
      return 1.0 / tau;
    case 2:
      return kFlickerFactor;
    default:
      return tau / 3.0;
  }
}

NoiseTerm term_of(double c, double var) {
  NoiseTerm t;
  if (c <= 0) return t;
  const double sd = std::sqrt(std::max(var, 0.0));
  t.value = std::sqrt(c);
  t.ci95_low = std::sqrt(std::max(c - 1.96 * sd, 0.0));
  t.ci95_high = std::sqrt(c + 1.96 * sd);
  return t;
}

}  // namespace

NoiseTerms fit_noise_terms(const AllanCurve& curve, const AllanOptions& o) {
  NoiseTerms out;
  const auto n = static_cast<Eigen::Index>(curve.tau_s.size());
  if (n < 2) return out;
  // Rows: basis/σ² weighted by 1/(2δ); target 1·weight.
  Eigen::MatrixXd A(n, kTerms);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double s2 = curve.adev[i] * curve.adev[i];
    const double w = 1.0 / (2.0 * curve.rel_err[i]);
    if (!(s2 > 0)) {
      A.row(i).setZero();
      y[i] = 0;
      continue;
    }
    for (int j = 0; j < kTerms; ++j) A(i, j) = w * basis(j, curve.tau_s[i]) / s2;
    y[i] = w;
  }
  // Column scaling: the terms differ by orders of magnitude.
  Eigen::VectorXd scale(kTerms);
  for (int j = 0; j < kTerms; ++j) scale[j] = A.col(j).norm() > 0 ? 1.0 / A.col(j).norm() : 1.0;
  const Eigen::MatrixXd As = A * scale.asDiagonal();
  double best_cost = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_c = Eigen::VectorXd::Zero(kTerms);
  Eigen::MatrixXd best_cov = Eigen::MatrixXd::Zero(kTerms, kTerms);
  for (int mask = 1; mask < (1 << kTerms); ++mask) {
    if (!o.fit_quantisation && (mask & 1)) continue;
    std::vector<int> cols;
    for (int j = 0; j < kTerms; ++j)
      if (mask & (1 << j)) cols.push_back(j);
    if (static_cast<Eigen::Index>(cols.size()) > n) continue;
    Eigen::MatrixXd S(n, static_cast<Eigen::Index>(cols.size()));
    for (std::size_t q = 0; q < cols.size(); ++q) S.col(static_cast<Eigen::Index>(q)) = As.col(cols[q]);
    const Eigen::MatrixXd StS = S.transpose() * S;
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(StS);
    if (ldlt.info() != Eigen::Success || ldlt.rcond() < 1e-13) continue;
    const Eigen::VectorXd cs = ldlt.solve(S.transpose() * y);
    if ((cs.array() < 0).any()) continue;
    const double cost = (S * cs - y).squaredNorm();
    if (cost < best_cost) {
      best_cost = cost;
      best_c.setZero();
      best_cov.setZero();
      const Eigen::MatrixXd inv = ldlt.solve(Eigen::MatrixXd::Identity(StS.rows(), StS.cols()));
      for (std::size_t a = 0; a < cols.size(); ++a) {
        best_c[cols[a]] = cs[static_cast<Eigen::Index>(a)] * scale[cols[a]];
        for (std::size_t b = 0; b < cols.size(); ++b)
          best_cov(cols[a], cols[b]) =
              inv(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)) * scale[cols[a]] * scale[cols[b]];
      }
    }
  }
  if (!std::isfinite(best_cost)) return out;
  // Overlapping estimates at neighbouring τ share most of their clusters: count one
  // independent point per decade (Monte Carlo: 95 % intervals then cover K ≈ 95 %
  // of the time, and are conservative for N and B).
  const double inflation = std::max(1.0, static_cast<double>(o.points_per_decade));
  out.quantisation = term_of(best_c[0], inflation * best_cov(0, 0));
  out.white = term_of(best_c[1], inflation * best_cov(1, 1));
  out.bias_instability = term_of(best_c[2], inflation * best_cov(2, 2));
  out.random_walk = term_of(best_c[3], inflation * best_cov(3, 3));
  double s = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double r = out.adev(curve.tau_s[i]) / curve.adev[i] - 1;
    s += r * r;
  }
  out.fit_rms_rel = std::sqrt(s / static_cast<double>(n));
  return out;
}

NoiseCharacterisation characterise_noise(const std::vector<Eigen::Vector3d>& samples, double rate_hz,
                                         const AllanOptions& o) {
  NoiseCharacterisation c;
  c.rate_hz = rate_hz;
  c.samples = samples.size();
  c.duration_s = static_cast<double>(samples.size()) / rate_hz;
  std::vector<double> x(samples.size());
  for (int a = 0; a < 3; ++a) {
    double mean = 0;
    for (std::size_t i = 0; i < samples.size(); ++i) mean += x[i] = samples[i][a];
    c.axes[a].mean = samples.empty() ? 0 : mean / static_cast<double>(samples.size());
    c.axes[a].curve = allan_deviation(x, rate_hz, o);
    c.axes[a].terms = fit_noise_terms(c.axes[a].curve, o);
  }
  return c;
}

std::string NoiseCharacterisation::json(bool with_curves) const {
  using Json = nlohmann::ordered_json;
  Json j;
  j["unit"] = unit;
  j["rate_hz"] = rate_hz;
  j["duration_s"] = duration_s;
  j["samples"] = samples;
  j["model"] = "adev^2 = 3Q^2/tau^2 + N^2/tau + (2ln2/pi) B^2 + K^2 tau/3";
  const auto put = [&](const char* key, const char* unit_suffix, auto get) {
    Json v = Json::array(), lo = Json::array(), hi = Json::array();
    for (const auto& ax : axes) {
      const NoiseTerm& t = get(ax.terms);
      v.push_back(t.value);
      lo.push_back(t.ci95_low);
      hi.push_back(t.ci95_high);
    }
    Json e;
    e["unit"] = unit + unit_suffix;
    e["value"] = v;
    e["ci95_low"] = lo;
    e["ci95_high"] = hi;
    j[key] = e;
  };
  put("noise_density", "/sqrt(Hz)", [](const NoiseTerms& t) -> const NoiseTerm& { return t.white; });
  put("bias_instability", "", [](const NoiseTerms& t) -> const NoiseTerm& { return t.bias_instability; });
  put("bias_random_walk", "*sqrt(Hz)", [](const NoiseTerms& t) -> const NoiseTerm& { return t.random_walk; });
  put("quantisation", "*s", [](const NoiseTerms& t) -> const NoiseTerm& { return t.quantisation; });
  Json mean = Json::array();
  for (const auto& ax : axes) mean.push_back(ax.mean);
  j["mean"] = mean;
  if (with_curves) {
    Json curves;
    if (!axes[0].curve.tau_s.empty()) curves["tau_s"] = axes[0].curve.tau_s;
    const char* names[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a) curves[names[a]] = axes[a].curve.adev;
    curves["rel_err"] = axes[0].curve.rel_err;
    j["adev"] = curves;
  }
  return j.dump();
}

std::string NoiseCharacterisation::brief() const {
  std::string s =
      fmt::format("noise {}: {} samples, {:.0f} s at {:.1f} Hz ({})", sensor, samples, duration_s, rate_hz, unit);
  const char names[3] = {'x', 'y', 'z'};
  for (int a = 0; a < 3; ++a) {
    const auto& t = axes[a].terms;
    s += fmt::format("\n  {}: N {:.4g} /sqrt(Hz), B {:.4g}, K {:.4g} *sqrt(Hz), Q {:.3g} *s (fit rms {:.1f} %)",
                     names[a], t.white.value, t.bias_instability.value, t.random_walk.value, t.quantisation.value,
                     100 * t.fit_rms_rel);
  }
  return s;
}

std::string NoiseCharacterisation::full() const {
  std::string s = brief() + "\n\n";
  const char names[3] = {'x', 'y', 'z'};
  s += "term                 axis  value         95% interval\n";
  for (int a = 0; a < 3; ++a) {
    const auto& t = axes[a].terms;
    const auto row = [&](const char* name, const NoiseTerm& v) {
      s += fmt::format("{:20} {}     {:<12.5g}  [{:.5g}, {:.5g}]\n", name, names[a], v.value, v.ci95_low, v.ci95_high);
    };
    row("noise density N", t.white);
    row("bias instability B", t.bias_instability);
    row("bias random walk K", t.random_walk);
    row("quantisation Q", t.quantisation);
  }
  s += fmt::format("\n{:>12} {:>13} {:>13} {:>13} {:>8}\n", "tau_s", "adev_x", "adev_y", "adev_z", "rel_err");
  for (std::size_t i = 0; i < axes[0].curve.tau_s.size(); ++i)
    s += fmt::format("{:12.5g} {:13.5g} {:13.5g} {:13.5g} {:8.4f}\n", axes[0].curve.tau_s[i], axes[0].curve.adev[i],
                     axes[1].curve.adev.size() > i ? axes[1].curve.adev[i] : 0.0,
                     axes[2].curve.adev.size() > i ? axes[2].curve.adev[i] : 0.0, axes[0].curve.rel_err[i]);
  return s;
}

std::vector<double> synthetic_noise(const NoiseTruth& t, double rate_hz, std::size_t n, std::uint64_t seed) {
  if (!(rate_hz > 0)) throw std::invalid_argument("synthetic_noise: rate_hz must be > 0");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double tau0 = 1.0 / rate_hz;
  // Flicker from Gauss–Markov processes: one-sided PSD Σ 4s²T_j/(1+(2πfT_j)²) ≈ s²/(f·ln r)
  // for T_j spaced by r; IEEE 952's (two-sided) S(f) = B²/(2πf) needs s² = B²·ln r/π.
  // The band starts at T = τ0/2 (corner near Nyquist): the ADEV then follows the
  // flat IEEE model down to τ0 (a start at τ0 leaves a 3 % deficit there, which a
  // fit reads as less white noise).
  constexpr double kRatio = 2.718281828459045;
  std::vector<double> a, drive, state;
  if (t.bias_instability > 0) {
    const double s = t.bias_instability * std::sqrt(std::log(kRatio) / kPi);
    const double t_max = 10.0 * static_cast<double>(n) * tau0;
    for (double T = 0.5 * tau0; T <= t_max; T *= kRatio) {
      const double phi = std::exp(-tau0 / T);
      a.push_back(phi);
      drive.push_back(s * std::sqrt(1 - phi * phi));
      state.push_back(s * gauss(rng));  // stationary start
    }
  }
  const double white_sd = t.white * std::sqrt(rate_hz);
  const double walk_sd = t.random_walk * std::sqrt(tau0);
  double walk = 0;
  std::vector<double> out(n);
  for (std::size_t k = 0; k < n; ++k) {
    double v = t.bias + walk;
    if (white_sd > 0) v += white_sd * gauss(rng);
    for (std::size_t j = 0; j < a.size(); ++j) {
      v += state[j];
      state[j] = a[j] * state[j] + drive[j] * gauss(rng);
    }
    if (walk_sd > 0) walk += walk_sd * gauss(rng);
    out[k] = v;
  }
  return out;
}

}  // namespace imucal
