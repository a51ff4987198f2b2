#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fmt/format.h>
#include <imucal/encoder_lut.hpp>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace imucal {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
constexpr double kDegPerRad = 180.0 / kPi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kCsvHeader = "count,correction_counts,correction_deg";
// |correction_deg − correction_counts·360/N| allowed in a CSV (hand edits of one column).
constexpr double kCsvDegTolerance = 1e-6;

double sq(double x) { return x * x; }

double rms(std::span<const double> v) {
  if (v.empty()) return 0;
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / static_cast<double>(v.size()));
}

Result<void> write_text(const std::filesystem::path& path, std::string_view text) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return fail(Errc::io_error, fmt::format("cannot open for writing: {}", std::strerror(errno)), path.string());
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  const int saved = errno;
  const bool closed = std::fclose(f) == 0;
  if (!ok || !closed)
    return fail(Errc::io_error, fmt::format("write failed: {}", std::strerror(ok ? errno : saved)), path.string());
  return {};
}

Result<std::string> read_text(const std::filesystem::path& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return fail(Errc::io_error, fmt::format("cannot open: {}", std::strerror(errno)), path.string());
  std::string out;
  std::array<char, 65536> buf;
  std::size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) out.append(buf.data(), n);
  const bool err = std::ferror(f) != 0;
  std::fclose(f);
  if (err) return fail(Errc::io_error, "read failed", path.string());
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

template <class T>
bool parse_number(std::string_view s, T& out) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

// Text for a one-line C comment or CSV metadata value.
std::string one_line(std::string_view s) {
  std::string out;
  for (char c : s) out += (c == '\n' || c == '\r') ? ' ' : c;
  for (std::size_t p; (p = out.find("*/")) != std::string::npos;) out.replace(p, 2, "* /");
  return out;
}

// Legendre polynomials P_0 … P_degree at x ∈ [-1, 1]: a near-orthogonal basis for
// least squares on uniform samples, so normal equations stay well conditioned.
void legendre(double x, int degree, double* out) {
  out[0] = 1;
  if (degree >= 1) out[1] = x;
  for (int n = 1; n < degree; ++n) out[n + 1] = ((2 * n + 1) * x * out[n] - n * out[n - 1]) / (n + 1);
}

// Least-squares polynomial (Legendre basis in x ∈ [-1,1]) fitted to y; returns the fit.
std::vector<double> fit_legendre(std::span<const double> x, std::span<const double> y, int degree) {
  const int p = degree + 1;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(p, p);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(p);
  std::vector<double> v(static_cast<std::size_t>(p));
  for (std::size_t i = 0; i < x.size(); ++i) {
    legendre(x[i], degree, v.data());
    for (int a = 0; a < p; ++a) {
      b[a] += v[a] * y[i];
      for (int c = a; c < p; ++c) A(a, c) += v[a] * v[c];
    }
  }
  A.triangularView<Eigen::StrictlyLower>() = A.transpose().triangularView<Eigen::StrictlyLower>();
  const Eigen::VectorXd coef = A.ldlt().solve(b);
  std::vector<double> fit(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    legendre(x[i], degree, v.data());
    double s = 0;
    for (int a = 0; a < p; ++a) s += coef[a] * v[a];
    fit[i] = s;
  }
  return fit;
}

double median_inplace(std::vector<double>& v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// ---------------------------------------------------------------------------------
// A run after the checks every estimator needs.
struct PreparedRun {
  std::vector<double> t;    // s
  std::vector<double> u;    // unwrapped reading, rad
  std::vector<double> phi;  // reading mod 2π, rad
  double t_mid = 0;
  double half_span_s = 0;
  double line_offset_rad = 0;  // best-fit line u ≈ offset + rate·(t − t_mid)
  double rate_rad_s = 0;
  double revolutions = 0;
  double direction = 1;  // sign of the rate
  // With a rate reference: its integral minus its best-fit line (rad), the true
  // motion's deviation from a constant rate; empty without one.
  std::vector<double> motion;
  std::string reference_label = kNoRateReference;
  double reference_ratio = 0;

  double duration_s() const { return 2 * half_span_s; }
  double line(double t_s) const { return line_offset_rad + rate_rad_s * (t_s - t_mid); }
  // The reading minus the line and the reference's motion: what the estimators model.
  double detrended(std::size_t i) const { return u[i] - line(t[i]) - (motion.empty() ? 0.0 : motion[i]); }
};

// Best-fit line y ≈ offset + slope·(t − t_mid): {offset, slope}.
std::pair<double, double> fit_line(std::span<const double> t, std::span<const double> y, double t_mid) {
  double st = 0, sy = 0, stt = 0, sty = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double dt = t[i] - t_mid;
    st += dt, sy += y[i], stt += dt * dt, sty += dt * y[i];
  }
  const double nn = static_cast<double>(t.size());
  const double den = nn * stt - st * st;
  const double slope = den > 0 ? (nn * sty - st * sy) / den : 0;
  return {(sy - slope * st) / nn, slope};
}

// Integrates the reference over the run, checks it against the readings over the
// run's whole revolutions (the readings advance exactly 2π·N between their first and
// last crossing of a multiple of 2π, whatever the encoder error), and keeps its
// deviation from a line. Its bias and the line's rate both go into that line.
Result<void> add_reference_motion(PreparedRun& r, std::span<const double> rate, const std::string& label) {
  const std::size_t n = r.t.size();
  std::vector<double> angle(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) angle[i] = angle[i - 1] + 0.5 * (rate[i] + rate[i - 1]) * (r.t[i] - r.t[i - 1]);
  if ((angle.back() - angle.front()) * r.direction < 0)
    for (double& a : angle) a = -a;
  // First and last crossing, as the seed estimator cuts revolutions.
  const double dir = r.direction;
  double target = dir > 0 ? (std::floor(r.u[0] / kTwoPi) + 1) * kTwoPi : (std::ceil(r.u[0] / kTwoPi) - 1) * kTwoPi;
  double first = kNaN, last = kNaN;
  int crossings = 0;
  for (std::size_t i = 1; i < n; ++i)
    while (dir * (r.u[i] - target) >= 0) {
      const double du = r.u[i] - r.u[i - 1];
      const double f = du != 0 ? std::clamp((target - r.u[i - 1]) / du, 0.0, 1.0) : 1.0;
      const double a = angle[i - 1] + f * (angle[i] - angle[i - 1]);
      if (crossings++ == 0) first = a;
      last = a;
      target += dir * kTwoPi;
    }
  const int whole = crossings - 1;
  if (whole < 1)
    return fail(Errc::invalid_data, "encoder run: no whole revolution to check the rate reference against");
  r.reference_ratio = dir * (last - first) / (kTwoPi * whole);
  if (!(r.reference_ratio >= 0.6 && r.reference_ratio <= 1.6))
    return fail(Errc::invalid_data,
                fmt::format("encoder run: over {} whole revolutions the rate reference {} turned {:.3f} times the "
                            "readings' angle: not the turning axis, or its scale is wrong (another range setting?)",
                            whole, label, r.reference_ratio));
  const auto [offset, slope] = fit_line(r.t, angle, r.t_mid);
  r.motion.resize(n);
  for (std::size_t i = 0; i < n; ++i) r.motion[i] = angle[i] - (offset + slope * (r.t[i] - r.t_mid));
  r.reference_label = label;
  return {};
}

