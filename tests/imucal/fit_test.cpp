// System test of the closed-form calibration on synthetic runs: known truth in,
// the fit must recover it within the foundation's acceptance limits.
#include <gtest/gtest.h>

#include <imucal/fit.hpp>
#include <imucal/synthetic.hpp>

using namespace imucal;

namespace {
// Acceptance limits (issue: foundation). The noise floor is far below them: e.g.
// the gyro scale's standard error is ≈ σ_ref / (|ω|·√N) ≈ 8e-3 / (1.5·√22500) ≈ 40 ppm.
constexpr double kScalePpm = 1000.0;
constexpr double kMisalignRad = 1e-3;
constexpr double kGyroOffset = 1e-3;   // rad/s
constexpr double kAccelOffset = 0.01;  // m/s²
constexpr double kLeverArmM = 1e-3;

SyntheticOptions realistic_options(std::uint64_t seed) {
  SyntheticOptions o;
  o.seed = seed;
  o.sensors = default_imu_truth(seed);
  o.sensors.erase("comp");
  o.schedule = multi_rate_schedule(90.0);
  o.encoder_x = realistic_encoder(0.15, 0.3);
  o.encoder_y = realistic_encoder(0.15, 1.7);
  o.base_tilt_rad = Eigen::Vector2d(1.5e-3, -0.8e-3);
  return o;
}
}  // namespace

TEST(Fit, RecoversTruthOnRealisticSyntheticRun) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const SyntheticRun run = generate_synthetic_run(realistic_options(seed));
    ASSERT_GE(run.log.rows(), 60u * 250u);
    const auto result = fit_calibration(run.log);
    ASSERT_TRUE(result) << result.error().what();
    EXPECT_TRUE(result->summary.usable()) << result->summary.full();
    const Calibration& cal = result->calibration;
    ASSERT_EQ(cal.sensors.size(), 4u);
    std::cout << "seed " << seed << "\n" << truth_comparison_table(cal, run.truth);
    for (const auto& [name, est] : cal.sensors) {
      const auto& truth = run.truth.sensors.at(name);
      const AffineError e = compare(est.map, truth.map);
      // Residuals first: they must be at the noise level, not at a model error.
      EXPECT_LT(est.residual.rms.maxCoeff(), est.kind == SensorKind::gyro ? 0.02 : 0.1) << name;
      EXPECT_LT(e.max_scale_ppm(), kScalePpm) << name << " seed " << seed;
      EXPECT_LT(e.max_misalign_rad(), kMisalignRad) << name << " seed " << seed;
      EXPECT_LT(e.max_offset(), est.kind == SensorKind::gyro ? kGyroOffset : kAccelOffset) << name << " seed " << seed;
      if (est.kind == SensorKind::accel) {
        ASSERT_TRUE(est.lever_arm_m.has_value());
        EXPECT_LT((*est.lever_arm_m - *truth.lever_arm_m).cwiseAbs().maxCoeff(), kLeverArmM) << name;
      }
    }
    // The 0.15° encoder error is 2.6 mrad of angle; a tenth of it may leak into the tilt.
    EXPECT_LT((cal.base_tilt_rad - run.truth.base_tilt_rad).cwiseAbs().maxCoeff(), 0.5e-3);
  }
}

TEST(Fit, ReportsMissingColumnsAsInvalidData) {
  RunLog log;
  log.set("t", {0.0, 0.004});
  const auto r = fit_calibration(log);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::invalid_data);
  EXPECT_NE(r.error().message.find("x_angle_meas"), std::string::npos);
}
