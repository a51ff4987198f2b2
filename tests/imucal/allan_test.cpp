// Allan deviation and the IEEE 952 noise terms on synthetic noise of known terms.

#include <gtest/gtest.h>

#include <cmath>
#include <imucal/allan.hpp>
#include <nlohmann/json.hpp>

namespace {

using imucal::allan_deviation;
using imucal::fit_noise_terms;

TEST(AllanDeviation, WhiteNoiseFallsAsInverseRootTau) {
  constexpr double kRateHz = 100, kDensity = 0.01;  // unit/√Hz
  const auto x = imucal::synthetic_noise({kDensity, 0, 0, 5.0}, kRateHz, 200000, 3);
  const auto c = allan_deviation(x, kRateHz);
  ASSERT_GT(c.tau_s.size(), 20u);
  EXPECT_DOUBLE_EQ(c.tau_s.front(), 1.0 / kRateHz);
  for (std::size_t i = 0; i < c.tau_s.size(); ++i) {
    const double expected = kDensity / std::sqrt(c.tau_s[i]);
    // 4σ of the IEEE 952 cluster-count error (the mean 5.0 must not leak in).
    EXPECT_NEAR(c.adev[i] / expected, 1.0, 4 * c.rel_err[i]) << "tau " << c.tau_s[i];
  }
  // Largest τ: a tenth of the record.
  EXPECT_LE(c.tau_s.back(), 0.1 * 200000 / kRateHz);
}

TEST(AllanDeviation, RandomWalkRisesAsRootTauOverThree) {
  constexpr double kRateHz = 10, kWalk = 1e-3;
  constexpr std::size_t kN = 100000;
  const auto x = imucal::synthetic_noise({0, 0, kWalk, 0}, kRateHz, kN, 4);
  const auto c = allan_deviation(x, kRateHz);
  // A random walk's ADEV has far fewer degrees of freedom than the IEEE 952
  // cluster count says (that formula is for white noise), and one realisation's
  // curve wanders as a whole: check up to 1 % of the record, within 15 %. Below
  // 10 samples the sampled walk is not the continuous one: σ²(mτ0) = K²τ0(2m²+1)/(6m).
  for (std::size_t i = 0; i < c.tau_s.size(); ++i) {
    if (c.tau_s[i] > 0.01 * kN / kRateHz) break;
    if (c.tau_s[i] < 10 / kRateHz) continue;
    EXPECT_NEAR(c.adev[i] / (kWalk * std::sqrt(c.tau_s[i] / 3)), 1.0, 0.15) << c.tau_s[i];
  }
}

// 24 h at 10 Hz (864 000 samples) with the crossovers at 1 s (white → flicker) and
// 30 s (flicker → random walk). Monte Carlo over 20 seeds: the estimates scatter by
// 0.3 % (N), 0.5 % (B), 2.3 % (K) 1σ, so the 10 % is ≥ 4σ for each.
constexpr double kTolRel = 0.10;

TEST(NoiseTerms, RecoversWhiteBiasInstabilityAndRandomWalkWithinTenPercent) {
  constexpr double kRateHz = 10;
  const imucal::NoiseTruth truth{1.0e-3, 1.506e-3, 3.16e-4, 0.02};
  const auto x = imucal::synthetic_noise(truth, kRateHz, 24 * 3600 * 10, 2024);
  const auto c = allan_deviation(x, kRateHz);
  const auto t = fit_noise_terms(c);
  // The model fits the curve to its statistical scatter.
  EXPECT_LT(t.fit_rms_rel, 0.1);
  EXPECT_NEAR(t.white.value / truth.white, 1.0, kTolRel);
  EXPECT_NEAR(t.bias_instability.value / truth.bias_instability, 1.0, kTolRel);
  EXPECT_NEAR(t.random_walk.value / truth.random_walk, 1.0, kTolRel);
  // No quantisation was simulated: at most a trace, < 3 % of the variance at τ0.
  const double tau0 = 1 / kRateHz;
  EXPECT_LT(3 * std::pow(t.quantisation.value / tau0, 2), 0.03 * std::pow(truth.white, 2) / tau0);
  // The 95 % intervals hold the truth and are not absurdly wide.
  for (const auto& [term, true_value] : {std::pair{t.white, truth.white},
                                         {t.bias_instability, truth.bias_instability},
                                         {t.random_walk, truth.random_walk}}) {
    EXPECT_LE(term.ci95_low, true_value);
    EXPECT_GE(term.ci95_high, true_value);
    EXPECT_LT(term.ci95_high - term.ci95_low, 0.5 * true_value);
  }
  std::printf("N %.4g (%.4g..%.4g)  B %.4g (%.4g..%.4g)  K %.4g (%.4g..%.4g)\n", t.white.value, t.white.ci95_low,
              t.white.ci95_high, t.bias_instability.value, t.bias_instability.ci95_low, t.bias_instability.ci95_high,
              t.random_walk.value, t.random_walk.ci95_low, t.random_walk.ci95_high);
}

TEST(NoiseTerms, AbsentTermsAreNotSignificant) {
  constexpr double kRateHz = 50;
  const auto x = imucal::synthetic_noise({2e-3, 0, 0, 0}, kRateHz, 100000, 8);
  const auto t = fit_noise_terms(allan_deviation(x, kRateHz));
  EXPECT_NEAR(t.white.value / 2e-3, 1.0, 0.02);
  EXPECT_GT(t.white.ci95_low, 0.0);
  // Pure white noise: the scatter of the last few clusters may fit a small B or
  // K, but their 95 % intervals reach zero.
  EXPECT_EQ(t.bias_instability.ci95_low, 0.0);
  EXPECT_EQ(t.random_walk.ci95_low, 0.0);
}

TEST(NoiseCharacterisation, WritesTheNoiseBlockPerAxis) {
  constexpr double kRateHz = 100;
  std::vector<Eigen::Vector3d> s(20000);
  const auto x = imucal::synthetic_noise({1e-3, 0, 0, 0.1}, kRateHz, s.size(), 1);
  const auto y = imucal::synthetic_noise({2e-3, 0, 0, 0.2}, kRateHz, s.size(), 2);
  const auto z = imucal::synthetic_noise({3e-3, 0, 0, 0.3}, kRateHz, s.size(), 3);
  for (std::size_t i = 0; i < s.size(); ++i) s[i] = {x[i], y[i], z[i]};
  auto c = imucal::characterise_noise(s, kRateHz);
  c.sensor = "gyr1";
  c.unit = "rad/s";
  const auto j = nlohmann::json::parse(c.json());
  EXPECT_EQ(j["unit"], "rad/s");
  EXPECT_EQ(j["noise_density"]["unit"], "rad/s/sqrt(Hz)");
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(j["noise_density"]["value"][a].get<double>() / (1e-3 * (a + 1)), 1.0, 0.05);
    EXPECT_NEAR(j["mean"][a].get<double>(), 0.1 * (a + 1), 1e-3);
  }
  EXPECT_EQ(j["adev"]["tau_s"].size(), j["adev"]["x"].size());
}

TEST(AllanDeviation, RejectsABadRate) {
  const std::vector<double> x(100, 0.0);
  EXPECT_THROW(allan_deviation(x, 0.0), std::invalid_argument);
  EXPECT_TRUE(allan_deviation(std::vector<double>(5, 0.0), 10.0).tau_s.empty());
}

}  // namespace