Result<PreparedRun> prepare_run(std::span<const double> t_s, std::span<const double> angle_deg,
                                const EncoderLutOptions& o, const RateReference* ref = nullptr) {
  if (t_s.size() != angle_deg.size())
    throw std::invalid_argument(fmt::format("encoder run: t_s has {} samples, angle_deg {}", t_s.size(),
                                            angle_deg.size()));
  if (ref && ref->rate_rad_s.size() != t_s.size())
    throw std::invalid_argument(fmt::format("encoder run: t_s has {} samples, the rate reference {}", t_s.size(),
                                            ref->rate_rad_s.size()));
  if (const std::string why = o.validate(); !why.empty())
    throw std::invalid_argument("EncoderLutOptions: " + why);
  PreparedRun r;
  r.t.reserve(t_s.size());
  r.u.reserve(t_s.size());
  std::vector<double> ref_rate;
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    const double q = ref ? ref->rate_rad_s[i] : 0.0;
    if (std::isnan(t_s[i]) || std::isnan(angle_deg[i]) || std::isnan(q)) continue;
    if (!std::isfinite(t_s[i]) || !std::isfinite(angle_deg[i]) || !std::isfinite(q))
      return fail(Errc::invalid_data, fmt::format("encoder run: sample {} is infinite", i));
    if (ref) ref_rate.push_back(q);
    if (!r.t.empty() && !(t_s[i] > r.t.back()))
      return fail(Errc::invalid_data,
                  fmt::format("encoder run: t is not strictly increasing at sample {} (t = {} s after {} s)", i,
                              t_s[i], r.t.back()));
    r.t.push_back(t_s[i]);
    r.u.push_back(angle_deg[i] / kDegPerRad);
  }
  const std::size_t n = r.t.size();
  if (n < 16)
    return fail(Errc::invalid_data, fmt::format("encoder run: {} usable samples; a constant-rate run of at "
                                                "least {} revolutions is needed",
                                                n, o.min_revolutions));
  detail::unwrap_rad(r.u);
  r.phi.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    double p = std::fmod(r.u[i], kTwoPi);
    if (p < 0) p += kTwoPi;
    r.phi[i] = p;
  }
  r.t_mid = 0.5 * (r.t.front() + r.t.back());
  r.half_span_s = 0.5 * (r.t.back() - r.t.front());
  double st = 0, su = 0, stt = 0, stu = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dt = r.t[i] - r.t_mid;
    st += dt, su += r.u[i], stt += dt * dt, stu += dt * r.u[i];
  }
  const double nn = static_cast<double>(n);
  const double den = nn * stt - st * st;
  r.rate_rad_s = den > 0 ? (nn * stu - st * su) / den : 0;
  r.line_offset_rad = (su - r.rate_rad_s * st) / nn;
  r.direction = r.rate_rad_s < 0 ? -1 : 1;
  r.revolutions = std::abs(r.rate_rad_s) * r.duration_s() / kTwoPi;
  const double rate_deg_s = r.rate_rad_s * kDegPerRad;
  if (r.revolutions < o.min_revolutions)
    return fail(Errc::invalid_data,
                fmt::format("encoder run: {:.2f} revolutions in {:.1f} s at {:.2f} deg/s; at least {} needed "
                            "(record longer or faster)",
                            r.revolutions, r.duration_s(), rate_deg_s, o.min_revolutions));
  const double per_rev = nn / r.revolutions;
  if (per_rev < o.min_samples_per_rev)
    return fail(Errc::invalid_data,
                fmt::format("encoder run: {:.1f} samples per revolution at {:.2f} deg/s; at least {} needed "
                            "(turn slower)",
                            per_rev, rate_deg_s, o.min_samples_per_rev));
  const double rate_abs = std::abs(r.rate_rad_s);
  for (std::size_t i = 1; i < n; ++i) {
    const double dt = r.t[i] - r.t[i - 1];
    if (dt * rate_abs > kPi / 2)
      return fail(Errc::invalid_data,
                  fmt::format("encoder run: a gap of {:.3f} s at t = {:.3f} s ({:.0f} deg of rotation) breaks the "
                              "unwrapping",
                              dt, r.t[i - 1], dt * rate_abs * kDegPerRad));
  }
  // Local rate over quarter-revolution windows.
  const double window_s = 0.25 * kTwoPi / rate_abs;
  std::size_t start = 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (r.t[i] - r.t[start] < window_s && i + 1 < n) continue;
    const double local = (r.u[i] - r.u[start]) / (r.t[i] - r.t[start]);
    if (r.t[i] - r.t[start] >= 0.5 * window_s &&
        std::abs(local - r.rate_rad_s) > o.max_rate_deviation * rate_abs)
      return fail(Errc::invalid_data,
                  fmt::format("encoder run: the rate is not constant: {:.2f} deg/s between t = {:.2f} s and "
                              "{:.2f} s against a mean of {:.2f} deg/s (allowed ±{:.0f} %)",
                              local * kDegPerRad, r.t[start], r.t[i], rate_deg_s, 100 * o.max_rate_deviation));
    start = i;
  }
  if (ref)
    if (auto ok = add_reference_motion(r, ref_rate, ref->label); !ok) return std::unexpected(ok.error());
  return r;
}

// ---------------------------------------------------------------------------------
// The linear model of estimate_lut_fourier, also used to evaluate tables:
//   y(t) = spline(t) + Σ_k c_k cos kφ + s_k sin kφ
// solved by weighted normal equations. Each row has 2K harmonic entries and 4
// spline entries, so the normal matrix is accumulated from those alone.
struct FourierFit {
  std::vector<double> cos_rad, sin_rad;
  std::vector<double> residual_rad;
  double residual_rms_rad = 0;
  double robust_sigma_rad = 0;
  int iterations = 0;
  bool converged = true;
};

