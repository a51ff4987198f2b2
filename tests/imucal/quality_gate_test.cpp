// The quality gate (quality_gate.hpp) on synthetic runs of a known truth: a sound
// calibration passes; a stuck axis and a 2° encoder error fitted without
// self-calibration fail, with the failing sensor and the reason named.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <imucal/fit.hpp>
#include <imucal/quality_gate.hpp>
#include <imucal/synthetic.hpp>
#include <imucal/validation.hpp>

#include "encoder_error_runs.hpp"

using namespace imucal;

namespace {

constexpr double kRunS = 90.0;
// A sound calibration's residual over the noise figure: 1 for white noise; the
// encoder-derived reference adds noise the differentiator colours (gyros up to 1.41
// on these runs), which the lag difference partly cancels. The gate's limit is 1.8.
constexpr double kGoodRatio = 1.5;

// The verdict of the fit of `fit_run` on the held-out `check_run`.
struct Gated {
  FitResult fit;
  GateVerdict verdict;
};

Gated gate(const RunLog& fit_run, const RunLog& check_run, const FitOptions& fo = {}) {
  auto fit = fit_calibration(fit_run, fo);
  EXPECT_TRUE(fit) << (fit ? "" : fit.error().what());
  if (!fit) return {};
  ValidationOptions vo;
  vo.use_encoder_correction = true;
  auto applied = apply_calibration(fit->calibration, check_run, vo);
  EXPECT_TRUE(applied) << (applied ? "" : applied.error().what());
  if (!applied) return {};
  auto v = quality_gate(fit->summary, *applied);
  EXPECT_TRUE(v) << (v ? "" : v.error().what());
  if (!v) return {};
  return {std::move(*fit), std::move(*v)};
}

double check_value(const GateVerdict& v, std::string_view sensor, std::string_view what) {
  for (const GateCheck& c : v.checks)
    if (c.sensor == sensor && c.what == what) return c.value;
  ADD_FAILURE() << "no check " << sensor << " " << what;
  return NAN;
}

// A run of the IMU of seed 11 (its truth), with the noise of `noise_seed`.
SyntheticOptions run_of_imu_11(std::uint64_t noise_seed) {
  SyntheticOptions o = test::encoder_run_options(noise_seed, kRunS);
  o.sensors = test::encoder_run_options(11, kRunS).sensors;
  return o;
}

// An IMU axis that reads a constant (a broken chip channel): every raw sample of it.
void stick(RunLog& log, const std::string& column) {
  RunLog::Column c = log.at(column);
  std::fill(c.begin(), c.end(), c[c.size() / 2]);
  log.set(column, std::move(c));
}

// An axis that reads only noise around a constant (a channel whose sensing element is
// gone): `counts` rms of white noise.
void kill(RunLog& log, const std::string& column, double counts) {
  RunLog::Column c = log.at(column);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, counts);
  const double mid = c[c.size() / 2];
  for (double& v : c) v = std::round(mid + n(rng));
  log.set(column, std::move(c));
}

}  // namespace

TEST(QualityGate, SoundCalibrationPassesWithWhiteResiduals) {
  const SyntheticRun a = generate_synthetic_run(run_of_imu_11(11));
  const SyntheticRun b = generate_synthetic_run(run_of_imu_11(12));
  const Gated g = gate(a.log, b.log);
  EXPECT_TRUE(g.verdict.pass) << g.verdict.table();
  // The residual is the sensor's white noise plus the reference's: its RMS over the
  // lag-difference noise figure is ≈ 1.
  for (const char* s : {"acc1", "acc2", "gyr1", "gyr2"})
    for (const char* ax : {"residual x / noise", "residual y / noise", "residual z / noise"}) {
      const double r = check_value(g.verdict, s, ax);
      EXPECT_GT(r, 0.9) << s << " " << ax;
      EXPECT_LT(r, kGoodRatio) << s << " " << ax << "\n" << g.verdict.table();
    }
  EXPECT_NE(g.verdict.table().find("quality gate: passed"), std::string::npos);
  EXPECT_TRUE(g.verdict.reasons().empty());
}

