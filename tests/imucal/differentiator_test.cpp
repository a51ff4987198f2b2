// The smoothing differentiator on encoder-like data: exactness on polynomials,
// and the noise figures its header promises on quantised angles.
#include <gtest/gtest.h>

#include <cmath>
#include <imucal/differentiator.hpp>
#include <imucal/encoder.hpp>
#include <imucal/kinematics.hpp>
#include <numeric>
#include <random>

using namespace imucal;

namespace {
std::vector<double> uniform_time(std::size_t n, double dt) {
  std::vector<double> t(n);
  for (std::size_t i = 0; i < n; ++i) t[i] = static_cast<double>(i) * dt;
  return t;
}
double rms(const std::vector<double>& a, const std::vector<double>& b, std::size_t skip) {
  double s = 0;
  for (std::size_t i = skip; i + skip < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s / static_cast<double>(a.size() - 2 * skip));
}
}  // namespace

TEST(Differentiator, ExactOnPolynomialsOfItsOrderIncludingTheEnds) {
  for (int order : {2, 3})
  for (bool jitter : {false, true}) {
    const double c3 = order == 3 ? 0.5 : 0.0;
    auto t = uniform_time(500, 0.004);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-0.3e-3, 0.3e-3);
    if (jitter)
      for (auto& v : t) v += u(rng);  // receive-time jitter: the non-uniform path
    std::vector<double> x(t.size());
    for (std::size_t i = 0; i < t.size(); ++i) x[i] = 1 + 2 * t[i] - 3 * t[i] * t[i] + c3 * t[i] * t[i] * t[i];
    DifferentiatorOptions o;
    o.order = order;
    const auto d = smooth_derivatives(t, x, o);
    for (std::size_t i = 0; i < t.size(); ++i) {
      const double ti = t[i];
      ASSERT_NEAR(d.value[i], x[i], 1e-9) << "i=" << i << " jitter=" << jitter;
      ASSERT_NEAR(d.rate[i], 2 - 6 * ti + 3 * c3 * ti * ti, 1e-7) << "i=" << i << " jitter=" << jitter;
      ASSERT_NEAR(d.accel[i], -6 + 6 * c3 * ti, 1e-5) << "i=" << i << " jitter=" << jitter;
    }
  }
}

TEST(Differentiator, RateNoiseOnQuantisedEncoderMatchesTheory) {
  // 60 °/s through a 4096-count encoder with 0.06° transition noise.
  EncoderModel enc;
  enc.noise_rms_rad = 0.06 * kDegToRad;
  std::mt19937_64 rng(7);
  const double dt = 0.004, rate = 60 * kDegToRad;
  const auto t = uniform_time(5000, dt);
  std::vector<double> x(t.size()), truth(t.size(), rate);
  double unwrap = 0, prev = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    double a = enc.counts_to_rad(enc.read_counts(rate * t[i], &rng));
    if (i && a - prev < -kPi) unwrap += 2 * kPi;
    prev = a;
    x[i] = a + unwrap;
  }
  DifferentiatorOptions quadratic;
  quadratic.order = 2;
  const auto d = smooth_derivatives(t, x, quadratic);
  // σ of one reading: quantisation (step/√12) and transition noise combined.
  const double step = 2 * kPi / 4096;
  const double sigma = std::sqrt(step * step / 12 + enc.noise_rms_rad * enc.noise_rms_rad);
  const double m = 13.0;  // 0.1 s window at 4 ms: ±lround(12.5) samples
  const double predicted = sigma * std::sqrt(3.0 / (m * (m + 1) * (2 * m + 1))) / dt;
  const double measured = rms(d.rate, truth, 50);
  EXPECT_NEAR(measured / predicted, 1.0, 0.15) << "measured " << measured << " rad/s, predicted " << predicted;
  EXPECT_LT(measured, 0.5 * kDegToRad);  // well under a first difference's ~20 °/s

  DifferentiatorOptions cubic;
  cubic.order = 3;
  const double cubic_rms = rms(smooth_derivatives(t, x, cubic).rate, truth, 50);
  EXPECT_NEAR(cubic_rms / measured, 2.3, 0.3);  // the price of the cubic's lower bias
}

TEST(Differentiator, RejectsNonIncreasingTime) {
  std::vector<double> t = {0, 1, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10}, x(12, 0.0);
  EXPECT_THROW(smooth_derivatives(t, x), std::invalid_argument);
}

TEST(Differentiator, OptionsValidate) {
  DifferentiatorOptions o;
  EXPECT_TRUE(o.validate().empty());
  o.order = 7;
  EXPECT_FALSE(o.validate().empty());
}

// The effective kernels reproduce what the differentiator does to a rate and an
// acceleration: on a multi-tone angle (0.3–15 Hz, where the window's blur is large)
// the kernel applied to the true derivative matches the differentiator's output far
// better than the true derivative itself does.
TEST(Differentiator, EffectiveKernelsReproduceItsSmoothing) {
  const double dt = 0.004;
  const std::size_t n = 3000;
  const auto t = uniform_time(n, dt);
  const double f[] = {0.3, 1.1, 2.9, 5.3, 8.7, 15.0};
  const double amp[] = {1.0, 0.2, 0.05, 0.02, 0.01, 0.003};
  std::vector<double> x(n, 0.0), w(n, 0.0), a(n, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (int j = 0; j < 6; ++j) {
      const double p = 2 * kPi * f[j];
      x[i] += amp[j] * std::sin(p * t[i] + j);
      w[i] += amp[j] * p * std::cos(p * t[i] + j);
      a[i] -= amp[j] * p * p * std::sin(p * t[i] + j);
    }
  const DifferentiatorOptions o;
  const Derivatives d = smooth_derivatives(t, x, o);
  const EffectiveKernels k = effective_kernels(t, o);
  const auto apply = [&](const std::vector<double>& taps, const std::vector<double>& v) {
    const std::size_t h = taps.size() / 2;
    std::vector<double> out(n, 0.0);
    for (std::size_t i = h; i + h < n; ++i)
      for (std::size_t j = 0; j < taps.size(); ++j) out[i] += taps[j] * v[i + j - h];
    return out;
  };
  EXPECT_NEAR(std::accumulate(k.rate.begin(), k.rate.end(), 0.0), 1.0, 1e-12);
  EXPECT_NEAR(std::accumulate(k.accel.begin(), k.accel.end(), 0.0), 1.0, 1e-12);
  EXPECT_NEAR(static_cast<double>(k.rate.size()) * dt, o.rate_window_s, 1.5 * dt);
  EXPECT_NEAR(static_cast<double>(k.accel.size()) * dt, o.accel_window_s, 1.5 * dt);
  const std::size_t skip = 40;
  const double rate_blur = rms(d.rate, w, skip), rate_left = rms(d.rate, apply(k.rate, w), skip);
  const double accel_blur = rms(d.accel, a, skip), accel_left = rms(d.accel, apply(k.accel, a), skip);
  std::printf("rate: blur %.3g, after the kernel %.3g; accel: blur %.3g, after %.3g\n", rate_blur, rate_left,
              accel_blur, accel_left);
  // The rate kernel takes each increment as the trapezoid of two rate samples: a gain
  // error tan(x)/x, x = πfΔt (1.2 % at 15 Hz), on what the window lets through.
  EXPECT_LT(rate_left, 0.03 * rate_blur);
  EXPECT_LT(accel_left, 0.01 * accel_blur);
}