FourierFit fit_fourier_model(const PreparedRun& run, std::span<const double> y, int harmonics, bool taper,
                             bool robust, const EncoderLutOptions& o) {
  const std::size_t n = run.t.size();
  const int nh = 2 * harmonics;
  const double t0 = run.t.front();
  const double span = run.duration_s();
  const double knot_s = o.drift_knot_spacing_rev * kTwoPi / std::abs(run.rate_rad_s);
  const int intervals = std::max(1, static_cast<int>(std::ceil(span / knot_s - 1e-9)));
  const double h = span / intervals;
  const int p = nh + intervals + 3;
  const int local = nh + 4;

  std::vector<double> taper_w(n, 1.0);
  if (taper)
    for (std::size_t i = 0; i < n; ++i) taper_w[i] = sq(std::sin(kPi * (run.t[i] - t0) / span));

  // Row i: values into v (length `local`), returns the first spline column.
  auto row = [&](std::size_t i, double* v) {
    const double c1 = std::cos(run.phi[i]), s1 = std::sin(run.phi[i]);
    double c = c1, s = s1;
    for (int k = 0; k < harmonics; ++k) {
      v[2 * k] = c;
      v[2 * k + 1] = s;
      const double cn = c * c1 - s * s1;
      s = s * c1 + c * s1;
      c = cn;
    }
    const double x = (run.t[i] - t0) / h;
    const int seg = std::clamp(static_cast<int>(std::floor(x)), 0, intervals - 1);
    const double a = x - seg, a2 = a * a, a3 = a2 * a, b = 1 - a;
    v[nh + 0] = b * b * b / 6;
    v[nh + 1] = (3 * a3 - 6 * a2 + 4) / 6;
    v[nh + 2] = (-3 * a3 + 3 * a2 + 3 * a + 1) / 6;
    v[nh + 3] = a3 / 6;
    return nh + seg;
  };

  FourierFit fit;
  fit.cos_rad.assign(static_cast<std::size_t>(harmonics), 0);
  fit.sin_rad.assign(static_cast<std::size_t>(harmonics), 0);
  fit.residual_rad.assign(n, 0);
  std::vector<double> w = taper_w;
  std::vector<double> v(static_cast<std::size_t>(local));
  std::array<int, 256> idx{};
  Eigen::VectorXd coef = Eigen::VectorXd::Zero(p);
  const int max_iter = robust ? o.irls_max_iterations : 1;
  fit.converged = !robust;
  for (int iter = 0; iter < max_iter; ++iter) {
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(p, p);
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(p);
    for (std::size_t i = 0; i < n; ++i) {
      if (w[i] <= 0) continue;
      const int first = row(i, v.data());
      for (int a = 0; a < nh; ++a) idx[a] = a;
      for (int a = 0; a < 4; ++a) idx[nh + a] = first + a;
      for (int a = 0; a < local; ++a) {
        const double wa = w[i] * v[a];
        rhs[idx[a]] += wa * y[i];
        for (int c = a; c < local; ++c) A(idx[a], idx[c]) += wa * v[c];
      }
    }
    A.triangularView<Eigen::StrictlyLower>() = A.transpose().triangularView<Eigen::StrictlyLower>();
    // A whisper of ridge keeps LDLT defined if a spline segment has (almost) no weight.
    A.diagonal().array() += 1e-12 * A.diagonal().mean();
    const Eigen::VectorXd next = A.ldlt().solve(rhs);
    const double change = nh ? (next.head(nh) - coef.head(nh)).cwiseAbs().maxCoeff() : 0.0;
    coef = next;
    fit.iterations = iter + 1;
    for (std::size_t i = 0; i < n; ++i) {
      const int first = row(i, v.data());
      double m = 0;
      for (int a = 0; a < nh; ++a) m += coef[a] * v[a];
      for (int a = 0; a < 4; ++a) m += coef[first + a] * v[nh + a];
      fit.residual_rad[i] = y[i] - m;
    }
    std::vector<double> abs_r(n);
    for (std::size_t i = 0; i < n; ++i) abs_r[i] = std::abs(fit.residual_rad[i]);
    fit.robust_sigma_rad = 1.4826 * median_inplace(abs_r);
    if (!robust) break;
    if (iter > 0 && change < o.irls_tolerance_deg / kDegPerRad) {
      fit.converged = true;
      break;
    }
    if (fit.robust_sigma_rad <= 0) {  // exact data: nothing to down-weight
      fit.converged = true;
      break;
    }
    const double c = o.huber_k * fit.robust_sigma_rad;
    for (std::size_t i = 0; i < n; ++i) {
      const double ar = std::abs(fit.residual_rad[i]);
      w[i] = taper_w[i] * (ar <= c ? 1.0 : c / ar);
    }
  }
  for (int k = 0; k < harmonics; ++k) {
    fit.cos_rad[static_cast<std::size_t>(k)] = coef[2 * k];
    fit.sin_rad[static_cast<std::size_t>(k)] = coef[2 * k + 1];
  }
  fit.residual_rms_rad = rms(fit.residual_rad);
  return fit;
}

std::vector<HarmonicEstimate> to_harmonics(const FourierFit& f) {
  std::vector<HarmonicEstimate> out;
  for (std::size_t k = 0; k < f.cos_rad.size(); ++k)
    out.push_back({static_cast<int>(k) + 1, f.cos_rad[k] * kDegPerRad, f.sin_rad[k] * kDegPerRad});
  return out;
}

