// The gyro as rate reference for the encoder table: a once-per-revolution speed
// ripple of the servo (cogging, an eccentric load) is the same function of time as
// harmonic 1 of the encoder error, so without a reference it goes into the table.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <span>
#include <numeric>
#include <string>
#include <vector>

#include <imucal/encoder.hpp>
#include <imucal/encoder_lut.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/synthetic.hpp>

namespace imucal {
namespace {

constexpr double kRipple_deg = 0.23;
constexpr double kErrorPeak_deg = 2.0;

// Outer axis at 90 °/s for 120 s (30 revolutions), inner held; the outer encoder
// with a 2° once-per-revolution error (the one model, encoder.hpp), the servo with
// a 0.23° once-per-revolution ripple of the true angle.
SyntheticRun ripple_run() {
  SyntheticOptions o;
  o.seed = 5;
  o.sensors = default_imu_truth(5);
  o.sensors.erase("comp");
  o.schedule = {{121.0, 90.0, 0.0}};
  o.encoder_x = realistic_encoder(kErrorPeak_deg, 0.3);
  o.encoder_y = realistic_encoder(0.0);
  o.speed_ripple_deg = kRipple_deg;
  return generate_synthetic_run(o);
}

struct Cut {
  std::vector<double> t, x, y, gx, gy, gz;
};
Cut after_spin_up(const RunLog& log) {
  Cut c;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (log.at("t")[i] < 1.0) continue;  // the 0.15 s ramp to 90 °/s
    c.t.push_back(log.at("t")[i]);
    c.x.push_back(log.at("x_angle_meas")[i]);
    c.y.push_back(log.at("y_angle_meas")[i]);
    c.gx.push_back(log.at("gyr1_x")[i]);
    c.gy.push_back(log.at("gyr1_y")[i]);
    c.gz.push_back(log.at("gyr1_z")[i]);
  }
  return c;
}

// The true table e(reading) = reading − θ of the noise-free, unquantised encoder,
// zero mean, degrees, at each count's reading (θ from reading = θ + e_fwd(θ)).
std::vector<double> true_table_deg(const EncoderModel& enc, int counts) {
  std::vector<double> e(static_cast<std::size_t>(counts));
  for (int c = 0; c < counts; ++c) {
    const double r = 2 * kPi * c / counts;
    double theta = r;
    for (int k = 0; k < 50; ++k) theta = r - enc.error_rad(theta);
    e[static_cast<std::size_t>(c)] = (r - theta) * kRadToDeg;
  }
  const double mean = std::accumulate(e.begin(), e.end(), 0.0) / counts;
  for (double& v : e) v -= mean;
  return e;
}

// Harmonic 1 of a table (cos, sin), degrees.
std::pair<double, double> first_harmonic(const std::vector<double>& e) {
  double c = 0, s = 0;
  const double n = static_cast<double>(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) {
    c += 2 / n * e[i] * std::cos(2 * kPi * static_cast<double>(i) / n);
    s += 2 / n * e[i] * std::sin(2 * kPi * static_cast<double>(i) / n);
  }
  return {c, s};
}

double table_error_rms_deg(const EncoderLut& lut, const std::vector<double>& truth) {
  std::vector<double> d(truth.size());
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = lut.correction_counts()[i] * lut.deg_per_count() - truth[i];
  const double mean = std::accumulate(d.begin(), d.end(), 0.0) / static_cast<double>(d.size());
  double ss = 0;
  for (double v : d) ss += (v - mean) * (v - mean);
  return std::sqrt(ss / static_cast<double>(d.size()));
}

// With the reference, what is left of the ripple in harmonic 1 is the reference's
// scale error times the ripple: the datasheet scale is within ±3 % and the
// projection on the mean raw direction loses cos(bias⊥/rate) ≤ 0.6 % (10 °/s at
// 90 °/s), so ≤ 0.012°; the gyro's noise integrated over 30 revolutions adds
// ≈ 0.002° (0.34 °/s per sample) and the encoder's 0.06° noise 0.001°. 0.03° holds
// that with margin and is far below the 0.23° the ripple puts in without one.
constexpr double kHarmonicTolerance_deg = 0.03;
// The table error: that harmonic-1 error (rms = amplitude/√2) plus the fit's noise
// in harmonics 2–8 (≈ 0.002° each).
constexpr double kTableRmsTolerance_deg = 0.02;

TEST(RateReference, GyroKeepsAOncePerRevolutionRippleOutOfTheTable) {
  const SyntheticRun run = ripple_run();
  const Cut c = after_spin_up(run.log);
  const EncoderModel enc = realistic_encoder(kErrorPeak_deg, 0.3);
  const auto truth = true_table_deg(enc, kEncoderCountsPerRev);
  const auto [tc, ts] = first_harmonic(truth);
  ASSERT_NEAR(std::hypot(tc, ts), 2.0, 0.005);  // the reading-indexed table: 1.9997°

  auto ref = gyro_rate_reference(c.gx, c.gy, c.gz, c.y, *datasheet_gyro_scale_rad_s("gyr1"), "gyr1");
  ASSERT_TRUE(ref) << ref.error().what();
  const auto with = estimate_lut_fourier(c.t, c.x, {}, &*ref);
  ASSERT_TRUE(with) << with.error().what();
  const auto without = estimate_lut_fourier(c.t, c.x, {});
  ASSERT_TRUE(without) << without.error().what();

  const HarmonicEstimate& hw = with->harmonics.at(0);
  const HarmonicEstimate& hn = without->harmonics.at(0);
  const double err_with = std::hypot(hw.cos_deg - tc, hw.sin_deg - ts);
  const double err_without = std::hypot(hn.cos_deg - tc, hn.sin_deg - ts);
  std::printf("harmonic 1: truth %.4f deg, with gyr1 %.4f deg (error %.4f), without %.4f deg (error %.4f)\n",
              std::hypot(tc, ts), hw.amplitude_deg(), err_with, hn.amplitude_deg(), err_without);
  EXPECT_LT(err_with, kHarmonicTolerance_deg);
  EXPECT_GT(err_without, 0.15);  // the ripple's 0.23°, in harmonic 1
  const double rms_with = table_error_rms_deg(with->lut, truth);
  const double rms_without = table_error_rms_deg(without->lut, truth);
  std::printf("table error rms: with gyr1 %.4f deg, without %.4f deg\n", rms_with, rms_without);
  EXPECT_LT(rms_with, kTableRmsTolerance_deg);
  EXPECT_GT(rms_without, 0.12);  // 0.23/√2 = 0.163

  // Which reference made the table is said, in the estimate and the table's provenance.
  EXPECT_EQ(with->rate_reference, "gyr1");
  EXPECT_EQ(with->lut.provenance().rate_reference, "gyr1");
  EXPECT_NEAR(with->reference_ratio, 1.0, 0.2);  // datasheet scale ±3 %, bias up to 10/90
  EXPECT_EQ(without->rate_reference, kNoRateReference);
  EXPECT_EQ(without->lut.provenance().rate_reference, kNoRateReference);
  EXPECT_NE(format_lut_csv(with->lut).find("\n# rate_reference: gyr1\n"), std::string::npos);
  auto back = parse_lut_csv(format_lut_csv(with->lut), "t.csv");
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_EQ(back->provenance().rate_reference, "gyr1");
  EXPECT_NE(format_lut_c_header(with->lut).find(" * Rate reference: gyr1\n"), std::string::npos);

  // The summary says which reference it used, and without one what it cannot tell.
  const auto sw = summarize_encoder_luts(c.t, c.x, std::span(&*with, 1), {}, &*ref);
  ASSERT_TRUE(sw);
  EXPECT_NE(sw->brief().find("rate reference: gyr1; over the whole revolutions it turned"), std::string::npos)
      << sw->brief();
  // Evaluated on the readings minus the gyro's motion, the table leaves little periodic error.
  EXPECT_LT(sw->columns.at(1).periodic_rms_deg, kHarmonicTolerance_deg);
  const auto sn = summarize_encoder_luts(c.t, c.x, std::span(&*without, 1), {});
  ASSERT_TRUE(sn);
  EXPECT_NE(sn->brief().find("rate reference: none (constant rate assumed): a speed ripple at a harmonic of the "
                             "rotation"),
            std::string::npos)
      << sn->brief();
}

TEST(RateReference, RefusedWhenTheOtherAxisTurnsOrTheScaleIsWrong) {
  const SyntheticRun run = ripple_run();
  Cut c = after_spin_up(run.log);
  const double scale = *datasheet_gyro_scale_rad_s("gyr1");
  std::vector<double> turning(c.y.size());
  for (std::size_t i = 0; i < turning.size(); ++i) turning[i] = std::fmod(10.0 * c.t[i], 360.0);
  const auto moving = gyro_rate_reference(c.gx, c.gy, c.gz, turning, scale, "gyr1");
  ASSERT_FALSE(moving);
  EXPECT_EQ(moving.error().code, Errc::invalid_data);
  EXPECT_NE(moving.error().message.find("gyr1: the other axis moves"), std::string::npos) << moving.error().message;

  // The MPU-6050's scale on the L3G4200D's counts: 1.15x, still plausible; twice it is not.
  auto doubled = gyro_rate_reference(c.gx, c.gy, c.gz, c.y, 2 * scale, "gyr1 x2");
  ASSERT_TRUE(doubled);
  const auto est = estimate_lut_fourier(c.t, c.x, {}, &*doubled);
  ASSERT_FALSE(est);
  EXPECT_NE(est.error().message.find("the rate reference gyr1 x2 turned "), std::string::npos)
      << est.error().message;

  EXPECT_EQ(datasheet_gyro_scale_rad_s("acc1"), std::nullopt);
  EXPECT_NEAR(*datasheet_gyro_scale_rad_s("gyr2") * kRadToDeg * 131.0, 1.0, 1e-12);
}

// The shaft-fixed ripple of the generator is a ripple of the true angle.
TEST(SyntheticRun, SpeedRippleIsOncePerRevolutionOfTheTrueAngle) {
  SyntheticOptions o;
  o.sensors = {};
  o.schedule = {{8.0, 90.0, 0.0}};
  o.speed_ripple_deg = kRipple_deg;
  o.encoder_x.noise_rms_rad = 0;
  o.servo_rate_noise_deg_s = 0;
  const SyntheticRun run = generate_synthetic_run(o);
  // Noise-free 4096-count readings minus the smooth 90 °/s motion: the ripple
  // (0.23° amplitude), within the quantisation (±0.044°), once the ramp is over.
  double lo = 1e9, hi = -1e9;
  for (std::size_t i = 0; i < run.log.rows(); ++i) {
    const double t = run.log.at("t")[i];
    if (t < 1.0) continue;
    double d = run.log.at("x_angle_meas")[i] - (90.0 * t - 90.0 * 0.15 / 2);  // ramp of 0.15 s at 600 °/s²
    d -= 360.0 * std::round(d / 360.0);
    lo = std::min(lo, d), hi = std::max(hi, d);
  }
  EXPECT_NEAR((hi - lo) / 2, kRipple_deg, 0.05);
  o.speed_ripple_deg = 45.0;
  EXPECT_EQ(o.validate(), "speed_ripple_deg must be within ±45");
}

}  // namespace
}  // namespace imucal
