// Encoder self-calibration inside the fit (FitOptions::encoder_harmonics): a run
// recorded with an uncompensated 2° encoder error still gives the sensor parameters
// of a perfect encoder, and the fit's own table corrects the encoder.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include <imucal/encoder_lut.hpp>
#include <imucal/fit.hpp>
#include <imucal/synthetic.hpp>

#include "encoder_error_runs.hpp"

using namespace imucal;

namespace {

struct Worst {
  double gyro_scale_ppm = 0, gyro_mis_mrad = 0, accel_scale_ppm = 0, accel_mis_mrad = 0;
};
Worst worst_errors(const Calibration& est, const Calibration& truth) {
  Worst w;
  for (const auto& [name, c] : est.sensors) {
    const AffineError e = compare(c.map, truth.sensors.at(name).map);
    const bool accel = c.kind == SensorKind::accel;
    double& s = accel ? w.accel_scale_ppm : w.gyro_scale_ppm;
    double& m = accel ? w.accel_mis_mrad : w.gyro_mis_mrad;
    s = std::max(s, e.max_scale_ppm());
    m = std::max(m, e.max_misalign_rad() * 1e3);
  }
  return w;
}

std::ostream& operator<<(std::ostream& os, const Worst& w) {
  return os << "gyro " << w.gyro_scale_ppm << " ppm / " << w.gyro_mis_mrad << " mrad, accel " << w.accel_scale_ppm
            << " ppm / " << w.accel_mis_mrad << " mrad";
}

// Absolute angle error left after correcting noise-free readings of a dense grid of
// true angles with `lut`, mean removed (the unobservable zero), deg rms.
double compensated_error_deg(const EncoderModel& enc, const EncoderLut& lut) {
  EncoderModel clean = enc;
  clean.noise_rms_rad = 0;
  std::vector<double> err;
  double mean = 0;
  for (int i = 0; i < 3600; ++i) {
    const double theta = 2 * kPi * i / 3600.0;
    const double reading = clean.counts_to_rad(clean.read_counts(theta, nullptr)) * kRadToDeg;
    double d = std::remainder(lut.correct_deg(reading) - theta * kRadToDeg, 360.0);
    err.push_back(d);
    mean += d;
  }
  mean /= static_cast<double>(err.size());
  double ss = 0;
  for (double d : err) ss += (d - mean) * (d - mean);
  return std::sqrt(ss / static_cast<double>(err.size()));
}

constexpr double kDurationS = 60.0;
constexpr std::uint64_t kSeed = 5;

}  // namespace

TEST(EncoderSelfCal, TwoDegreeRunIsAsAccurateAsAPerfectEncoder) {
  const SyntheticRun clean = generate_synthetic_run(test::encoder_run_options(kSeed, kDurationS));
  SyntheticOptions bad_options = test::encoder_run_options(kSeed, kDurationS);
  test::add_two_degree_encoder_error(bad_options);
  const SyntheticRun bad = generate_synthetic_run(bad_options);

  const auto clean_fit = fit_calibration(clean.log);
  const auto plain_fit = fit_calibration(bad.log);
  FitOptions selfcal;
  selfcal.encoder_harmonics = 3;
  const auto self_fit = fit_calibration(bad.log, selfcal);
  ASSERT_TRUE(clean_fit && plain_fit && self_fit);
  ASSERT_TRUE(self_fit->summary.usable()) << self_fit->summary.message;

  const Worst w_clean = worst_errors(clean_fit->calibration, clean.truth);
  const Worst w_plain = worst_errors(plain_fit->calibration, bad.truth);
  const Worst w_self = worst_errors(self_fit->calibration, bad.truth);
  std::cout << "perfect encoder: " << w_clean << "\n2 deg, plain fit: " << w_plain
            << "\n2 deg, self-calibrated K=3: " << w_self << " (" << self_fit->summary.iterations
            << " iterations)\n"
            << encoder_harmonics_table(self_fit->summary);
  // The error matters…
  EXPECT_GT(w_plain.accel_scale_ppm, 10 * w_clean.accel_scale_ppm);
  // …and self-calibration removes it (acceptance: within 2× the error-free run).
  EXPECT_LE(w_self.gyro_scale_ppm, 2 * w_clean.gyro_scale_ppm);
  EXPECT_LE(w_self.gyro_mis_mrad, 2 * w_clean.gyro_mis_mrad);
  EXPECT_LE(w_self.accel_scale_ppm, 2 * w_clean.accel_scale_ppm);
  EXPECT_LE(w_self.accel_mis_mrad, 2 * w_clean.accel_mis_mrad);

  // The fitted harmonics are the encoder's (the reading-based series differs from the
  // forward model's by ≈ e·e', a few hundredths of a degree for 2°).
  ASSERT_EQ(self_fit->summary.encoder.size(), 2u);
  for (const auto& r : self_fit->summary.encoder) {
    const EncoderModel& enc = r.axis == 'x' ? bad_options.encoder_x : bad_options.encoder_y;
    ASSERT_EQ(r.harmonics.size(), 3u);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(r.harmonics[k].amplitude_deg(), enc.harmonics[k].amplitude_rad * kRadToDeg, 0.05)
          << r.axis << " k=" << k + 1;
      EXPECT_GT(r.amplitude_stddev_deg[k], 0.0);
      EXPECT_LT(r.amplitude_stddev_deg[k], 0.02);
    }
    // The fit's table corrects the encoder to a tenth of a degree (from ≈ 1.06° rms).
    ASSERT_TRUE(r.lut);
    const double after = compensated_error_deg(enc, *r.lut);
    std::cout << "encoder " << r.axis << ": absolute error after the fit's table " << after << " deg rms\n";
    EXPECT_LT(after, 0.06);
  }
  EXPECT_TRUE(self_fit->calibration.extra.contains("encoder_harmonics"));
}

TEST(EncoderSelfCal, OffByDefaultAndRefusesServoRatesOrTooManyHarmonics) {
  FitOptions o;
  EXPECT_EQ(o.encoder_harmonics, 0);
  o.encoder_harmonics = 17;
  EXPECT_FALSE(o.validate().empty());
  o.encoder_harmonics = 3;
  o.reference.rate_source = RateSource::servo;
  EXPECT_FALSE(o.validate().empty());
}

TEST(EncoderSelfCal, AxisThatDoesNotTurnAFullRevolutionIsLeftOutWithAWarning) {
  SyntheticOptions so = test::encoder_run_options(2, 30.0);
  // Outer axis swings ±45° only; the inner turns.
  so.schedule = {};
  for (int i = 0; i < 10; ++i) {
    so.schedule.push_back({1.0, 90.0, 60.0});
    so.schedule.push_back({1.0, -90.0, 120.0});
  }
  test::add_two_degree_encoder_error(so);
  const SyntheticRun run = generate_synthetic_run(so);
  FitOptions o;
  o.encoder_harmonics = 2;
  const auto fit = fit_calibration(run.log, o);
  ASSERT_TRUE(fit) << fit.error().what();
  ASSERT_EQ(fit->summary.encoder.size(), 1u);
  EXPECT_EQ(fit->summary.encoder[0].axis, 'y');
  bool warned = false;
  for (const auto& w : fit->summary.warnings) warned = warned || w.find("encoder x") != std::string::npos;
  EXPECT_TRUE(warned);
}