double pearson(std::span<const double> a, std::span<const double> b) {
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(a.begin(), a.end(), 0.0) / n;
  const double mb = std::accumulate(b.begin(), b.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += sq(a[i] - ma);
    sbb += sq(b[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

}  // namespace

// ---------------------------------------------------------------------------------
std::string_view to_string(LutEstimator e) noexcept {
  switch (e) {
    case LutEstimator::seed: return "seed";
    case LutEstimator::fourier: return "fourier";
  }
  return "?";
}

std::optional<LutEstimator> parse_lut_estimator(std::string_view s) noexcept {
  if (s == "seed") return LutEstimator::seed;
  if (s == "fourier") return LutEstimator::fourier;
  return std::nullopt;
}

double HarmonicEstimate::amplitude_deg() const noexcept { return std::hypot(cos_deg, sin_deg); }
double HarmonicEstimate::phase_rad() const noexcept { return std::atan2(cos_deg, sin_deg); }

namespace detail {

void unwrap_rad(std::span<double> a) noexcept {
  double offset = 0;
  double prev = kNaN;
  for (double& x : a) {
    if (std::isnan(x)) continue;
    if (!std::isnan(prev)) {
      const double d = x + offset - prev;
      offset -= kTwoPi * std::round(d / kTwoPi);
    }
    x += offset;
    prev = x;
  }
}

std::uint16_t crc16_ccitt(std::span<const std::uint8_t> bytes) noexcept {
  std::uint16_t crc = 0xFFFF;
  for (std::uint8_t b : bytes) {
    crc ^= static_cast<std::uint16_t>(b << 8);
    for (int i = 0; i < 8; ++i)
      crc = static_cast<std::uint16_t>((crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1);
  }
  return crc;
}

}  // namespace detail

// ---------------------------------------------------------------------------------
EncoderLut::EncoderLut() : EncoderLut(std::vector<double>(kEncoderCountsPerRev, 0.0)) {}

EncoderLut::EncoderLut(std::vector<double> correction_counts, EncoderLutProvenance provenance)
    : correction_counts_(std::move(correction_counts)), provenance_(std::move(provenance)) {
  if (correction_counts_.size() < 8 || correction_counts_.size() > 65536)
    throw std::invalid_argument(
        fmt::format("EncoderLut: {} entries; 8 … 65536 expected", correction_counts_.size()));
  quantised_.resize(correction_counts_.size());
  for (std::size_t i = 0; i < correction_counts_.size(); ++i) {
    const double e = correction_counts_[i];
    if (!std::isfinite(e) || std::abs(e) > 32767)
      throw std::invalid_argument(fmt::format("EncoderLut: entry {} = {} counts is not a finite int16", i, e));
    quantised_[i] = static_cast<std::int16_t>(std::lround(e));
  }
}

bool EncoderLut::is_identity() const noexcept {
  return std::all_of(correction_counts_.begin(), correction_counts_.end(), [](double e) { return e == 0; });
}

double EncoderLut::correct_counts(std::int32_t reading) const noexcept {
  const std::int64_t n = counts_per_rev();
  const std::int64_t i = ((static_cast<std::int64_t>(reading) % n) + n) % n;
  return static_cast<double>(reading) - correction_counts_[static_cast<std::size_t>(i)];
}

std::int32_t EncoderLut::correct_counts_firmware(std::int32_t reading) const noexcept {
  const std::int64_t n = counts_per_rev();
  const std::int64_t i = ((static_cast<std::int64_t>(reading) % n) + n) % n;
  return static_cast<std::int32_t>(reading - quantised_[static_cast<std::size_t>(i)]);
}

double EncoderLut::error_deg(double reading_deg) const noexcept {
  if (!std::isfinite(reading_deg)) return kNaN;
  const double x = reading_deg / deg_per_count();
  const double fl = std::floor(x);
  const double frac = x - fl;
  const double n = counts_per_rev();
  const auto i = static_cast<std::size_t>(fl - n * std::floor(fl / n));
  const std::size_t j = i + 1 == correction_counts_.size() ? 0 : i + 1;
  const std::size_t ii = std::min(i, correction_counts_.size() - 1);  // guards fl/n rounding
  return ((1 - frac) * correction_counts_[ii] + frac * correction_counts_[j]) * deg_per_count();
}

double EncoderLut::error_slope(double reading_deg) const noexcept {
  if (!std::isfinite(reading_deg)) return kNaN;
  const double fl = std::floor(reading_deg / deg_per_count());
  const double n = counts_per_rev();
  const auto i = std::min(static_cast<std::size_t>(fl - n * std::floor(fl / n)), correction_counts_.size() - 1);
  const std::size_t j = i + 1 == correction_counts_.size() ? 0 : i + 1;
  return correction_counts_[j] - correction_counts_[i];
}

std::vector<HarmonicEstimate> EncoderLut::harmonics(int max_order) const {
  const int n = counts_per_rev();
  if (max_order < 1 || max_order >= n / 2)
    throw std::invalid_argument(fmt::format("EncoderLut::harmonics: order {} outside 1 … {}", max_order, n / 2 - 1));
  std::vector<HarmonicEstimate> out;
  for (int k = 1; k <= max_order; ++k) {
    double c = 0, s = 0;
    for (int j = 0; j < n; ++j) {
      const double a = kTwoPi * static_cast<double>((static_cast<long>(k) * j) % n) / n;
      c += correction_counts_[static_cast<std::size_t>(j)] * std::cos(a);
      s += correction_counts_[static_cast<std::size_t>(j)] * std::sin(a);
    }
    out.push_back({k, 2.0 / n * c * deg_per_count(), 2.0 / n * s * deg_per_count()});
  }
  return out;
}

double EncoderLut::peak_to_peak_deg() const noexcept {
  const auto [lo, hi] = std::minmax_element(correction_counts_.begin(), correction_counts_.end());
  return (*hi - *lo) * deg_per_count();
}

std::uint16_t EncoderLut::crc16() const noexcept {
  std::vector<std::uint8_t> bytes;
  bytes.reserve(2 * quantised_.size());
  for (std::int16_t q : quantised_) {
    const auto u = static_cast<std::uint16_t>(q);
    bytes.push_back(static_cast<std::uint8_t>(u >> 8));
    bytes.push_back(static_cast<std::uint8_t>(u & 0xFF));
  }
  return detail::crc16_ccitt(bytes);
}

void apply_lut_to_angles(std::span<double> angle_deg, const EncoderLut& lut) {
  for (double& a : angle_deg)
    if (!std::isnan(a)) a = lut.correct_deg(a);
}

// ---------------------------------------------------------------------------------
// Rate reference
std::optional<double> datasheet_gyro_scale_rad_s(std::string_view sensor) noexcept {
  if (sensor == "gyr1") return 8.75e-3 / kDegPerRad;  // L3G4200D at ±250 dps: 8.75 mdps/LSB
  if (sensor == "gyr2") return 1.0 / 131.0 / kDegPerRad;  // MPU-6050 at ±250 °/s: 131 LSB/(°/s)
  return std::nullopt;
}

Result<RateReference> gyro_rate_reference(std::span<const double> gx, std::span<const double> gy,
                                          std::span<const double> gz, std::span<const double> other_axis_deg,
                                          double scale, std::string label, double max_other_motion_deg,
                                          double saturation_counts) {
  const std::size_t n = gx.size();
  if (gy.size() != n || gz.size() != n || other_axis_deg.size() != n)
    throw std::invalid_argument(fmt::format("gyro_rate_reference: columns of {}, {}, {} and {} samples", n, gy.size(),
                                            gz.size(), other_axis_deg.size()));
  // The other servo must hold still: while it turns, the rotation axis of this one
  // moves in the IMU, and a projection on one direction mixes the two rates.
  std::vector<double> other;
  for (double a : other_axis_deg)
    if (std::isfinite(a)) other.push_back(a / kDegPerRad);
  detail::unwrap_rad(other);
  if (!other.empty()) {
    const auto [lo, hi] = std::minmax_element(other.begin(), other.end());
    const double span_deg = (*hi - *lo) * kDegPerRad;
    if (span_deg > max_other_motion_deg)
      return fail(Errc::invalid_data,
                  fmt::format("{}: the other axis moves {:.1f} deg during the run (more than {} deg): its rotation "
                              "mixes into the gyro's; record one axis at a time for a gyro reference",
                              label, span_deg, max_other_motion_deg));
  }
  RateReference ref;
  ref.label = std::move(label);
  ref.rate_rad_s.assign(n, kNaN);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::size_t used = 0;
  auto usable = [&](std::size_t i) {
    for (double v : {gx[i], gy[i], gz[i]})
      if (!std::isfinite(v) || std::abs(v) >= saturation_counts) return false;
    return true;
  };
  for (std::size_t i = 0; i < n; ++i)
    if (usable(i)) {
      mean += Eigen::Vector3d(gx[i], gy[i], gz[i]);
      ++used;
    }
  if (used == 0 || mean.norm() == 0)
    return fail(Errc::invalid_data, fmt::format("{}: no unsaturated gyro sample that turns", ref.label));
  const Eigen::Vector3d axis = mean.normalized();
  for (std::size_t i = 0; i < n; ++i)
    if (usable(i)) ref.rate_rad_s[i] = scale * axis.dot(Eigen::Vector3d(gx[i], gy[i], gz[i]));
  return ref;
}

// ---------------------------------------------------------------------------------
// CSV
std::string format_lut_csv(const EncoderLut& lut) {
  const auto& pv = lut.provenance();
  std::string out = fmt::format("# format: {}\n# counts_per_rev: {}\n", kEncoderLutFormat, lut.counts_per_rev());
  if (!pv.source_run.empty()) out += fmt::format("# source_run: {}\n", one_line(pv.source_run));
  if (!pv.axis.empty()) out += fmt::format("# axis: {}\n", one_line(pv.axis));
  if (!pv.estimator.empty()) out += fmt::format("# estimator: {}\n", one_line(pv.estimator));
  if (!pv.rate_reference.empty()) out += fmt::format("# rate_reference: {}\n", one_line(pv.rate_reference));
  out += fmt::format("# crc16: 0x{:04X}\n", lut.crc16());
  out += kCsvHeader;
  out += '\n';
  const auto e = lut.correction_counts();
  for (std::size_t i = 0; i < e.size(); ++i)
    out += fmt::format("{},{},{}\n", i, e[i], e[i] * lut.deg_per_count());
  return out;
}

Result<void> write_lut_csv(const std::filesystem::path& path, const EncoderLut& lut) {
  return write_text(path, format_lut_csv(lut));
}

Result<EncoderLut> parse_lut_csv(std::string_view text, std::string_view name_view, int expected) {
  const std::string name(name_view);
  EncoderLutProvenance pv;
  std::optional<int> meta_counts;
  std::optional<unsigned> meta_crc;
  std::vector<double> values;
  bool header_seen = false;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view raw = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    const std::string_view line = trim(raw);
    if (line.empty()) continue;
    if (line.front() == '#') {
      std::string_view body = trim(line.substr(1));
      const std::size_t colon = body.find(':');
      if (colon == std::string_view::npos) continue;
      const std::string_view key = trim(body.substr(0, colon));
      const std::string_view value = trim(body.substr(colon + 1));
      if (key == "format" && value != kEncoderLutFormat)
        return fail(Errc::unsupported,
                    fmt::format("format '{}' is not {}", value, kEncoderLutFormat), name, line_no);
      if (key == "counts_per_rev") {
        int c = 0;
        if (!parse_number(value, c) || c < 8 || c > 65536)
          return fail(Errc::parse_error, fmt::format("counts_per_rev '{}' is not an integer in 8 … 65536", value),
                      name, line_no);
        meta_counts = c;
      } else if (key == "crc16") {
        unsigned crc = 0;
        std::string_view hex = value;
        if (hex.starts_with("0x") || hex.starts_with("0X")) hex.remove_prefix(2);
        const auto [p, ec] = std::from_chars(hex.data(), hex.data() + hex.size(), crc, 16);
        if (ec != std::errc() || p != hex.data() + hex.size() || crc > 0xFFFF)
          return fail(Errc::parse_error, fmt::format("crc16 '{}' is not a 16-bit hex number", value), name,
                      line_no);
        meta_crc = crc;
      } else if (key == "source_run") {
        pv.source_run = value;
      } else if (key == "axis") {
        pv.axis = value;
      } else if (key == "estimator") {
        pv.estimator = value;
      } else if (key == "rate_reference") {
        pv.rate_reference = value;
      }
      continue;
    }
    if (!header_seen) {
      std::string squashed;
      for (char c : line)
        if (c != ' ' && c != '\t') squashed += c;
      if (squashed != kCsvHeader)
        return fail(Errc::parse_error, fmt::format("expected the header '{}', found '{}'", kCsvHeader, line), name,
                    line_no, 1);
      header_seen = true;
      continue;
    }
    std::array<std::string_view, 3> field;
    std::array<std::size_t, 3> col{};
    std::size_t start = 0;
    int nf = 0;
    for (std::size_t k = 0; k <= line.size(); ++k) {
      if (k == line.size() || line[k] == ',') {
        if (nf >= 3)
          return fail(Errc::parse_error, "more than 3 fields", name, line_no, k + 1);
        field[static_cast<std::size_t>(nf)] = line.substr(start, k - start);
        col[static_cast<std::size_t>(nf)] = start + 1;
        ++nf;
        start = k + 1;
      }
    }
    if (nf != 3)
      return fail(Errc::parse_error, fmt::format("{} fields; expected count,correction_counts,correction_deg", nf),
                  name, line_no);
    long count = 0;
    if (!parse_number(field[0], count))
      return fail(Errc::parse_error, fmt::format("count '{}' is not an integer", field[0]), name, line_no, col[0]);
    if (count != static_cast<long>(values.size()))
      return fail(Errc::parse_error, fmt::format("count {} out of sequence; expected {}", count, values.size()),
                  name, line_no, col[0]);
    double e = 0, e_deg = 0;
    if (!parse_number(field[1], e) || !std::isfinite(e))
      return fail(Errc::parse_error, fmt::format("correction_counts '{}' is not a finite number", field[1]), name,
                  line_no, col[1]);
    if (!parse_number(field[2], e_deg) || !std::isfinite(e_deg))
      return fail(Errc::parse_error, fmt::format("correction_deg '{}' is not a finite number", field[2]), name,
                  line_no, col[2]);
    if (std::abs(e) > 32767)
      return fail(Errc::invalid_data, fmt::format("correction {} counts does not fit an int16", e), name, line_no,
                  col[1]);
    values.push_back(e);
    // The degree column is checked once the table size (hence deg per count) is known.
    if (meta_counts) {
      const double dpc = 360.0 / *meta_counts;
      if (std::abs(e_deg - e * dpc) > kCsvDegTolerance)
        return fail(Errc::invalid_data,
                    fmt::format("correction_deg {} disagrees with correction_counts {} ({} deg)", e_deg, e, e * dpc),
                    name, line_no, col[2]);
    }
  }
  if (!header_seen) return fail(Errc::parse_error, fmt::format("no header line '{}'", kCsvHeader), name, line_no);
  const int rows = static_cast<int>(values.size());
  if (meta_counts && *meta_counts != rows)
    return fail(Errc::invalid_data, fmt::format("{} rows but counts_per_rev is {}", rows, *meta_counts), name,
                line_no);
  if (expected != 0 && rows != expected)
    return fail(Errc::invalid_data, fmt::format("{} rows; a table of {} counts expected", rows, expected), name,
                line_no);
  if (rows < 8) return fail(Errc::invalid_data, fmt::format("{} rows; at least 8 expected", rows), name, line_no);
  EncoderLut lut(std::move(values), std::move(pv));
  if (meta_crc && *meta_crc != lut.crc16())
    return fail(Errc::invalid_data,
                fmt::format("crc16 0x{:04X} in the metadata but the table's is 0x{:04X} (edited?)", *meta_crc,
                            lut.crc16()),
                name);
  return lut;
}

Result<EncoderLut> read_lut_csv(const std::filesystem::path& path, int expected) {
  auto text = read_text(path);
  if (!text) return std::unexpected(text.error());
  return parse_lut_csv(*text, path.string(), expected);
}

// ---------------------------------------------------------------------------------
// C header
std::string LutHeaderOptions::validate() const {
  if (symbol.empty()) return "symbol is empty";
  if (std::isdigit(static_cast<unsigned char>(symbol.front()))) return "symbol '" + symbol + "' starts with a digit";
  for (char c : symbol)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_'))
      return "symbol '" + symbol + "' is not a C identifier";
  return {};
}

namespace {
std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}
}  // namespace

std::string format_lut_c_header(const EncoderLut& lut, const LutHeaderOptions& options) {
  if (const std::string why = options.validate(); !why.empty())
    throw std::invalid_argument("LutHeaderOptions: " + why);
  const std::string& sym = options.symbol;
  const std::string macro = upper(sym);
  const auto& pv = lut.provenance();
  const int n = lut.counts_per_rev();
  std::string out;
  out += "/* Encoder error compensation table for the servo firmware (" + std::string(kEncoderLutFormat) + ").\n";
  out += " * Generated by libimucal from a constant-rate run; regenerate rather than edit.\n *\n";
  out += fmt::format(" * Units: encoder counts, {} per revolution (1 count = {} deg).\n", n, 360.0 / n);
  out += " * Entry c is the error of reading c, e(c) = reading - true angle. Correct with\n";
  out += fmt::format(" *   corrected = reading - {}[reading % {}_SIZE]\n", sym, macro);
  out += " * and wrap the result modulo the size if it must stay in [0, size).\n";
  out += " * The table has zero mean: the zero offset is calibrated separately.\n";
  out += fmt::format(" * Source run: {}\n", pv.source_run.empty() ? "(not given)" : one_line(pv.source_run));
  out += fmt::format(" * Axis: {}\n", pv.axis.empty() ? "(not given)" : one_line(pv.axis));
  out += fmt::format(" * Estimator: {}\n", pv.estimator.empty() ? "(not given)" : one_line(pv.estimator));
  if (!pv.rate_reference.empty()) out += fmt::format(" * Rate reference: {}\n", one_line(pv.rate_reference));
  out += fmt::format(" * Peak-to-peak: {:.4f} deg\n", lut.peak_to_peak_deg());
  out += fmt::format(" * Checksum: CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over the {} entries\n", n);
  out += fmt::format(" *   as big-endian int16 = 0x{:04X}\n */\n", lut.crc16());
  out += fmt::format("#ifndef {0}_H\n#define {0}_H\n\n#include <stdint.h>\n\n", macro);
  out += fmt::format("#define {}_SIZE {}\n#define {}_CRC16 0x{:04X}u\n\n", macro, n, macro, lut.crc16());
  out += fmt::format("static const int16_t {}[{}_SIZE] = {{\n", sym, macro);
  const auto q = lut.quantised_counts();
  for (int i = 0; i < n; i += 16) {
    out += "   ";
    for (int j = i; j < std::min(n, i + 16); ++j) out += fmt::format(" {:>3},", q[static_cast<std::size_t>(j)]);
    out += '\n';
  }
  out += fmt::format("}};\n\n#endif /* {}_H */\n", macro);
  return out;
}

Result<void> write_lut_c_header(const std::filesystem::path& path, const EncoderLut& lut,
                                const LutHeaderOptions& options) {
  return write_text(path, format_lut_c_header(lut, options));
}

Result<EncoderLut> parse_lut_c_header(std::string_view text, std::string_view name_view) {
  const std::string name(name_view);
  auto line_of = [&](std::size_t off) {
    return static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(off), '\n')) + 1;
  };
  // "#define NAME_SIZE n" and "#define NAME_CRC16 0x....u"
  auto define = [&](std::string_view suffix, std::string_view& value, std::size_t& at) {
    for (std::size_t p = text.find("#define "); p != std::string_view::npos; p = text.find("#define ", p + 1)) {
      std::size_t e = text.find('\n', p);
      if (e == std::string_view::npos) e = text.size();
      const std::string_view l = trim(text.substr(p + 8, e - p - 8));
      const std::size_t sp = l.find_first_of(" \t");
      if (sp == std::string_view::npos) continue;
      if (l.substr(0, sp).ends_with(suffix)) {
        value = trim(l.substr(sp));
        at = p;
        return true;
      }
    }
    return false;
  };
  std::string_view size_text, crc_text;
  std::size_t size_at = 0, crc_at = 0;
  if (!define("_SIZE", size_text, size_at))
    return fail(Errc::parse_error, "no '#define …_SIZE' line", name);
  if (!define("_CRC16", crc_text, crc_at))
    return fail(Errc::parse_error, "no '#define …_CRC16' line", name);
  int size = 0;
  if (!parse_number(size_text, size) || size < 8 || size > 65536)
    return fail(Errc::parse_error, fmt::format("table size '{}' is not an integer in 8 … 65536", size_text), name,
                line_of(size_at));
  std::string_view hex = crc_text;
  if (hex.starts_with("0x") || hex.starts_with("0X")) hex.remove_prefix(2);
  while (!hex.empty() && (hex.back() == 'u' || hex.back() == 'U')) hex.remove_suffix(1);
  unsigned crc = 0;
  {
    const auto [p, ec] = std::from_chars(hex.data(), hex.data() + hex.size(), crc, 16);
    if (ec != std::errc() || p != hex.data() + hex.size() || crc > 0xFFFF)
      return fail(Errc::parse_error, fmt::format("CRC '{}' is not a 16-bit hex constant", crc_text), name,
                  line_of(crc_at));
  }
  const std::size_t decl = text.find("int16_t");
  const std::size_t open = decl == std::string_view::npos ? decl : text.find('{', decl);
  if (open == std::string_view::npos) return fail(Errc::parse_error, "no 'int16_t …[] = {' table", name);
  const std::size_t close = text.find('}', open);
  if (close == std::string_view::npos)
    return fail(Errc::parse_error, "table not closed by '}'", name, line_of(open));
  std::vector<double> values;
  std::size_t p = open + 1;
  while (p < close) {
    while (p < close && (std::isspace(static_cast<unsigned char>(text[p])) || text[p] == ',')) ++p;
    if (p >= close) break;
    std::size_t e = p;
    while (e < close && !std::isspace(static_cast<unsigned char>(text[e])) && text[e] != ',') ++e;
    int v = 0;
    if (!parse_number(text.substr(p, e - p), v) || v < -32768 || v > 32767)
      return fail(Errc::parse_error, fmt::format("'{}' is not an int16 value", text.substr(p, e - p)), name,
                  line_of(p));
    values.push_back(v);
    p = e;
  }
  if (static_cast<int>(values.size()) != size)
    return fail(Errc::invalid_data, fmt::format("{} table entries but the size is {}", values.size(), size), name,
                line_of(close));
  EncoderLut lut(std::move(values));
  if (lut.crc16() != crc)
    return fail(Errc::invalid_data,
                fmt::format("CRC 0x{:04X} of the entries does not match the header's 0x{:04X}", lut.crc16(), crc),
                name, line_of(crc_at));
  return lut;
}

