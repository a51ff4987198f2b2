#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include <gimbal/identification.hpp>
#include <gimbal/profile.hpp>

namespace gimbal {
namespace {

constexpr double kFs = 250.0;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

RateLoopModel known_model() {
  RateLoopModel m;
  m.gain = 0.98;
  m.wn_rad_s = kTwoPi * 18.0;
  m.zeta = 0.8;
  m.delay_s = 2.5e-3;
  return m;
}

Multisine test_multisine() {
  MultisineOptions o;
  o.period_s = 1.0;
  o.lines_hz = multisine_lines(1.0, 60.0, 24);
  o.peak_accel_rad_s2 = 20.0;
  o.offset_rad_s = 0.5;
  return make_multisine(o);
}

// Steady-state samples of u (the multisine) and y = H u, exactly: each line through H.
void through(const Multisine& ms, const RateLoopModel& m, std::size_t n, std::vector<double>& u,
             std::vector<double>& y) {
  u.assign(n, 0.0);
  y.assign(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) / kFs;
    u[k] = ms.rate(t);
    y[k] = m.gain * ms.offset_rad_s;
    for (std::size_t i = 0; i < ms.lines_hz.size(); ++i) {
      const auto h = m.response(ms.lines_hz[i]);
      y[k] +=
          ms.amplitude_rad_s[i] * std::abs(h) * std::cos(kTwoPi * ms.lines_hz[i] * t + ms.phase_rad[i] + std::arg(h));
    }
  }
}

TEST(Identification, MultisineHitsItsPeakAccelerationAndItsLines) {
  const Multisine ms = test_multisine();
  EXPECT_NEAR(ms.peak_accel_rad_s2, 20.0, 1e-9);
  ASSERT_GE(ms.lines_hz.size(), 15u);
  for (double f : ms.lines_hz) EXPECT_NEAR(f, std::round(f), 1e-12);
  // Equal acceleration per line above the corner: A·f constant.
  const std::size_t last = ms.lines_hz.size() - 1;
  EXPECT_NEAR(ms.amplitude_rad_s[last] * ms.lines_hz[last], ms.amplitude_rad_s[last - 1] * ms.lines_hz[last - 1], 1e-9);
  // A numerical derivative of rate() agrees with accel().
  const double t = 0.3137, dt = 1e-6;
  EXPECT_NEAR((ms.rate(t + dt) - ms.rate(t - dt)) / (2 * dt), ms.accel(t), 1e-4);
  MultisineOptions bad;
  bad.lines_hz = {2.5};
  EXPECT_TRUE(bad.validate().has_value());
  bad.lines_hz = {200.0};
  EXPECT_TRUE(bad.validate().has_value());
}

TEST(Identification, RecoversAKnownTransferFunctionExactly) {
  const RateLoopModel truth = known_model();
  const Multisine ms = test_multisine();
  std::vector<double> u, y;
  through(ms, truth, 3 * 250, u, y);
  auto frf = estimate_frf(u, y, kFs, 250, ms.lines_hz);
  ASSERT_TRUE(frf) << frf.error().what();
  for (const auto& p : *frf) {
    EXPECT_NEAR(std::abs(p.h - truth.response(p.f_hz)), 0.0, 1e-9) << p.f_hz << " Hz";
    EXPECT_NEAR(p.coherence, 1.0, 1e-9);
  }
  auto fit = fit_rate_loop(*frf);
  ASSERT_TRUE(fit) << fit.error().what();
  EXPECT_NEAR(fit->gain, truth.gain, 1e-6);
  EXPECT_NEAR(fit->wn_rad_s, truth.wn_rad_s, 1e-5 * truth.wn_rad_s);
  EXPECT_NEAR(fit->zeta, truth.zeta, 1e-6);
  EXPECT_NEAR(fit->delay_s, truth.delay_s, 1e-8);
  EXPECT_NEAR(fit->bandwidth_hz, second_order_bandwidth_hz(truth.wn_rad_s, truth.zeta), 1e-5);
}

TEST(Identification, NoisyRecordGivesSigmasThatCoverTheError) {
  const RateLoopModel truth = known_model();
  const Multisine ms = test_multisine();
  std::vector<double> u, y;
  through(ms, truth, 6 * 250, u, y);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 0.003);  // rad/s on the measured rate, ~ the sim's
  for (double& v : y) v += noise(rng);
  auto frf = estimate_frf(u, y, kFs, 250, ms.lines_hz);
  ASSERT_TRUE(frf);
  for (const auto& p : *frf) EXPECT_LT(p.coherence, 1.0);
  auto fit = fit_rate_loop(*frf);
  ASSERT_TRUE(fit) << fit.error().what();
  const double bw = second_order_bandwidth_hz(truth.wn_rad_s, truth.zeta);
  // Within 4σ, and the σ small enough for a 5 % acceptance.
  EXPECT_NEAR(fit->bandwidth_hz, bw, 4 * fit->bandwidth_sigma_hz);
  EXPECT_LT(fit->bandwidth_sigma_hz, 0.04 * bw);
  EXPECT_NEAR(fit->delay_s, truth.delay_s, 4 * fit->sigma[3]);
  EXPECT_LT(fit->sigma[3], 0.04 * truth.delay_s);
  EXPECT_GT(fit->sigma[3], 0.0);
}

