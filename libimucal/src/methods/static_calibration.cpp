// Multi-position calibration without a gimbal (static_calibration.hpp).

#include <fmt/format.h>
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <imucal/static_calibration.hpp>
#include <nlohmann/json.hpp>

#include "json_text.hpp"
#include "least_squares.hpp"

namespace imucal {

std::string_view to_string(GyroBias b) noexcept {
  switch (b) {
    case GyroBias::initial_rest:
      return "initial-rest";
    case GyroBias::estimate:
      return "estimate";
  }
  return "?";
}

std::optional<GyroBias> parse_gyro_bias(std::string_view s) noexcept {
  if (s == "initial-rest") return GyroBias::initial_rest;
  if (s == "estimate") return GyroBias::estimate;
  return std::nullopt;
}

std::string StaticDetectorOptions::validate() const {
  if (!(window_s > 0) || !std::isfinite(window_s)) return "the variance window must be > 0 s";
  if (!(init_rest_s >= 0) || !std::isfinite(init_rest_s)) return "the initial rest must be >= 0 s (0: detected)";
  if (threshold_factors.empty()) return "give at least one threshold factor";
  for (double k : threshold_factors)
    if (!(k > 0) || !std::isfinite(k)) return "threshold factors must be > 0";
  if (!(min_pose_s >= 0) || !std::isfinite(min_pose_s)) return "the minimum pose length must be >= 0 s";
  return {};
}

std::string StaticCalibrationOptions::validate() const {
  if (!(gravity_m_s2 > 0) || !std::isfinite(gravity_m_s2)) return "gravity must be a positive number (m/s^2)";
  if (min_poses < 9) return "at least 9 poses are needed for the 9 accelerometer unknowns";
  if (!(gyro_scale_guess >= 0) || !std::isfinite(gyro_scale_guess)) return "the gyro scale guess must be >= 0";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (accel_name.empty() || gyro_name.empty() || accel_name == gyro_name)
    return "the accelerometer and gyroscope need two different names";
  return detector.validate();
}

std::vector<double> moving_variance_norm(const std::vector<Eigen::Vector3d>& x, std::size_t window) {
  const std::size_t n = x.size();
  std::vector<double> out(n, 0.0);
  if (n == 0) return out;
  window = std::max<std::size_t>(window | 1u, 3);
  if (window > n) window = (n % 2) ? n : n - 1;
  if (window < 3) return out;
  const std::size_t h = window / 2;
  const Eigen::Vector3d ref = x[0];  // running sums of offsets from ref: no cancellation on raw counts
  Eigen::Vector3d s1 = Eigen::Vector3d::Zero(), s2 = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < window; ++i) {
    const Eigen::Vector3d d = x[i] - ref;
    s1 += d;
    s2 += d.cwiseAbs2();
  }
  const double w = static_cast<double>(window);
  const auto norm_now = [&] {
    const Eigen::Vector3d mean = s1 / w;
    return ((s2 - w * mean.cwiseAbs2()) / (w - 1)).cwiseMax(0.0).norm();
  };
  for (std::size_t c = h;; ++c) {  // window [c−h, c+h]
    out[c] = norm_now();
    if (c + h + 1 >= n) break;
    const Eigen::Vector3d a = x[c + h + 1] - ref, r = x[c - h] - ref;
    s1 += a - r;
    s2 += a.cwiseAbs2() - r.cwiseAbs2();
  }
  for (std::size_t i = 0; i < h; ++i) out[i] = out[h];
  for (std::size_t i = n - h; i < n; ++i) out[i] = out[n - h - 1];
  return out;
}

std::vector<StaticInterval> static_intervals(const std::vector<double>& v, double threshold, std::size_t min_samples) {
  std::vector<StaticInterval> out;
  std::size_t i = 0;
  while (i < v.size()) {
    if (!(v[i] < threshold)) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j < v.size() && v[j] < threshold) ++j;
    if (j - i >= std::max<std::size_t>(min_samples, 1)) out.push_back({i, j});
    i = j;
  }
  return out;
}

TriadForm triad_form(const AffineModel& m) {
  TriadForm f;
  f.scale = m.M.diagonal();
  f.T = m.M * f.scale.cwiseInverse().asDiagonal();
  f.bias_counts = -m.M.lu().solve(m.b);
  return f;
}