Result<EncoderLut> read_lut_c_header(const std::filesystem::path& path) {
  auto text = read_text(path);
  if (!text) return std::unexpected(text.error());
  return parse_lut_c_header(*text, path.string());
}

// ---------------------------------------------------------------------------------
// Estimators
std::string EncoderLutOptions::validate() const {
  if (counts_per_rev < 8 || counts_per_rev > 65536) return "counts_per_rev must be in 8 … 65536";
  if (!(min_revolutions >= 2)) return "min_revolutions must be ≥ 2";
  if (!(max_rate_deviation > 0 && max_rate_deviation < 1)) return "max_rate_deviation must be in (0, 1)";
  if (min_samples_per_rev < 8) return "min_samples_per_rev must be ≥ 8";
  if (seed_detrend_degree < 1 || seed_detrend_degree > 20) return "seed_detrend_degree must be in 1 … 20";
  if (!(seed_min_match_percent >= 0 && seed_min_match_percent <= 100))
    return "seed_min_match_percent must be in 0 … 100";
  if (seed_smooth_degree < 1 || seed_smooth_degree > 64) return "seed_smooth_degree must be in 1 … 64";
  if (seed_max_iterations < 1) return "seed_max_iterations must be ≥ 1";
  if (seed_min_kept_revolutions < 1) return "seed_min_kept_revolutions must be ≥ 1";
  if (harmonics < 1 || harmonics > std::min(64, counts_per_rev / 4))
    return fmt::format("harmonics must be in 1 … {}", std::min(64, counts_per_rev / 4));
  if (!(drift_knot_spacing_rev >= 1))
    return "drift_knot_spacing_rev must be ≥ 1 (closer knots absorb the first harmonic)";
  if (!(huber_k > 0)) return "huber_k must be > 0";
  if (irls_max_iterations < 1) return "irls_max_iterations must be ≥ 1";
  if (!(irls_tolerance_deg > 0)) return "irls_tolerance_deg must be > 0";
  return {};
}