TEST(Identification, RefusesTooLittleData) {
  std::vector<double> u(300, 1.0), y(300, 1.0);
  const std::vector<double> lines = {1.0, 2.0};
  EXPECT_FALSE(estimate_frf(u, y, kFs, 250, lines).has_value());  // one period only
  std::vector<FrfPoint> two(2);
  EXPECT_FALSE(fit_rate_loop(two).has_value());
}

TEST(Identification, PeakAccelOfARampIsItsSlope) {
  std::vector<double> w(500);
  for (std::size_t i = 0; i < w.size(); ++i) w[i] = 3.0 * static_cast<double>(i) / kFs;
  EXPECT_NEAR(peak_accel(w, kFs), 3.0, 1e-9);
}

// A noisy sine of 2 Hz and 3 rad/s over 4 periods: A·ω = 37.7 rad/s², the noise
// (0.005 rad/s per sample, the sim's 0.3 deg/s) averaged and band-limited out of the peak.
TEST(Identification, PeriodicPeakAccelSeesThroughTheNoise) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 0.005);
  std::vector<double> y(4 * 250);
  for (std::size_t k = 0; k < y.size(); ++k)
    y[k] = 1.0 + 3.0 * std::sin(kTwoPi * 2.0 * static_cast<double>(k) / kFs) + noise(rng);
  const double want = 3.0 * kTwoPi * 2.0;
  EXPECT_NEAR(periodic_peak_accel(y, kFs, 250, 100.0), want, 0.02 * want);
  // The sample differences alone are off by the noise: 0.005·√2·250 ≈ 1.8 rad/s² per sample.
  EXPECT_GT(std::abs(peak_accel(y, kFs) - want), 0.02 * want);
}

// The sim's rate loop from its parameters: the PI's integral makes the DC gain 1;
// with the default gains ki/kp = 1/τ_m cancels the motor pole, leaving about one
// pole at ω_nl·kp/(1000·τ_m) + 1/τ_m + β − 1/τ_m ≈ 90.6 rad/s (14.4 Hz).
TEST(Identification, SimRateLoopTruthFollowsTheServoPhysics) {
  const ServoModelOptions o;
  EXPECT_NEAR(std::abs(sim_rate_loop_response(o, 0.01)), 1.0, 1e-3);
  double f3 = 0.0;
  for (double f = 0.5; f < 100.0; f += 0.01)
    if (std::abs(sim_rate_loop_response(o, f)) < 1.0 / std::sqrt(2.0)) {
      f3 = f;
      break;
    }
  EXPECT_NEAR(f3, 90.6 / kTwoPi, 0.1 * 90.6 / kTwoPi);
  // A stiffer loop is faster.
  ServoModelOptions stiff = o;
  stiff.rate_gains.kp *= 2.0;
  EXPECT_GT(std::abs(sim_rate_loop_response(stiff, f3)), std::abs(sim_rate_loop_response(o, f3)));
}