namespace {

constexpr double kMinSegmentAngleRad = 0.3;  // for the data-derived gyro scale guess
// Identifiability limits (1σ from the covariance): above these a parameter is named
// as not determined. MEMS mounting misalignment is a few mrad and scale errors a few
// 0.1 %, so an estimate with a larger σ says nothing about the sensor.
constexpr double kMisalignSigmaLimitRad = 2e-3;
constexpr double kScaleSigmaLimitRel = 2e-3;
constexpr double kOffsetSigmaLimitM_s2 = 0.05;  // ≈ 5 mg
constexpr double kGyroColumnSigmaLimitRel = 0.01;
// The rest ends where the variance norm first exceeds this many times a static
// sample's level: the noise of a 1 s window's variance is ≈ 10 %, so 3× is no
// fluctuation, and a hand starting to move is caught before the gyro bias sees it.
constexpr double kRestEndFactor = 3.0;
// Threshold candidates whose residual sigma is within this of the best are as good
// (the statistic's own noise is ≈ 1/√(2·dof), 13 % for 30 poses): the largest
// threshold among them wins, keeping the most samples per pose.
constexpr double kSigmaTie = 1.05;
constexpr double kShortRestS = 10.0;  // below: the gyro bias and the threshold unit rest on little
constexpr std::size_t kWarnPoses = 12;  // Tedaldi et al.: at least 12 well-spread poses

constexpr const char* kAxis[] = {"x", "y", "z"};

// The parameter covariance σ²·(JᵀJ)⁻¹ by eigen-decomposition: directions the data do
// not constrain (eigenvalues ≈ 0) get a huge variance instead of a NaN.
// The parameters differ in scale by many decades (scale factors ~1e-4, offsets
// ~1e4 counts), so JᵀJ is first equilibrated by its diagonal.
Eigen::MatrixXd covariance(const Eigen::MatrixXd& JtJ, double sigma2) {
  const Eigen::VectorXd d = JtJ.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd A = d.asDiagonal() * JtJ * d.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(A);
  Eigen::VectorXd inv = es.eigenvalues();
  const double top = std::max(inv.cwiseAbs().maxCoeff(), 1e-300);
  for (Eigen::Index i = 0; i < inv.size(); ++i) inv[i] = inv[i] > 1e-12 * top ? 1.0 / inv[i] : 1e12 / top;
  return sigma2 * d.asDiagonal() * (es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose()) *
         d.asDiagonal();
}

// σ of f(p) for the covariance C, by central differences.
Eigen::VectorXd sigma_of(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& p,
                         const Eigen::MatrixXd& C) {
  const Eigen::VectorXd f0 = f(p);
  Eigen::MatrixXd D(f0.size(), p.size());
  for (Eigen::Index j = 0; j < p.size(); ++j) {
    const double h = 1e-6 * std::max(std::abs(p[j]), 1e-3);
    Eigen::VectorXd a = p, b = p;
    a[j] += h;
    b[j] -= h;
    D.col(j) = (f(a) - f(b)) / (2 * h);
  }
  return (D * C * D.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
}

std::string mrad_text(double rad) {
  return rad * 1e3 >= 1000 ? std::string("> 1000 mrad") : fmt::format("{:.3g} mrad", rad * 1e3);
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

Eigen::Matrix3d so3_exp(const Eigen::Vector3d& phi) {
  const double t2 = phi.squaredNorm();
  const Eigen::Matrix3d K = skew(phi);
  double a, b;
  if (t2 < 1e-8) {
    a = 1 - t2 / 6;
    b = 0.5 - t2 / 24;
  } else {
    const double t = std::sqrt(t2);
    a = std::sin(t) / t;
    b = (1 - std::cos(t)) / t2;
  }
  return Eigen::Matrix3d::Identity() + a * K + b * K * K;
}

// ---------------------------------------------------------------- accelerometer

// Parameters: U00 U01 U02 U11 U12 U22, o (3).
Eigen::Matrix3d upper_from(const Eigen::VectorXd& p) {
  Eigen::Matrix3d U;
  U << p[0], p[1], p[2], 0, p[3], p[4], 0, 0, p[5];
  return U;
}

// An algebraic ellipsoid fit to the pose means: (y−o)ᵀA(y−o) = g², then U from the
// Cholesky factor A = UᵀU (U upper). The start of the geometric refinement.
std::optional<Eigen::VectorXd> accel_start(const std::vector<Eigen::Vector3d>& y, double g) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& v : y) c += v;
  c /= static_cast<double>(y.size());
  double s = 0;
  for (const auto& v : y) s = std::max(s, (v - c).cwiseAbs().maxCoeff());
  if (!(s > 0)) return std::nullopt;
  Eigen::MatrixXd D(y.size(), 9);
  for (std::size_t i = 0; i < y.size(); ++i) {
    const Eigen::Vector3d z = (y[i] - c) / s;
    D.row(static_cast<Eigen::Index>(i)) << z.x() * z.x(), z.y() * z.y(), z.z() * z.z(), 2 * z.x() * z.y(),
        2 * z.x() * z.z(), 2 * z.y() * z.z(), z.x(), z.y(), z.z();
  }
  const Eigen::VectorXd q = D.colPivHouseholderQr().solve(Eigen::VectorXd::Ones(static_cast<Eigen::Index>(y.size())));
  Eigen::Matrix3d A;
  A << q[0], q[3], q[4], q[3], q[1], q[5], q[4], q[5], q[2];
  const Eigen::Vector3d d = q.segment<3>(6);
  const Eigen::Vector3d center = -0.5 * A.lu().solve(d);  // zᵀAz + dᵀz = 1 → (z−z0)ᵀA(z−z0) = 1 + z0ᵀAz0
  const double rhs = 1 + center.dot(A * center);
  if (!(rhs > 0) || !center.allFinite()) return std::nullopt;
  const Eigen::Matrix3d An = A * (g * g / rhs) / (s * s);  // in raw units
  Eigen::LLT<Eigen::Matrix3d> llt(An);
  if (llt.info() != Eigen::Success) return std::nullopt;
  const Eigen::Matrix3d U = llt.matrixU();
  Eigen::VectorXd p(9);
  p << U(0, 0), U(0, 1), U(0, 2), U(1, 1), U(1, 2), U(2, 2), c + s * center;
  return p;
}

struct AccelFit {
  detail::LmResult lm;
  AffineModel model;
  double rms = 0;
  double sigma = 0;  // residual standard deviation (dof-corrected)
  std::vector<double> residual;
};

std::optional<AccelFit> fit_accel(const std::vector<Eigen::Vector3d>& y, double g, int max_iterations) {
  const auto start = accel_start(y, g);
  if (!start) return std::nullopt;
  const auto m = static_cast<Eigen::Index>(y.size());
  const detail::ResidualFunction f = [&](const Eigen::VectorXd& p, Eigen::VectorXd& r, Eigen::MatrixXd* J) {
    const Eigen::Matrix3d U = upper_from(p);
    const Eigen::Vector3d o = p.segment<3>(6);
    r.resize(m);
    if (J) J->resize(m, 9);
    for (Eigen::Index i = 0; i < m; ++i) {
      const Eigen::Vector3d d = y[static_cast<std::size_t>(i)] - o;
      const Eigen::Vector3d x = U * d;
      const double nx = x.norm();
      if (!(nx > 0)) return false;
      r[i] = g - nx;
      if (J) {
        const Eigen::Vector3d dr_dx = -x / nx;
        // ∂x/∂U_ij = e_i d_j for the upper entries; ∂x/∂o = −U.
        (*J)(i, 0) = dr_dx[0] * d[0];
        (*J)(i, 1) = dr_dx[0] * d[1];
        (*J)(i, 2) = dr_dx[0] * d[2];
        (*J)(i, 3) = dr_dx[1] * d[1];
        (*J)(i, 4) = dr_dx[1] * d[2];
        (*J)(i, 5) = dr_dx[2] * d[2];
        J->row(i).segment<3>(6) = -(dr_dx.transpose() * U);
      }
    }
    return true;
  };
  AccelFit out;
  out.lm = detail::levenberg_marquardt(f, *start, max_iterations);
  if (out.lm.failed) return std::nullopt;
  out.model.M = upper_from(out.lm.x);
  out.model.b = -out.model.M * out.lm.x.segment<3>(6);
  Eigen::VectorXd r;
  f(out.lm.x, r, nullptr);
  out.residual.assign(r.data(), r.data() + r.size());
  out.rms = std::sqrt(r.squaredNorm() / static_cast<double>(m));
  return out;
}

// ---------------------------------------------------------------- gyroscope

struct Segment {
  std::size_t first = 0, last = 0;  // samples first..last (last > first) are integrated
  Eigen::Vector3d u0, u1;           // gravity directions before and after, in S
};

struct GyroProblem {
  const std::vector<double>& t;
  const std::vector<Eigen::Vector3d>& y;
  std::vector<Segment> segments;
  bool fit_bias = false;
  Eigen::Vector3d rest_bias = Eigen::Vector3d::Zero();