Result<EncoderLutEstimate> estimate_lut_seed(std::span<const double> t_s, std::span<const double> angle_deg,
                                             const EncoderLutOptions& o, const RateReference* reference) {
  auto prepared = prepare_run(t_s, angle_deg, o, reference);
  if (!prepared) return std::unexpected(prepared.error());
  const PreparedRun& run = *prepared;
  const std::size_t n = run.t.size();
  const int N = o.counts_per_rev;

  // 1–2: unwrapped reading minus the best-fit line; 3: minus a slow polynomial in time.
  std::vector<double> y(n), x(n);
  for (std::size_t i = 0; i < n; ++i) {
    y[i] = run.detrended(i);
    x[i] = (run.t[i] - run.t_mid) / run.half_span_s;
  }
  const std::vector<double> slow = fit_legendre(x, y, o.seed_detrend_degree);
  for (std::size_t i = 0; i < n; ++i) y[i] -= slow[i];

  // 4: revolutions between the times the reading crosses successive multiples of 2π.
  const double dir = run.direction;
  double target = dir > 0 ? (std::floor(run.u[0] / kTwoPi) + 1) * kTwoPi : (std::ceil(run.u[0] / kTwoPi) - 1) * kTwoPi;
  std::vector<double> cross_t;
  std::vector<std::size_t> cross_i;
  for (std::size_t i = 1; i < n; ++i) {
    while (dir * (run.u[i] - target) >= 0) {
      const double du = run.u[i] - run.u[i - 1];
      const double f = du != 0 ? std::clamp((target - run.u[i - 1]) / du, 0.0, 1.0) : 1.0;
      cross_t.push_back(run.t[i - 1] + f * (run.t[i] - run.t[i - 1]));
      cross_i.push_back(i - 1);
      target += dir * kTwoPi;
    }
  }
  const int revs = static_cast<int>(cross_t.size()) - 1;
  if (revs < std::max(2, o.seed_min_kept_revolutions))
    return fail(Errc::invalid_data, fmt::format("encoder run: only {} complete revolutions", std::max(revs, 0)));

  // 5: each revolution resampled to N points equally spaced in time (the seed's
  // answer to unequal revolution lengths), stored by count index.
  std::vector<std::vector<double>> rev(static_cast<std::size_t>(revs), std::vector<double>(static_cast<std::size_t>(N)));
  for (int r = 0; r < revs; ++r) {
    const double ta = cross_t[static_cast<std::size_t>(r)], tb = cross_t[static_cast<std::size_t>(r) + 1];
    std::size_t k = cross_i[static_cast<std::size_t>(r)];
    for (int j = 0; j < N; ++j) {
      const double tj = ta + (tb - ta) * j / N;
      while (k + 2 < n && run.t[k + 1] < tj) ++k;
      const double f = std::clamp((tj - run.t[k]) / (run.t[k + 1] - run.t[k]), 0.0, 1.0);
      const double v = y[k] + f * (y[k + 1] - y[k]);
      const int pos = dir > 0 ? j : (N - j) % N;
      rev[static_cast<std::size_t>(r)][static_cast<std::size_t>(pos)] = v;
    }
  }

  // 6: average, drop revolutions matching the average by < seed_min_match_percent, repeat.
  std::vector<RevolutionStats> stats(static_cast<std::size_t>(revs));
  for (int r = 0; r < revs; ++r) {
    auto& s = stats[static_cast<std::size_t>(r)];
    s.index = r;
    s.start_s = cross_t[static_cast<std::size_t>(r)];
    s.duration_s = cross_t[static_cast<std::size_t>(r) + 1] - s.start_s;
    s.kept = true;
  }
  std::vector<double> mean(static_cast<std::size_t>(N));
  auto average = [&] {
    std::fill(mean.begin(), mean.end(), 0.0);
    int kept = 0;
    for (int r = 0; r < revs; ++r) {
      if (!stats[static_cast<std::size_t>(r)].kept) continue;
      ++kept;
      for (int j = 0; j < N; ++j) mean[static_cast<std::size_t>(j)] += rev[static_cast<std::size_t>(r)][static_cast<std::size_t>(j)];
    }
    for (double& m : mean) m /= kept;
    return kept;
  };
  int iterations = 0;
  int kept = revs;
  for (;;) {
    average();
    ++iterations;
    int dropped = 0;
    for (auto& s : stats) {
      if (!s.kept) continue;
      if (100 * pearson(rev[static_cast<std::size_t>(s.index)], mean) < o.seed_min_match_percent) {
        s.kept = false;
        s.dropped_in_iteration = iterations;
        ++dropped;
      }
    }
    kept -= dropped;
    if (kept < o.seed_min_kept_revolutions)
      return fail(Errc::invalid_data,
                  fmt::format("encoder run: only {} of {} revolutions match their average by ≥ {} %; no consistent "
                              "periodic error (a well-aligned magnet, or a disturbed run)",
                              kept, revs, o.seed_min_match_percent));
    if (dropped == 0 || iterations >= o.seed_max_iterations) break;
  }
  average();
  double kept_ss = 0;
  for (auto& s : stats) {
    const auto& rv = rev[static_cast<std::size_t>(s.index)];
    s.match_percent = 100 * pearson(rv, mean);
    double ss = 0;
    for (int j = 0; j < N; ++j) ss += sq(rv[static_cast<std::size_t>(j)] - mean[static_cast<std::size_t>(j)]);
    s.rms_deg = std::sqrt(ss / N) * kDegPerRad;
    if (s.kept) kept_ss += ss;
  }

  // 7: a polynomial in position smooths the average; 8: zero mean, counts.
  std::vector<double> pos(static_cast<std::size_t>(N));
  for (int j = 0; j < N; ++j) pos[static_cast<std::size_t>(j)] = 2.0 * j / N - 1.0;
  std::vector<double> smooth = fit_legendre(pos, mean, o.seed_smooth_degree);
  const double m = std::accumulate(smooth.begin(), smooth.end(), 0.0) / N;
  for (double& v : smooth) v = (v - m) * N / kTwoPi;

  EncoderLutEstimate out;
  out.estimator = LutEstimator::seed;
  out.lut = EncoderLut(std::move(smooth),
                       {{}, {}, fmt::format("seed poly{}/{}% smooth{}", o.seed_detrend_degree, o.seed_min_match_percent,
                                            o.seed_smooth_degree), run.reference_label});
  out.harmonics = out.lut.harmonics(o.harmonics);
  out.model_residual_rms_deg = std::sqrt(kept_ss / (static_cast<double>(kept) * N)) * kDegPerRad;
  out.iterations = iterations;
  out.converged = true;
  out.revolutions = std::move(stats);
  out.rate_reference = run.reference_label;
  out.reference_ratio = run.reference_ratio;
  return out;
}

