#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <imucal/differentiator.hpp>
#include <stdexcept>

namespace imucal {

std::string DifferentiatorOptions::validate() const {
  if (!(order >= 2 && order <= 4)) return "differentiator order must be 2, 3 or 4";
  if (!(rate_window_s > 0) || !std::isfinite(rate_window_s)) return "rate_window_s must be > 0";
  if (!(accel_window_s > 0) || !std::isfinite(accel_window_s)) return "accel_window_s must be > 0";
  return {};
}

namespace {

// Half-width in samples for a window of `width_s` at median step `dt`, at least order/2+1.
int half_width(double width_s, double dt, int order, std::size_t n) {
  int m = static_cast<int>(std::lround(0.5 * width_s / dt));
  m = std::max(m, order / 2 + 1);
  const int max_m = static_cast<int>((n - 1) / 2);
  return std::min(m, max_m);
}

// Fits a degree-`order` polynomial in u = (t - t_c)/h to samples [lo, hi] and
// returns value, first and second derivative at t_c.
void local_fit(std::span<const double> t, std::span<const double> x, std::size_t lo, std::size_t hi,
               double t_c, double h, int order, double out[3]) {
  const int p = order + 1;
  Eigen::Matrix<double, 5, 5> A = Eigen::Matrix<double, 5, 5>::Zero();
  Eigen::Matrix<double, 5, 1> rhs = Eigen::Matrix<double, 5, 1>::Zero();
  double pw[5];
  for (std::size_t k = lo; k <= hi; ++k) {
    const double u = (t[k] - t_c) / h;
    pw[0] = 1;
    for (int j = 1; j < p; ++j) pw[j] = pw[j - 1] * u;
    for (int r = 0; r < p; ++r) {
      rhs[r] += pw[r] * x[k];
      for (int c = 0; c <= r; ++c) A(r, c) += pw[r] * pw[c];
    }
  }
  for (int r = 0; r < p; ++r)
    for (int c = r + 1; c < p; ++c) A(r, c) = A(c, r);
  const Eigen::VectorXd coef = A.topLeftCorner(p, p).ldlt().solve(rhs.head(p));
  out[0] = coef[0];
  out[1] = coef[1] / h;
  out[2] = 2.0 * coef[2] / (h * h);
}

// Savitzky–Golay weights for a centred window of half-width m, unit step:
// row d gives d-th derivative · d! scaling handled by the caller.
Eigen::MatrixXd centred_weights(int m, int order) {
  const int n = 2 * m + 1, p = order + 1;
  Eigen::MatrixXd V(n, p);
  for (int i = 0; i < n; ++i) {
    const double u = i - m;
    double pw = 1;
    for (int j = 0; j < p; ++j, pw *= u) V(i, j) = pw;
  }
  // (VᵀV)⁻¹Vᵀ: row j gives the j-th polynomial coefficient.
  return (V.transpose() * V).ldlt().solve(V.transpose());
}

// One pass: for every sample the chosen derivative(s) from a window of half-width m.
// `off_grid`: empty when every sample is on the grid, else its prefix count of steps
// off the grid (off_grid[i] counts the steps up to sample i), so that a window of a
// log with gaps still takes the fast path where it holds no gap.
void pass(std::span<const double> t, std::span<const double> x, int m, int order,
          const std::vector<std::uint32_t>& off_grid, double dt, std::vector<double>* value,
          std::vector<double>* rate, std::vector<double>* accel) {
  const std::size_t n = x.size();
  const Eigen::MatrixXd W = centred_weights(m, order);
  const double h = m * dt;
  for (std::size_t i = 0; i < n; ++i) {
    const bool interior = i >= static_cast<std::size_t>(m) && i + m < n;
    if (interior && (off_grid.empty() || off_grid[i + m] == off_grid[i - m])) {
      double c0 = 0, c1 = 0, c2 = 0;
      const double* xs = x.data() + (i - m);
      for (int k = 0; k < 2 * m + 1; ++k) {
        c0 += W(0, k) * xs[k];
        c1 += W(1, k) * xs[k];
        c2 += W(2, k) * xs[k];
      }
      if (value) (*value)[i] = c0;
      if (rate) (*rate)[i] = c1 / dt;
      if (accel) (*accel)[i] = 2.0 * c2 / (dt * dt);
      continue;
    }
    std::size_t lo = i >= static_cast<std::size_t>(m) ? i - m : 0;
    std::size_t hi = lo + 2 * m;
    if (hi >= n) {
      hi = n - 1;
      lo = hi - 2 * m;
    }
    double out[3];
    local_fit(t, x, lo, hi, t[i], h, order, out);
    if (value) (*value)[i] = out[0];
    if (rate) (*rate)[i] = out[1];
    if (accel) (*accel)[i] = out[2];
  }
}

// The median of the time steps; throws unless t increases strictly.
double median_step(std::span<const double> t) {
  if (t.size() < 2) throw std::invalid_argument("smooth_derivatives: too few samples");
  std::vector<double> steps(t.size() - 1);
  for (std::size_t i = 0; i + 1 < t.size(); ++i) {
    steps[i] = t[i + 1] - t[i];
    if (!(steps[i] > 0)) throw std::invalid_argument("smooth_derivatives: time must increase strictly");
  }
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  return steps[steps.size() / 2];
}

// Inclusive suffix sums: out[i] = Σ_{j ≥ i} v[j].
std::vector<double> suffix_sums(const std::vector<double>& v) {
  std::vector<double> out(v.size());
  double acc = 0;
  for (std::size_t i = v.size(); i-- > 0;) out[i] = acc += v[i];
  return out;
}

}  // namespace

EffectiveKernels effective_kernels(std::span<const double> t, const DifferentiatorOptions& options) {
  if (const auto err = options.validate(); !err.empty()) throw std::invalid_argument(err);
  const double dt = median_step(t);
  EffectiveKernels k;
  k.dt_s = dt;
  {
    // rate = Σ_j a_j·x_j = Σ_i A_i·(x_i − x_{i−1}), A_i = Σ_{j≥i} a_j, and the increment
    // x_i − x_{i−1} ≈ Δt·(ω_{i−1} + ω_i)/2.
    const int m = half_width(options.rate_window_s, dt, options.order, t.size());
    const Eigen::MatrixXd W = centred_weights(m, options.order);
    std::vector<double> a(2 * m + 1);
    for (int j = 0; j <= 2 * m; ++j) a[j] = W(1, j);  // ·1/Δt, and Δt from the increment cancels it
    const std::vector<double> A = suffix_sums(a);     // A[i] for i = 1..2m (A[0] = Σa = 0)
    k.rate.assign(2 * m + 1, 0.0);
    for (int i = 1; i <= 2 * m; ++i) k.rate[i - 1] += 0.5 * A[i], k.rate[i] += 0.5 * A[i];
  }
  {
    // accel = Σ_j b_j·x_j; two summations by parts give Σ_i C_i·(x_i − 2x_{i−1} + x_{i−2}),
    // C_i = Σ_{l≥i} B_l, B_l = Σ_{j≥l} b_j, and the second difference is Δt²·α_{i−1}
    // smoothed by a triangle of half-width Δt (three taps 1/12, 10/12, 1/12 match its
    // second moment).
    const int m = half_width(options.accel_window_s, dt, options.order, t.size());
    const Eigen::MatrixXd W = centred_weights(m, options.order);
    std::vector<double> b(2 * m + 1);
    for (int j = 0; j <= 2 * m; ++j) b[j] = 2.0 * W(2, j);  // ·1/Δt², cancelled as above
    const std::vector<double> B = suffix_sums(b);
    std::vector<double> B1(B.begin() + 1, B.end());  // B_l for l = 1..2m
    const std::vector<double> C = suffix_sums(B1);    // C[i-1] = C_i for i = 1..2m; C_1 = ΣB = 0
    std::vector<double> raw(2 * m + 1, 0.0);
    for (int i = 2; i <= 2 * m; ++i) raw[i - 1] = C[i - 1];  // C_i weights α at index i−1
    k.accel.assign(2 * m + 1, 0.0);
    for (int i = 0; i <= 2 * m; ++i) {
      if (raw[i] == 0.0) continue;
      k.accel[i] += raw[i] * (10.0 / 12.0);
      if (i > 0) k.accel[i - 1] += raw[i] / 12.0;
      if (i < 2 * m) k.accel[i + 1] += raw[i] / 12.0;
    }
  }
  return k;
}

Derivatives smooth_derivatives(std::span<const double> t, std::span<const double> x,
                               const DifferentiatorOptions& options) {
  if (const auto err = options.validate(); !err.empty()) throw std::invalid_argument(err);
  if (t.size() != x.size()) throw std::invalid_argument("smooth_derivatives: t and x differ in length");
  const std::size_t n = x.size();
  if (n < static_cast<std::size_t>(2 * (options.order / 2 + 1) + 1))
    throw std::invalid_argument("smooth_derivatives: too few samples for the polynomial order");
  const double dt = median_step(t);
  // Uniform when every stamp sits within 0.1 % of a step of the ideal grid.
  bool uniform = true;
  for (std::size_t i = 0; i < n && uniform; ++i)
    uniform = std::abs(t[i] - (t[0] + static_cast<double>(i) * dt)) <= 1e-3 * dt;

  // Else (a time base with gaps, or jittered stamps): per window, from the steps.
  std::vector<std::uint32_t> off_grid;
  if (!uniform) {
    off_grid.assign(n, 0);
    for (std::size_t i = 1; i < n; ++i)
      off_grid[i] = off_grid[i - 1] + (std::abs(t[i] - t[i - 1] - dt) > 1e-5 * dt ? 1 : 0);
  }

  Derivatives d;
  d.value.resize(n);
  d.rate.resize(n);
  d.accel.resize(n);
  const int m1 = half_width(options.rate_window_s, dt, options.order, n);
  const int m2 = half_width(options.accel_window_s, dt, options.order, n);
  pass(t, x, m1, options.order, off_grid, dt, &d.value, &d.rate, m1 == m2 ? &d.accel : nullptr);
  if (m1 != m2) pass(t, x, m2, options.order, off_grid, dt, nullptr, nullptr, &d.accel);
  return d;
}

}  // namespace imucal