  // Parameters: M_g row-major (9) [, o_g (3)].
  Eigen::Matrix3d matrix(const Eigen::VectorXd& p) const {
    return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p.data());
  }
  Eigen::Vector3d bias(const Eigen::VectorXd& p) const {
    return fit_bias ? Eigen::Vector3d(p.segment<3>(9)) : rest_bias;
  }

  // R_p for one segment; with J, also the 3×n Jacobian G of its right perturbation.
  Eigen::Matrix3d integrate(const Segment& s, const Eigen::Matrix3d& M, const Eigen::Vector3d& o, Eigen::MatrixXd* G,
                            std::vector<Eigen::Matrix3d>& steps, std::vector<Eigen::Vector3d>& mid,
                            std::vector<double>& dt) const {
    const std::size_t n = s.last - s.first;
    steps.resize(n);
    mid.resize(n);
    dt.resize(n);
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t i = s.first + k;
      dt[k] = t[i + 1] - t[i];
      mid[k] = 0.5 * (y[i] + y[i + 1]) - o;
      steps[k] = so3_exp(M * mid[k] * dt[k]);
      R = R * steps[k];
    }
    if (G) {
      const int np = fit_bias ? 12 : 9;
      G->setZero(3, np);
      Eigen::Matrix3d P = Eigen::Matrix3d::Identity();  // E_{k+1}···E_n
      Eigen::Matrix3d sumB = Eigen::Matrix3d::Zero();
      for (std::size_t kk = n; kk-- > 0;) {
        const Eigen::Vector3d phi = M * mid[kk] * dt[kk];
        const Eigen::Matrix3d B = P.transpose() * (Eigen::Matrix3d::Identity() - 0.5 * skew(phi)) * dt[kk];
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) G->col(3 * i + j) += B.col(i) * mid[kk][j];
        sumB += B;
        P = steps[kk] * P;
      }
      if (fit_bias) G->middleCols<3>(9) = -sumB * M;
    }
    return R;
  }

  bool residuals(const Eigen::VectorXd& p, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    const Eigen::Matrix3d M = matrix(p);
    const Eigen::Vector3d o = bias(p);
    const auto m = static_cast<Eigen::Index>(3 * segments.size());
    r.resize(m);
    if (J) J->resize(m, p.size());
    std::vector<Eigen::Matrix3d> steps;
    std::vector<Eigen::Vector3d> mid;
    std::vector<double> dt;
    Eigen::MatrixXd G;
    for (std::size_t q = 0; q < segments.size(); ++q) {
      const Segment& s = segments[q];
      const Eigen::Matrix3d R = integrate(s, M, o, J ? &G : nullptr, steps, mid, dt);
      const Eigen::Vector3d w = R.transpose() * s.u0;
      const auto row = static_cast<Eigen::Index>(3 * q);
      r.segment<3>(row) = w - s.u1;
      if (J) J->middleRows<3>(row) = skew(w) * G;
    }
    return r.allFinite();
  }
};