Result<EncoderLutEstimate> estimate_lut_fourier(std::span<const double> t_s, std::span<const double> angle_deg,
                                                const EncoderLutOptions& o, const RateReference* reference) {
  auto prepared = prepare_run(t_s, angle_deg, o, reference);
  if (!prepared) return std::unexpected(prepared.error());
  const PreparedRun& run = *prepared;
  std::vector<double> y(run.t.size());
  for (std::size_t i = 0; i < y.size(); ++i) y[i] = run.detrended(i);
  const FourierFit fit = fit_fourier_model(run, y, o.harmonics, o.leakage_taper, true, o);

  const int N = o.counts_per_rev;
  std::vector<double> table(static_cast<std::size_t>(N));
  for (int j = 0; j < N; ++j) {
    double e = 0;
    for (int k = 1; k <= o.harmonics; ++k) {
      const double a = kTwoPi * static_cast<double>((static_cast<long>(k) * j) % N) / N;
      e += fit.cos_rad[static_cast<std::size_t>(k - 1)] * std::cos(a) + fit.sin_rad[static_cast<std::size_t>(k - 1)] * std::sin(a);
    }
    table[static_cast<std::size_t>(j)] = e * N / kTwoPi;
  }
  EncoderLutEstimate out;
  out.estimator = LutEstimator::fourier;
  out.lut = EncoderLut(std::move(table),
                       {{}, {}, fmt::format("fourier K={} knots/{}rev{}", o.harmonics, o.drift_knot_spacing_rev,
                                            o.leakage_taper ? " hann" : ""), run.reference_label});
  out.harmonics = to_harmonics(fit);
  out.model_residual_rms_deg = fit.residual_rms_rad * kDegPerRad;
  out.robust_sigma_deg = fit.robust_sigma_rad * kDegPerRad;
  out.iterations = fit.iterations;
  out.converged = fit.converged;
  out.rate_reference = run.reference_label;
  out.reference_ratio = run.reference_ratio;
  return out;
}