TEST(QualityGate, StuckAxisIsRefusedByTheFitNamingIt) {
  SyntheticRun a = generate_synthetic_run(run_of_imu_11(11));
  stick(a.log, "acc1_z");
  const auto fit = fit_calibration(a.log);
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().message.find("acc1_z reads"), std::string::npos) << fit.error().message;
  EXPECT_NE(fit.error().message.find("a stuck or broken axis"), std::string::npos);
}

TEST(QualityGate, DeadAxisFailsTheResidualCheckNamingTheSensorAndAxis) {
  SyntheticRun a = generate_synthetic_run(run_of_imu_11(11));
  SyntheticRun b = generate_synthetic_run(run_of_imu_11(12));
  kill(a.log, "acc1_z", 3.0);
  kill(b.log, "acc1_z", 3.0);
  const Gated g = gate(a.log, b.log);
  EXPECT_FALSE(g.verdict.pass);
  // Gravity (±9.8 m/s²) is left in the residual, against a noise of a few counts; the
  // sensors share τ and the tilt, so the broken one spoils the others' fit too, but
  // the motion no longer determines its own parameters.
  EXPECT_GT(check_value(g.verdict, "acc1", "residual z / noise"), 5.0) << g.verdict.table();
  EXPECT_GT(check_value(g.verdict, "acc1", "identified"), 0.0) << g.verdict.table();
  EXPECT_NE(g.verdict.reasons().find("acc1 residual z / noise: residual"), std::string::npos) << g.verdict.reasons();
  EXPECT_NE(g.verdict.reasons().find("acc1 identified: not determined by the motion: "), std::string::npos);
}

TEST(QualityGate, TwoDegreeEncoderErrorFailsWithoutSelfCalibrationAndPassesWithIt) {
  SyntheticOptions oa = run_of_imu_11(11), ob = run_of_imu_11(12);
  test::add_two_degree_encoder_error(oa);
  test::add_two_degree_encoder_error(ob);
  const SyntheticRun a = generate_synthetic_run(oa), b = generate_synthetic_run(ob);
  FitOptions off;
  off.encoder_harmonics = 0;
  const Gated bad = gate(a.log, b.log, off);
  EXPECT_FALSE(bad.verdict.pass) << bad.verdict.table();
  // Residuals 2.2–4.8 × the noise, above the gate's 1.8; the parameter σ (sandwich,
  // from the residuals' blocks) grow to 1000–3000 ppm and 2.7–4 mrad, above 200 and 0.5.
  for (const char* s : {"acc1", "acc2", "gyr1", "gyr2"}) {
    double worst = 0;
    for (const char* ax : {"residual x / noise", "residual y / noise", "residual z / noise"})
      worst = std::max(worst, check_value(bad.verdict, s, ax));
    EXPECT_GT(worst, 2.0) << s << "\n" << bad.verdict.table();
    EXPECT_GT(check_value(bad.verdict, s, "scale x σ"), 500.0) << s;
  }
  EXPECT_NE(bad.verdict.reasons().find("a model error"), std::string::npos);
  const Gated good = gate(a.log, b.log);
  EXPECT_TRUE(good.verdict.pass) << good.verdict.table();
}

TEST(QualityGate, InvalidLimitsAndMissingColumnsAreErrors) {
  GateLimits l;
  l.residual_to_noise_max = 0.5;
  EXPECT_NE(l.validate().find("residual_to_noise_max"), std::string::npos);
  FitSummary s;
  s.sensors["gyr1"].kind = SensorKind::gyro;
  const auto r = quality_gate(s, RunLog{}, l);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("residual_to_noise_max"), std::string::npos);
  const auto m = quality_gate(s, RunLog{});
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("gyr1_x_rad_s"), std::string::npos) << m.error().message;
}