Residual residual_of(const std::vector<Eigen::Vector3d>& e) {
  Residual r;
  if (e.empty()) return r;
  for (const auto& v : e) {
    r.mean_abs += v.cwiseAbs();
    r.rms += v.cwiseAbs2();
  }
  r.mean_abs /= static_cast<double>(e.size());
  r.rms = (r.rms / static_cast<double>(e.size())).cwiseSqrt();
  return r;
}

// Standard deviations of the canonical (M, b) from the parameter covariance.
// `map(p)` gives the 12 canonical numbers (M row-major, b) of parameters p.
std::string stddev_json(const detail::LmResult& lm, const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& map) {
  const auto n = lm.x.size();
  const auto dof = static_cast<double>(lm.residuals) - static_cast<double>(n);
  if (dof <= 0) return {};
  const double sigma2 = 2 * lm.cost / dof;
  const Eigen::MatrixXd cov = sigma2 * lm.JtJ.ldlt().solve(Eigen::MatrixXd::Identity(n, n));
  Eigen::MatrixXd D(12, n);  // ∂canonical/∂p by central differences
  const Eigen::VectorXd c0 = map(lm.x);
  for (Eigen::Index j = 0; j < n; ++j) {
    const double h = 1e-6 * std::max(std::abs(lm.x[j]), 1e-3);
    Eigen::VectorXd a = lm.x, b = lm.x;
    a[j] += h;
    b[j] -= h;
    D.col(j) = (map(a) - map(b)) / (2 * h);
  }
  const Eigen::VectorXd sd = (D * cov * D.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
  nlohmann::ordered_json j;
  j["matrix"] = {{sd[0], sd[1], sd[2]}, {sd[3], sd[4], sd[5]}, {sd[6], sd[7], sd[8]}};
  j["offset"] = {sd[9], sd[10], sd[11]};
  return j.dump();
}

std::string triad_json(const AffineModel& m, std::string_view raw_unit) {
  const TriadForm f = triad_form(m);
  nlohmann::ordered_json j;
  j["model"] = "T*K*(raw - bias)";
  j["misalignment"] = detail::matrix_json(f.T);
  j["scale"] = detail::vector_json(f.scale);
  j[std::string("bias_") + std::string(raw_unit)] = detail::vector_json(f.bias_counts);
  return j.dump();
}

}  // namespace