// ---------------------------------------------------------------------------------
// Evaluation and summary
namespace {
LutEvaluation evaluate_prepared(const PreparedRun& run, const EncoderLut* lut, std::string label,
                                const EncoderLutOptions& o) {
  std::vector<double> y(run.t.size());
  for (std::size_t i = 0; i < y.size(); ++i) {
    const double e_rad = lut ? lut->error_deg(run.phi[i] * kDegPerRad) / kDegPerRad : 0.0;
    y[i] = run.detrended(i) - e_rad;
  }
  LutEvaluation ev;
  ev.label = std::move(label);
  ev.residual_rms_deg = fit_fourier_model(run, y, 0, false, false, o).residual_rms_rad * kDegPerRad;
  const FourierFit h = fit_fourier_model(run, y, o.harmonics, o.leakage_taper, true, o);
  double ss = 0;
  for (std::size_t k = 0; k < h.cos_rad.size(); ++k) {
    const double a = std::hypot(h.cos_rad[k], h.sin_rad[k]) * kDegPerRad;
    ev.harmonic_amplitude_deg.push_back(a);
    ss += a * a / 2;
  }
  ev.periodic_rms_deg = std::sqrt(ss);
  ev.table_peak_to_peak_deg = lut ? lut->peak_to_peak_deg() : 0.0;
  return ev;
}
}  // namespace

Result<LutEvaluation> evaluate_lut(std::span<const double> t_s, std::span<const double> angle_deg,
                                   const EncoderLut* lut, std::string label, const EncoderLutOptions& o,
                                   const RateReference* reference) {
  auto prepared = prepare_run(t_s, angle_deg, o, reference);
  if (!prepared) return std::unexpected(prepared.error());
  if (lut && lut->counts_per_rev() != o.counts_per_rev)
    throw std::invalid_argument(fmt::format("evaluate_lut: table of {} counts, options say {}", lut->counts_per_rev(),
                                            o.counts_per_rev));
  return evaluate_prepared(*prepared, lut, std::move(label), o);
}

Result<EncoderLutSummary> summarize_encoder_luts(std::span<const double> t_s, std::span<const double> angle_deg,
                                                 std::span<const EncoderLutEstimate> estimates,
                                                 const EncoderLutOptions& o, const RateReference* reference) {
  auto prepared = prepare_run(t_s, angle_deg, o, reference);
  if (!prepared) return std::unexpected(prepared.error());
  const PreparedRun& run = *prepared;
  EncoderLutSummary s;
  s.rate_reference = run.reference_label;
  s.reference_ratio = run.reference_ratio;
  s.samples = run.t.size();
  s.duration_s = run.duration_s();
  s.mean_rate_deg_s = run.rate_rad_s * kDegPerRad;
  s.revolutions = run.revolutions;
  s.columns.push_back(evaluate_prepared(run, nullptr, "raw", o));
  for (const auto& e : estimates) {
    LutEvaluation ev = evaluate_prepared(run, &e.lut, std::string(to_string(e.estimator)), o);
    ev.iterations = e.iterations;
    if (e.estimator == LutEstimator::seed) {
      ev.revolutions_total = static_cast<int>(e.revolutions.size());
      ev.revolutions_kept = static_cast<int>(
          std::count_if(e.revolutions.begin(), e.revolutions.end(), [](const RevolutionStats& r) { return r.kept; }));
      s.revolutions_seed = e.revolutions;
    } else {
      s.fourier_fit = e.harmonics;
    }
    s.columns.push_back(std::move(ev));
  }
  return s;
}

std::string EncoderLutSummary::brief() const {
  std::string out = fmt::format("encoder run: {} samples, {:.1f} s, {:.3f} deg/s, {:.2f} revolutions\n", samples,
                                duration_s, mean_rate_deg_s, revolutions);
  if (reference_ratio > 0)
    out += fmt::format("rate reference: {}; over the whole revolutions it turned {:.4f} times the readings' angle\n",
                       rate_reference, reference_ratio);
  else
    out += fmt::format("rate reference: {}: a speed ripple at a harmonic of the rotation (once per revolution: "
                       "cogging, an eccentric load) cannot be told from the encoder error and is in the tables\n",
                       rate_reference);
  std::size_t w = 10;
  for (const auto& c : columns) w = std::max(w, c.label.size() + 2);
  auto row = [&](std::string_view name, auto cell) {
    out += fmt::format("{:<24}", name);
    for (const auto& c : columns) out += fmt::format("{:>{}}", cell(c), w);
    out += '\n';
  };
  row("", [](const LutEvaluation& c) { return c.label; });
  row("residual rms [deg]", [](const LutEvaluation& c) { return fmt::format("{:.4f}", c.residual_rms_deg); });
  row("periodic rms [deg]", [](const LutEvaluation& c) { return fmt::format("{:.4f}", c.periodic_rms_deg); });
  row("table p-p [deg]", [](const LutEvaluation& c) {
    return c.table_peak_to_peak_deg > 0 ? fmt::format("{:.3f}", c.table_peak_to_peak_deg) : std::string("-");
  });
  row("revolutions kept", [](const LutEvaluation& c) {
    return c.revolutions_total ? fmt::format("{}/{}", c.revolutions_kept, c.revolutions_total) : std::string("-");
  });
  return out;
}

std::string EncoderLutSummary::full() const {
  std::string out = brief();
  std::size_t w = 10;
  for (const auto& c : columns) w = std::max(w, c.label.size() + 2);
  std::size_t k_max = 0;
  for (const auto& c : columns) k_max = std::max(k_max, c.harmonic_amplitude_deg.size());
  out += "\nremaining periodic error by harmonic [deg amplitude]\n";
  for (std::size_t k = 0; k < k_max; ++k) {
    out += fmt::format("{:<24}", fmt::format("  k = {}", k + 1));
    for (const auto& c : columns)
      out += k < c.harmonic_amplitude_deg.size() ? fmt::format("{:>{}.4f}", c.harmonic_amplitude_deg[k], w)
                                                 : fmt::format("{:>{}}", "-", w);
    out += '\n';
  }
  if (!fourier_fit.empty()) {
    out += "\nfourier fit: e(phi) = sum a_k sin(k phi + p_k)\n     k    a_k [deg]    p_k [deg]\n";
    for (const auto& h : fourier_fit)
      out += fmt::format("  {:>4} {:>12.5f} {:>12.2f}\n", h.order, h.amplitude_deg(), h.phase_rad() * kDegPerRad);
  }
  if (!revolutions_seed.empty()) {
    out += "\nseed revolutions\n  index   start [s]  length [s]  kept  match [%]  rms [deg]\n";
    for (const auto& r : revolutions_seed)
      out += fmt::format("  {:>5} {:>11.3f} {:>11.3f}  {:>4} {:>10.2f} {:>10.4f}{}\n", r.index, r.start_s,
                         r.duration_s, r.kept ? "yes" : "no", r.match_percent, r.rms_deg,
                         r.kept ? "" : fmt::format("  (dropped in round {})", r.dropped_in_iteration));
  }
  return out;
}

std::string format_revolution_stats_csv(std::span<const RevolutionStats> stats) {
  std::string out = "index,start_s,duration_s,kept,dropped_in_iteration,match_percent,rms_deg\n";
  for (const auto& r : stats)
    out += fmt::format("{},{},{},{},{},{},{}\n", r.index, r.start_s, r.duration_s, r.kept ? 1 : 0,
                       r.dropped_in_iteration, r.match_percent, r.rms_deg);
  return out;
}

Result<void> write_revolution_stats_csv(const std::filesystem::path& path, std::span<const RevolutionStats> stats) {
  return write_text(path, format_revolution_stats_csv(stats));
}

}  // namespace imucal
