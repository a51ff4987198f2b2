// validate_calibration, apply_calibration and ImuCorrector against the fit itself.
#include <gtest/gtest.h>

#include <cmath>

#include <imucal/corrector.hpp>
#include <imucal/fit.hpp>
#include <imucal/sensors.hpp>
#include <imucal/synthetic.hpp>
#include <imucal/validation.hpp>

using namespace imucal;

namespace {
SyntheticOptions short_run(std::uint64_t noise_seed) {
  SyntheticOptions o;
  o.seed = noise_seed;
  o.sensors = default_imu_truth(7);
  o.sensors.erase("comp");
  for (auto& [n, s] : o.sensors) s.time_offset_s = 2e-3;
  o.schedule = multi_rate_schedule(24.0);
  return o;
}
}  // namespace

TEST(Validation, ReproducesTheFitResidualsOnTheFitRun) {
  const SyntheticRun run = generate_synthetic_run(short_run(1));
  const auto fit = fit_calibration(run.log);
  ASSERT_TRUE(fit && fit->summary.usable());
  const auto v = validate_calibration(fit->calibration, run.log);
  ASSERT_TRUE(v) << v.error().what();
  ASSERT_EQ(v->sensors.size(), 4u);
  for (const auto& [name, e] : v->sensors) {
    const auto& res = fit->calibration.sensors.at(name).residual;
    // Same samples, same reference (τ, lever arm, tilt): the figures agree closely.
    EXPECT_NEAR(e.errors.rms[0], res.rms[0], 0.02 * res.rms[0]) << name;
    EXPECT_NEAR(e.errors.mean_abs[2], res.mean_abs[2], 0.02 * res.mean_abs[2]) << name;
  }
  EXPECT_NE(v->table().find("gyr1"), std::string::npos);
}

TEST(Validation, AnotherRunOfTheSameImuHasNoiseLevelErrors) {
  const SyntheticRun a = generate_synthetic_run(short_run(1));
  const SyntheticRun b = generate_synthetic_run(short_run(2));
  const auto fit = fit_calibration(a.log);
  ASSERT_TRUE(fit);
  const auto v = validate_calibration(fit->calibration, b.log);
  ASSERT_TRUE(v);
  // Noise floor (reference ≈ 0.9 °/s, sensor noise): the seed's Table 4.2 reports
  // 0.02–0.04 rad/s and 0.2–0.3 m/s² mean absolute error; ours must be below.
  EXPECT_LT(v->sensors.at("gyr2").errors.mean_abs.maxCoeff(), 0.02);
  EXPECT_LT(v->sensors.at("acc2").errors.mean_abs.maxCoeff(), 0.1);
  ValidationOptions o;
  o.sensors = {"gyr9"};
  EXPECT_FALSE(validate_calibration(fit->calibration, b.log, o));
}

TEST(Validation, ApplyWritesCalibratedAndReferenceColumns) {
  const SyntheticRun run = generate_synthetic_run(short_run(3));
  const auto fit = fit_calibration(run.log);
  ASSERT_TRUE(fit);
  const auto out = apply_calibration(fit->calibration, run.log);
  ASSERT_TRUE(out) << out.error().what();
  EXPECT_EQ(out->rows(), run.log.rows());
  ASSERT_TRUE(out->has("gyr1_x_rad_s") && out->has("gyr1_ref_x_rad_s") && out->has("acc2_z_m_s2"));
  const auto& raw = run.log.at("gyr1_y");
  const std::size_t k = 1000;
  const auto& m = fit->calibration.sensors.at("gyr1").map;
  const double expect = m.M(1, 0) * run.log.at("gyr1_x")[k] + m.M(1, 1) * raw[k] + m.M(1, 2) * run.log.at("gyr1_z")[k] + m.b[1];
  EXPECT_DOUBLE_EQ(out->at("gyr1_y_rad_s")[k], expect);
  EXPECT_LT(std::abs(out->at("gyr1_y_rad_s")[k] - out->at("gyr1_ref_y_rad_s")[k]), 0.1);
}

TEST(ImuCorrector, AppliesTheCanonicalMapPerSample) {
  Calibration c;
  SensorCalibration s;
  s.kind = SensorKind::gyro;
  s.map.M = Eigen::Matrix3d::Identity() * 1e-3;
  s.map.M(0, 1) = 2e-5;
  s.map.b = Eigen::Vector3d(0.1, -0.2, 0.3);
  s.time_offset_s = 0.004;
  c.sensors["gyr2"] = s;
  c.sensors["other"] = s;
  const ImuCorrector corr(c);
  const auto g2_slot = ImuCorrector::slot("gyr2");
  ASSERT_TRUE(g2_slot) << g2_slot.error().what();
  const int g2 = *g2_slot;
  EXPECT_TRUE(corr.has(g2));
  EXPECT_FALSE(corr.has(*ImuCorrector::slot("gyr1")));
  EXPECT_FALSE(ImuCorrector::slot("other"));
  const std::int16_t raw[3] = {100, -200, 300};
  double out[3];
  corr.apply(g2, raw, out);
  EXPECT_DOUBLE_EQ(out[0], 1e-3 * 100 + 2e-5 * -200 + 0.1);
  EXPECT_DOUBLE_EQ(out[2], 1e-3 * 300 + 0.3);
  EXPECT_EQ(corr.time_offset_s(g2), 0.004);
  EXPECT_TRUE(std::isnan(corr.apply(*ImuCorrector::slot("acc1"), Eigen::Vector3d::Ones())[0]));
  EXPECT_FALSE(ImuCorrector::load("/nonexistent/cal.json"));
}

TEST(ImuCorrector, UnknownSensorNameIsAnErrorListingTheKnownOnes) {
  const auto s = ImuCorrector::slot("gyro1");
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, Errc::invalid_data);
  EXPECT_EQ(s.error().message, "unknown sensor \"gyro1\" (known: acc1, acc2, gyr1, gyr2, comp)");
  EXPECT_FALSE(ImuCorrector::slot(""));
  // Every known sensor has its own slot, its index in known_sensors().
  for (std::size_t i = 0; i < known_sensors().size(); ++i) {
    const auto k = ImuCorrector::slot(known_sensors()[i].name);
    ASSERT_TRUE(k) << k.error().what();
    EXPECT_EQ(*k, static_cast<int>(i));
  }
}

TEST(ImuCorrector, UnitIsTheCalibrationsPerSensor) {
  Calibration c;
  SensorCalibration g;
  g.kind = SensorKind::gyro;
  g.unit = "rad/s";
  g.map.M = Eigen::Matrix3d::Identity();
  c.sensors["gyr1"] = g;
  SensorCalibration m = g;  // a magnetometer fitted to unit field: not µT
  m.kind = SensorKind::mag;
  m.unit = "normalised";
  c.sensors["comp"] = m;
  SensorCalibration a = g;  // built in code without a unit: the kind's SI unit
  a.kind = SensorKind::accel;
  a.unit.clear();
  c.sensors["acc2"] = a;
  const ImuCorrector corr(c);
  EXPECT_EQ(corr.unit(*ImuCorrector::slot("gyr1")), "rad/s");
  EXPECT_EQ(corr.unit(*ImuCorrector::slot("comp")), "normalised");
  EXPECT_EQ(corr.unit(*ImuCorrector::slot("acc2")), "m/s^2");
  EXPECT_EQ(corr.unit(*ImuCorrector::slot("acc1")), "");  // known, not in the calibration
  EXPECT_EQ(corr.unit(-1), "");
  EXPECT_EQ(corr.unit(ImuCorrector::kSlots), "");
}