Result<StaticCalibrationResult> calibrate_static(const ImuSeries& series, const StaticCalibrationOptions& o) {
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("calibrate_static: " + err);
  const auto say = [&](const std::string& s) {
    if (o.log) o.log(s);
  };
  const std::size_t n = series.size();
  if (series.accel_counts.size() != n) throw std::invalid_argument("calibrate_static: accel and time sizes differ");
  const bool have_gyro = !series.gyro_counts.empty();
  if (have_gyro && series.gyro_counts.size() != n)
    throw std::invalid_argument("calibrate_static: gyro and time sizes differ");
  if (n < 100) return fail(Errc::invalid_data, "too few samples (" + std::to_string(n) + ")");

  StaticCalibrationResult out;
  StaticCalibrationSummary& sum = out.summary;
  sum.samples = n;
  sum.rate_hz = series.rate_hz();
  const double t0 = series.t_s.front();
  const auto window = static_cast<std::size_t>(std::lround(o.detector.window_s * sum.rate_hz));
  const auto min_pose = static_cast<std::size_t>(std::lround(o.detector.min_pose_s * sum.rate_hz));
  const std::vector<double> var = moving_variance_norm(series.accel_counts, window);
  std::size_t rest_n = 0;
  if (o.detector.init_rest_s > 0) {
    const double rest_end = t0 + o.detector.init_rest_s;
    if (series.t_s.back() <= rest_end)
      return fail(Errc::invalid_data,
                  fmt::format("the recording ({:.1f} s) is not longer than the initial rest ({:.1f} s)",
                              series.t_s.back() - t0, o.detector.init_rest_s));
    rest_n = static_cast<std::size_t>(std::lower_bound(series.t_s.begin(), series.t_s.end(), rest_end) -
                                      series.t_s.begin());
  } else {
    // The rest ends where the variance first leaves the range of the static
    // candidates: above the largest factor times the level of a static sample. A
    // static session is mostly at rest, so that level is a low quantile (10 %) of
    // the whole recording's; a recording that starts moving has no rest.
    std::vector<double> sorted = var;
    const auto q = static_cast<std::ptrdiff_t>(sorted.size() / 10);
    std::nth_element(sorted.begin(), sorted.begin() + q, sorted.end());
    const double level = sorted[static_cast<std::size_t>(q)];
    const double k_max = kRestEndFactor;
    rest_n = static_cast<std::size_t>(
        std::find_if(var.begin(), var.end(), [&](double v) { return v > k_max * level; }) - var.begin());
    if (rest_n >= n)
      return fail(Errc::invalid_data,
                  fmt::format("found no initial rest followed by turns: over the {:.1f} s the accelerometer's "
                              "variance never exceeds {:g} times its 10 % quantile (record 30-50 s at rest, then turn "
                              "the IMU between 9 or more poses; or give the rest's length, --init-rest-s)",
                              series.t_s.back() - t0, k_max));
    if (rest_n < 3 * std::max<std::size_t>(window, 1))
      return fail(Errc::invalid_data,
                  fmt::format("no initial rest: the IMU moves {:.2f} s after the start (record 30-50 s at rest "
                              "first, or give the rest's length, --init-rest-s)",
                              series.t_s[rest_n] - t0));
    sum.init_rest_detected = true;
  }
  if (rest_n < 2) return fail(Errc::invalid_data, "the initial rest holds fewer than 2 samples");
  sum.init_rest_s = series.t_s[std::min(rest_n, n - 1)] - t0;
  if (sum.init_rest_s < kShortRestS)
    sum.warnings.push_back(fmt::format("the initial rest is only {:.1f} s: the gyro bias and the threshold unit come "
                                       "from it (record 30-50 s at rest)",
                                       sum.init_rest_s));

  // σ²_rest: the variance norm over the whole initial rest.
  {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero(), m2 = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < rest_n; ++i) mean += series.accel_counts[i];
    mean /= static_cast<double>(rest_n);
    for (std::size_t i = 0; i < rest_n; ++i) m2 += (series.accel_counts[i] - mean).cwiseAbs2();
    sum.rest_variance_norm = (m2 / static_cast<double>(rest_n - 1)).norm();
  }
  // Threshold candidates: the one whose accelerometer fit is best, judged by the
  // residual standard deviation (RMS corrected for the 9 unknowns: with few poses a
  // threshold that finds fewer would otherwise win by fitting them exactly).
  std::optional<AccelFit> best;
  std::vector<StaticInterval> best_intervals;
  std::vector<Eigen::Vector3d> best_means;
  struct Candidate {
    double k;
    AccelFit fit;
    std::vector<StaticInterval> intervals;
    std::vector<Eigen::Vector3d> means;
  };
  std::vector<Candidate> candidates;
  for (double k : o.detector.threshold_factors) {
    auto intervals = static_intervals(var, k * sum.rest_variance_norm, min_pose);
    if (intervals.size() < o.min_poses) {
      say(fmt::format("threshold {}·σ²_rest: {} poses, too few", k, intervals.size()));
      continue;
    }
    if (o.samples_per_pose > 0)
      std::erase_if(intervals, [&](const StaticInterval& iv) { return iv.size() < o.samples_per_pose; });
    if (intervals.size() < o.min_poses) continue;
    std::vector<Eigen::Vector3d> means, used;
    for (const auto& iv : intervals) {
      Eigen::Vector3d m = Eigen::Vector3d::Zero();
      for (std::size_t i = iv.begin; i < iv.end; ++i) m += series.accel_counts[i];
      means.push_back(m / static_cast<double>(iv.size()));
      if (o.samples_per_pose > 0) {
        const std::size_t first = iv.begin + (iv.size() - o.samples_per_pose) / 2;
        for (std::size_t i = first; i < first + o.samples_per_pose; ++i) used.push_back(series.accel_counts[i]);
      }
    }
    auto fit = fit_accel(o.samples_per_pose > 0 ? used : means, o.gravity_m_s2, o.max_iterations);
    if (!fit) {
      say(fmt::format("threshold {}·σ²_rest: {} poses, the fit failed", k, intervals.size()));
      continue;
    }
    const auto m = static_cast<double>(fit->residual.size());
    fit->sigma = m > 9 ? fit->rms * std::sqrt(m / (m - 9)) : std::numeric_limits<double>::infinity();
    say(fmt::format("threshold {}·σ²_rest: {} poses, rms {:.4g} m/s^2, sigma {:.4g} m/s^2", k, intervals.size(),
                    fit->rms, fit->sigma));
    candidates.push_back({k, std::move(*fit), std::move(intervals), std::move(means)});
  }
  if (!candidates.empty()) {
    double lowest = std::numeric_limits<double>::infinity();
    for (const auto& c : candidates) lowest = std::min(lowest, c.fit.sigma);
    const Candidate* pick = nullptr;
    for (const auto& c : candidates)
      if ((c.fit.sigma <= kSigmaTie * lowest || std::isinf(lowest)) && (!pick || c.k > pick->k)) pick = &c;
    best = pick->fit;
    best_intervals = pick->intervals;
    best_means = pick->means;
    sum.threshold_factor = pick->k;
  }
  if (!best) {
    sum.termination = Termination::invalid_input;
    sum.message = fmt::format("no threshold gave {} static poses; hold each pose longer than {:.1f} s", o.min_poses,
                              o.detector.min_pose_s);
    return out;
  }

  SensorCalibration acc;
  acc.kind = SensorKind::accel;
  acc.unit = "m/s^2";
  acc.model = "static-upper-triangular";
  acc.map = best->model;
  {
    std::vector<Eigen::Vector3d> e;
    for (std::size_t p = 0; p < best_means.size(); ++p) {
      const Eigen::Vector3d x = acc.map.apply(best_means[p]);
      e.push_back(x - o.gravity_m_s2 * x.normalized());
      sum.poses.push_back({best_intervals[p], best_means[p], o.gravity_m_s2 - x.norm()});
      acc.samples += o.samples_per_pose > 0 ? o.samples_per_pose : best_intervals[p].size();
    }
    acc.residual = residual_of(e);
  }
  acc.extra["stddev"] = stddev_json(best->lm, [](const Eigen::VectorXd& p) {
    const Eigen::Matrix3d U = upper_from(p);
    Eigen::VectorXd c(12);
    for (int i = 0; i < 3; ++i) c.segment<3>(3 * i) = U.row(i).transpose();
    c.segment<3>(9) = -U * p.segment<3>(6);
    return c;
  });
  acc.extra["triad_form"] = triad_json(acc.map, "counts");
  if (acc.extra["stddev"].empty()) acc.extra.erase("stddev");
  sum.accel_rms_m_s2 = best->rms;
  sum.accel_iterations = best->lm.iterations;
  if (best_intervals.size() < kWarnPoses)
    sum.warnings.push_back(fmt::format("only {} poses (9 unknowns of the accelerometer): each one decides the "
                                       "result; {} or more, spread over all directions, leave room to check it",
                                       best_intervals.size(), kWarnPoses));
  {
    // Residual variance, floored by the noise of a pose mean (per-axis variance of
    // the rest, scaled to SI): with few poses the residuals alone say little.
    const double scale = best->model.M.diagonal().cwiseAbs().mean();
    double per_residual = 0;
    for (const auto& iv : best_intervals)
      per_residual += o.samples_per_pose > 0 ? 1.0 : 1.0 / static_cast<double>(iv.size());
    per_residual /= static_cast<double>(best_intervals.size());
    const double floor2 = scale * scale * sum.rest_variance_norm / std::sqrt(3.0) * per_residual;
    const auto m = static_cast<double>(best->lm.residuals);
    const double res2 = m > 9 ? 2 * best->lm.cost / (m - 9) : 0.0;
    const Eigen::MatrixXd C = covariance(best->lm.JtJ, std::max(res2, floor2));
    const Eigen::VectorXd sd = sigma_of(
        [](const Eigen::VectorXd& p) {
          const Eigen::Matrix3d U = upper_from(p);
          Eigen::VectorXd f(9);
          f << U(0, 1) / U(1, 1), U(0, 2) / U(2, 2), U(1, 2) / U(2, 2), std::log(std::abs(U(0, 0))),
              std::log(std::abs(U(1, 1))), std::log(std::abs(U(2, 2))), -U * p.segment<3>(6);
          return f;
        },
        best->lm.x, C);
    const int pair[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    for (int k = 0; k < 3; ++k)
      if (sd[k] > kMisalignSigmaLimitRad)
        sum.warnings.push_back(fmt::format("{}: {}-{} misalignment not determined (sigma {}): add poses with gravity "
                                           "between +{} and +{}",
                                           o.accel_name, kAxis[pair[k][0]], kAxis[pair[k][1]], mrad_text(sd[k]),
                                           kAxis[pair[k][0]], kAxis[pair[k][1]]));
    for (int i = 0; i < 3; ++i) {
      if (sd[3 + i] > kScaleSigmaLimitRel)
        sum.warnings.push_back(fmt::format("{}: {} scale not determined (sigma {:.3g} %): add poses with gravity "
                                           "along +{} and -{}",
                                           o.accel_name, kAxis[i], 100 * sd[3 + i], kAxis[i], kAxis[i]));
      if (sd[6 + i] > kOffsetSigmaLimitM_s2)
        sum.warnings.push_back(fmt::format("{}: {} offset not determined (sigma {:.3g} m/s^2): add poses with gravity "
                                           "along +{} and -{}",
                                           o.accel_name, kAxis[i], sd[6 + i], kAxis[i], kAxis[i]));
    }
  }
  out.calibration.gravity_m_s2 = o.gravity_m_s2;
  out.calibration.sensors[o.accel_name] = acc;
  bool converged = best->lm.converged;
  if (!best->lm.converged) sum.warnings.push_back("the accelerometer fit did not converge");

  if (have_gyro && o.fit_gyro) {
    Eigen::Vector3d rest_mean = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < rest_n; ++i) rest_mean += series.gyro_counts[i];
    rest_mean /= static_cast<double>(rest_n);
    GyroProblem prob{series.t_s, series.gyro_counts, {}, o.gyro_bias == GyroBias::estimate, rest_mean};
    for (std::size_t p = 0; p + 1 < best_intervals.size(); ++p) {
      Segment s;
      s.first = best_intervals[p].end - 1;
      s.last = best_intervals[p + 1].begin;
      s.u0 = acc.map.apply(best_means[p]).normalized();
      s.u1 = acc.map.apply(best_means[p + 1]).normalized();
      prob.segments.push_back(s);
    }
    sum.gyro_segments = prob.segments.size();
    // Scale start: the gravity direction turns by at least the rotation seen by the
    // accelerometer; the median ratio to the raw integral is a fair first guess.
    double s0 = o.gyro_scale_guess;
    if (s0 <= 0) {
      std::vector<double> ratios;
      for (const auto& s : prob.segments) {
        const double angle = std::acos(std::clamp(s.u0.dot(s.u1), -1.0, 1.0));
        Eigen::Vector3d integral = Eigen::Vector3d::Zero();
        for (std::size_t i = s.first; i < s.last; ++i)
          integral += (0.5 * (series.gyro_counts[i] + series.gyro_counts[i + 1]) - prob.rest_bias) *
                      (series.t_s[i + 1] - series.t_s[i]);
        if (angle > kMinSegmentAngleRad && integral.norm() > 0) ratios.push_back(angle / integral.norm());
      }
      if (!ratios.empty()) {
        std::nth_element(ratios.begin(), ratios.begin() + static_cast<std::ptrdiff_t>(ratios.size() / 2), ratios.end());
        s0 = ratios[ratios.size() / 2];
      }
    }
    if (!(s0 > 0)) {
      sum.warnings.push_back("the poses do not rotate enough to calibrate the gyroscope");
    } else {
      const detail::ResidualFunction f = [&](const Eigen::VectorXd& p, Eigen::VectorXd& r, Eigen::MatrixXd* J) {
        return prob.residuals(p, r, J);
      };
      const int np = prob.fit_bias ? 12 : 9;
      const auto start_at = [&](double scale) {
        Eigen::VectorXd p = Eigen::VectorXd::Zero(np);
        p[0] = p[4] = p[8] = scale;
        if (prob.fit_bias) p.segment<3>(9) = prob.rest_bias;
        return p;
      };
      // A coarse scan of the common scale, then the full fit from the best.
      double best_scale = s0, best_cost = std::numeric_limits<double>::infinity();
      for (double m : {0.5, 0.7, 1.0, 1.4, 2.0}) {
        Eigen::VectorXd r;
        if (f(start_at(s0 * m), r, nullptr) && r.squaredNorm() < best_cost) {
          best_cost = r.squaredNorm();
          best_scale = s0 * m;
        }
      }
      const detail::LmResult lm = detail::levenberg_marquardt(f, start_at(best_scale), o.max_iterations);
      if (lm.failed) {
        sum.warnings.push_back("the gyroscope fit failed numerically");
        converged = false;
      } else {
        const Eigen::Matrix3d M = prob.matrix(lm.x);
        const Eigen::Vector3d og = prob.bias(lm.x);
        SensorCalibration gyr;
        gyr.kind = SensorKind::gyro;
        gyr.unit = "rad/s";
        gyr.model = prob.fit_bias ? "static-affine" : "static-affine-rest-bias";
        gyr.map.M = M;
        gyr.map.b = -M * og;
        Eigen::VectorXd r;
        f(lm.x, r, nullptr);
        std::vector<Eigen::Vector3d> e;
        for (std::size_t q = 0; q < prob.segments.size(); ++q) {
          const auto& s = prob.segments[q];
          e.push_back(r.segment<3>(static_cast<Eigen::Index>(3 * q)) / (series.t_s[s.last] - series.t_s[s.first]));
          gyr.samples += s.last - s.first + 1;
        }
        gyr.residual = residual_of(e);
        sum.gyro_rms_rad = std::sqrt(r.squaredNorm() / static_cast<double>(prob.segments.size()));
        sum.gyro_iterations = lm.iterations;
        sum.gyro_fitted = true;
        nlohmann::ordered_json dir;
        dir["rms"] = sum.gyro_rms_rad;
        dir["segments"] = prob.segments.size();
        gyr.extra["residual_direction_rad"] = dir.dump();
        const bool fit_bias = prob.fit_bias;
        const Eigen::Vector3d rest_bias = prob.rest_bias;
        gyr.extra["stddev"] = stddev_json(lm, [fit_bias, rest_bias](const Eigen::VectorXd& p) {
          const Eigen::Matrix3d Mp = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p.data());
          const Eigen::Vector3d ob = fit_bias ? Eigen::Vector3d(p.segment<3>(9)) : rest_bias;
          Eigen::VectorXd c(12);
          for (int i = 0; i < 3; ++i) c.segment<3>(3 * i) = Mp.row(i).transpose();
          c.segment<3>(9) = -Mp * ob;
          return c;
        });
        if (gyr.extra["stddev"].empty()) gyr.extra.erase("stddev");
        gyr.extra["triad_form"] = triad_json(gyr.map, "counts");
        if (const auto m = static_cast<double>(lm.residuals); m > static_cast<double>(np)) {
          // A column of M_g multiplies one raw axis: only turns about that axis fix it.
          const Eigen::MatrixXd C = covariance(lm.JtJ, 2 * lm.cost / (m - np));
          const double scale = M.diagonal().cwiseAbs().mean();
          for (int j = 0; j < 3; ++j) {
            double worst = 0;
            for (int i = 0; i < 3; ++i) worst = std::max(worst, std::sqrt(std::max(C(3 * i + j, 3 * i + j), 0.0)));
            if (worst > kGyroColumnSigmaLimitRel * scale)
              sum.warnings.push_back(fmt::format("{}: turns about {} not determined (sigma {:.3g} % of the scale): turn "
                                                 "the IMU about {} between poses",
                                                 o.gyro_name, kAxis[j], 100 * worst / scale, kAxis[j]));
          }
        }
        out.calibration.sensors[o.gyro_name] = gyr;
        if (!lm.converged) {
          sum.warnings.push_back("the gyroscope fit did not converge");
          converged = false;
        }
      }
    }
  }

  nlohmann::ordered_json info;
  info["method"] = "static-multi-position";
  info["poses"] = sum.poses.size();
  info["window_s"] = o.detector.window_s;
  info["init_rest_s"] = sum.init_rest_s;
  info["init_rest_detected"] = sum.init_rest_detected;
  info["threshold_factor"] = sum.threshold_factor;
  info["accel_rms_m_s2"] = sum.accel_rms_m_s2;
  if (sum.gyro_fitted) {
    info["gyro_bias"] = std::string(to_string(o.gyro_bias));
    info["gyro_direction_rms_rad"] = sum.gyro_rms_rad;
  }
  out.calibration.extra["static_calibration"] = info.dump();
  {
    const auto& f = o.detector.threshold_factors;
    sum.options_used = fmt::format(
        "initial rest {:.1f} s ({}), variance window {:g} s, threshold {:g}·σ²_rest (of {:g}..{:g}), poses of "
        "{:g} s or more: {} (at least {}), {}, gyro bias {}, gravity {:g} m/s^2",
        sum.init_rest_s, sum.init_rest_detected ? "detected" : "given", o.detector.window_s, sum.threshold_factor,
        *std::min_element(f.begin(), f.end()), *std::max_element(f.begin(), f.end()), o.detector.min_pose_s,
        sum.poses.size(), o.min_poses,
        o.samples_per_pose > 0 ? fmt::format("{} central samples per pose", o.samples_per_pose)
                               : std::string("one mean per pose"),
        to_string(o.gyro_bias), o.gravity_m_s2);
  }
  sum.termination = converged ? Termination::converged : Termination::max_iterations;
  sum.message = converged ? "converged" : "did not converge";
  sum.calibration = out.calibration;
  return out;
}