ServoCapability capability() {
  ServoCapability c;
  c.accel_limit_rad_s2 = 2000.0 * kDegToRad;
  c.rate_limit_rad_s = 600.0 * kDegToRad;
  c.bandwidth_hz = 14.0;
  return c;
}

std::vector<ProfileIssue> check_text(std::string_view text) {
  auto p = parse_profile(text, "p.txt");
  EXPECT_TRUE(p) << (p ? "" : p.error().what());
  if (!p) return {};
  return check_profile(*p, capability(), capability());
}

TEST(ProfileCheck, PassesTheRecommendedProfile) {
  auto p = read_profile(std::string(GIMBALCAL_SOURCE_DIR) + "/examples/profiles/calibration.txt");
  ASSERT_TRUE(p) << p.error().what();
  const auto issues = check_profile(*p, capability(), capability());
  EXPECT_TRUE(issues.empty()) << issues.front().what;
}

TEST(ProfileCheck, FlagsARampOverTheAccelerationLimit) {
  // Row 2: 0 -> 100 deg/s in 0.04 s = 2500 deg/s^2 > 2000; row 3 back down in 0.1 s = 1000: fine.
  const auto issues = check_text("PERIODIC\n1 rate 0 rate 0 1\n2 rate 100 rate 0 0.04\n3 rate 0 rate 0 0.1\n");
  ASSERT_FALSE(issues.empty());
  bool ramp = false;
  for (const auto& i : issues) {
    EXPECT_EQ(i.row, 2u);
    EXPECT_EQ(i.axis, 'x');
    EXPECT_EQ(i.line, 3u);
    if (i.what.find("ramp 2500 deg/s^2") != std::string::npos) ramp = true;
  }
  EXPECT_TRUE(ramp) << issues.front().what;
  // 0.04 s also asks for 12.5 Hz: below 14 Hz, so no bandwidth complaint.
  for (const auto& i : issues) EXPECT_EQ(i.what.find("bandwidth"), std::string::npos) << i.what;
}

TEST(ProfileCheck, FlagsRateChangesFasterThanTheBandwidth) {
  const auto issues = check_text("PERIODIC\nrepeat 3\n1 rate 10 rate 0 0.02\n2 rate 20 rate 0 0.02\n");
  ASSERT_EQ(issues.size(), 2u);  // rows 1 and 2 (the repeat's wrap is row 1 again)
  EXPECT_NE(issues[0].what.find("25.0 Hz"), std::string::npos) << issues[0].what;
}

TEST(ProfileCheck, FlagsAnAngleMoveTooShortForTheAccelerationLimit) {
  // 90 deg at 2000 deg/s^2 takes at least 2*sqrt(90/2000) = 0.424 s.
  const auto issues = check_text("PERIODIC\n1 angle 0 angle 0 1\n2 angle 90 angle 0 0.3\n3 angle 0 angle 0 0.5\n");
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].row, 2u);
  EXPECT_NE(issues[0].what.find("0.424 s"), std::string::npos) << issues[0].what;
}

TEST(ProfileCheck, SeqRateRampsAreOneIssuePerRun) {
  // 250 Hz, steps of 10 deg/s per sample = 2500 deg/s^2 over samples 2..5, then steady.
  const auto issues = check_text("SEQ_RATE\n1 0 0\n2 10 0\n3 20 0\n4 30 0\n5 40 0\n6 40 0\n7 40 0\n");
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].row, 2u);
  EXPECT_NE(issues[0].what.find("samples 2..5"), std::string::npos) << issues[0].what;
}

}  // namespace
}  // namespace gimbal
