// Encoder self-calibration inside the fit (FitOptions::encoder_harmonics): a run
// recorded with an uncompensated 2° encoder error still gives the sensor parameters
// of a perfect encoder, and the fit's own table corrects the encoder.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include <imucal/encoder_lut.hpp>
#include <imucal/fit.hpp>
#include <imucal/synthetic.hpp>
#include <imucal/validation.hpp>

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

  // The plain fits, without self-calibration (the default chooses it automatically).
  FitOptions plain;
  plain.encoder_harmonics = 0;
  const auto clean_fit = fit_calibration(clean.log, plain);
  const auto plain_fit = fit_calibration(bad.log, plain);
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

TEST(EncoderSelfCal, AutomaticByDefaultAndRefusesServoRatesOrTooManyHarmonics) {
  FitOptions o;
  EXPECT_EQ(o.encoder_harmonics, FitOptions::kAutoEncoderHarmonics);
  EXPECT_TRUE(o.validate().empty());
  o.encoder_harmonics = 17;
  EXPECT_FALSE(o.validate().empty());
  o.encoder_harmonics = -2;
  EXPECT_FALSE(o.validate().empty());
  o.encoder_harmonics = 3;
  o.reference.rate_source = RateSource::servo;
  EXPECT_FALSE(o.validate().empty());
  // Automatic: with the servos' rates there is nothing to self-calibrate; not an error.
  o.encoder_harmonics = FitOptions::kAutoEncoderHarmonics;
  EXPECT_TRUE(o.validate().empty());
}

// Acceptance: a run simulated independently of the tests above (other seed, other
// truth, other phases of a 2° error), fitted with no option at all.
TEST(EncoderSelfCal, DefaultFitOfATwoDegreeRunChoosesTheOrdersAndMeetsTheAcceptance) {
  SyntheticOptions so = test::encoder_run_options(21, 90.0);
  so.encoder_x = test::two_degree_encoder(2.4);
  so.encoder_y = test::two_degree_encoder(0.8);
  const SyntheticRun run = generate_synthetic_run(so);
  const auto fit = fit_calibration(run.log);
  ASSERT_TRUE(fit) << fit.error().what();
  ASSERT_TRUE(fit->summary.usable()) << fit->summary.message;
  std::cout << fit->summary.encoder_choice << "\n" << encoder_harmonics_table(fit->summary);
  // The error has three harmonics (and, read in the reading, a little of e·e' above them).
  EXPECT_GE(fit->summary.encoder_orders, 3);
  EXPECT_NE(fit->summary.encoder_choice.find("chosen automatically"), std::string::npos);
  ASSERT_EQ(fit->summary.encoder.size(), 2u);
  double scale_ppm = 0, mis_mrad = 0, arm_mm = 0;
  for (const auto& [name, c] : fit->calibration.sensors) {
    if (c.kind != SensorKind::accel) continue;
    const auto& t = run.truth.sensors.at(name);
    const AffineError e = compare(c.map, t.map);
    scale_ppm = std::max(scale_ppm, e.max_scale_ppm());
    mis_mrad = std::max(mis_mrad, e.max_misalign_rad() * 1e3);
    arm_mm = std::max(arm_mm, (*c.lever_arm_m - *t.lever_arm_m).cwiseAbs().maxCoeff() * 1e3);
  }
  std::cout << "accelerometers, worst: scale " << scale_ppm << " ppm, misalignment " << mis_mrad
            << " mrad, lever arm " << arm_mm << " mm\n";
  EXPECT_LE(scale_ppm, 300.0);
  EXPECT_LE(mis_mrad, 0.2);
  EXPECT_LE(arm_mm, 0.3);
}

// On a perfect encoder the automatic choice finds nothing worth fitting and the
// result is the plain fit's.
TEST(EncoderSelfCal, DefaultFitOfAPerfectEncoderKeepsThePlainResult) {
  const SyntheticRun run = generate_synthetic_run(test::encoder_run_options(kSeed, kDurationS));
  FitOptions plain;
  plain.encoder_harmonics = 0;
  const auto a = fit_calibration(run.log);
  const auto p = fit_calibration(run.log, plain);
  ASSERT_TRUE(a && p);
  std::cout << a->summary.encoder_choice << "\n";
  EXPECT_LE(a->summary.encoder_orders, 1);
  const Worst wa = worst_errors(a->calibration, run.truth), wp = worst_errors(p->calibration, run.truth);
  std::cout << "automatic: " << wa << "\nplain: " << wp << "\n";
  // Not harmed: within 10 % of the plain fit (or within its noise floor of 20 ppm / 0.02 mrad).
  EXPECT_LE(wa.gyro_scale_ppm, 1.1 * wp.gyro_scale_ppm + 20);
  EXPECT_LE(wa.accel_scale_ppm, 1.1 * wp.accel_scale_ppm + 20);
  EXPECT_LE(wa.gyro_mis_mrad, 1.1 * wp.gyro_mis_mrad + 0.02);
  EXPECT_LE(wa.accel_mis_mrad, 1.1 * wp.accel_mis_mrad + 0.02);
}

// validate and apply use the calibration's encoder correction: on a second run of the
// same IMU and encoders, the self-calibrated calibration scores better with it.
TEST(EncoderSelfCal, ValidateAppliesTheStoredEncoderCorrection) {
  SyntheticOptions so = test::encoder_run_options(kSeed, 40.0);
  test::add_two_degree_encoder_error(so);
  const SyntheticRun fit_run = generate_synthetic_run(so);
  so.seed = kSeed + 100;  // new noise and ripple, same truth and encoders
  const SyntheticRun check_run = generate_synthetic_run(so);
  FitOptions o;
  o.encoder_harmonics = 3;
  const auto fit = fit_calibration(fit_run.log, o);
  ASSERT_TRUE(fit && fit->summary.usable());
  ValidationOptions with, without;
  without.use_encoder_correction = false;
  const auto vw = validate_calibration(fit->calibration, check_run.log, with);
  const auto vo = validate_calibration(fit->calibration, check_run.log, without);
  ASSERT_TRUE(vw && vo) << (vw ? vo.error().what() : vw.error().what());
  for (const auto& [name, e] : vw->sensors) {
    const double rms_with = e.errors.rms.norm(), rms_without = vo->sensors.at(name).errors.rms.norm();
    std::cout << name << ": validation rms " << rms_with << " with the encoder correction, " << rms_without
              << " without\n";
    // The 2° error's rate error (−ω·e') is several °/s: far above the gyros' noise.
    EXPECT_LT(rms_with, 0.8 * rms_without) << name;
  }
  // A harmonic series fitted on top of a table the run is not given cannot be applied.
  Calibration on_table = fit->calibration;
  std::string h = on_table.extra.at("encoder_harmonics");
  const std::string given_false = "\"includes_given_table\":false";
  const auto pos = h.find(given_false);
  ASSERT_NE(pos, std::string::npos) << h;
  h.replace(pos, given_false.size(), "\"includes_given_table\":true");
  on_table.extra["encoder_harmonics"] = h;
  const auto refused = validate_calibration(on_table, check_run.log);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("encoder_harmonics.x: the harmonics were fitted on top of an encoder lookup"),
            std::string::npos)
      << refused.error().message;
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