std::string StaticCalibrationSummary::brief() const {
  std::string s = fmt::format(
      "static calibration: {} ({} samples at {:.1f} Hz, {} poses at threshold {}·σ²_rest); "
      "accel rms {:.4g} m/s^2",
      to_string(termination), samples, rate_hz, poses.size(), threshold_factor, accel_rms_m_s2);
  if (gyro_fitted) s += fmt::format("; gyro {} segments, direction rms {:.3g} mrad", gyro_segments, gyro_rms_rad * 1e3);
  if (!usable() && !message.empty()) s += ": " + message;
  return s;
}

std::string StaticCalibrationSummary::full() const {
  std::string s = brief() + "\n";
  for (const auto& [name, c] : calibration.sensors) {
    const TriadForm f = triad_form(c.map);
    s += fmt::format("\n{} ({}): calibrated = M·raw + b\n", name, c.unit);
    for (int i = 0; i < 3; ++i)
      s += fmt::format("  M[{}] = {:14.7e} {:14.7e} {:14.7e}   b = {:12.6g}\n", i, c.map.M(i, 0), c.map.M(i, 1),
                       c.map.M(i, 2), c.map.b[i]);
    s += fmt::format("  as T·K·(raw − bias): scale {:.7e} {:.7e} {:.7e}; bias {:.2f} {:.2f} {:.2f} counts\n",
                     f.scale[0], f.scale[1], f.scale[2], f.bias_counts[0], f.bias_counts[1], f.bias_counts[2]);
    s += fmt::format(
        "  misalignment T (mrad off-diagonal): [{:.3f} {:.3f} {:.3f}; {:.3f} {:.3f} {:.3f}; {:.3f} {:.3f} {:.3f}]\n",
        1e3 * f.T(0, 0) - 1e3, 1e3 * f.T(0, 1), 1e3 * f.T(0, 2), 1e3 * f.T(1, 0), 1e3 * f.T(1, 1) - 1e3,
        1e3 * f.T(1, 2), 1e3 * f.T(2, 0), 1e3 * f.T(2, 1), 1e3 * f.T(2, 2) - 1e3);
  }
  s += "\npose  first_sample  samples  |g| residual (m/s^2)\n";
  for (std::size_t p = 0; p < poses.size(); ++p)
    s += fmt::format("{:4}  {:12}  {:7}  {:+.5f}\n", p, poses[p].interval.begin, poses[p].interval.size(),
                     poses[p].accel_residual_m_s2);
  return s;
}

}  // namespace imucal
