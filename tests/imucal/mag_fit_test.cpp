// Magnetometer on the gimbal: hard/soft iron, alignment and the field vector from
// synthetic runs of known truth; heading of the calibrated sensor on a held-out run.

#include <gtest/gtest.h>

#include <cmath>
#include <imucal/mag_fit.hpp>
#include <imucal/synthetic.hpp>

namespace {

using imucal::fit_magnetometer;
using imucal::MagFitOptions;
using imucal::SyntheticOptions;

// A field that is not along an axis of W: heading 38.7°, dip 42°.
const Eigen::Vector3d kField(15.0, 12.0, -42.0);  // µT

SyntheticOptions mag_run(std::uint64_t seed) {
  SyntheticOptions o;
  o.sensors = {{"comp", imucal::default_imu_truth(3).at("comp")}};  // one sensor, one truth for all runs
  o.field_base_uT = kField;
  o.seed = seed;
  return o;
}

// Noise 0.2 µT per axis and sample (HMC5883L), 22 500 samples, the field swept
// over the sphere: M to ≈ 0.2/(46·√(N/3)) ≈ 5e-5 relative, b to ≈ 0.01 µT (1σ).
// Bounds: about 10σ, and far inside what a heading of 0.5° needs (≈ 9 mrad).
constexpr double kScaleTolPpm = 1000;
constexpr double kMisalignTolRad = 1e-3;
constexpr double kOffsetTolUt = 0.1;
constexpr double kFieldTolUt = 0.1;

TEST(MagFit, RecoversHardSoftIronAlignmentAndFieldWithKnownStrength) {
  const auto run = imucal::generate_synthetic_run(mag_run(11));
  MagFitOptions o;
  o.field_uT = kField.norm();
  auto r = fit_magnetometer(run.log, o);
  ASSERT_TRUE(r.has_value()) << r.error().what();
  const auto& s = r->summary;
  ASSERT_TRUE(s.usable());
  std::printf("%s", s.full().c_str());
  EXPECT_TRUE(s.warnings.empty());
  // Residual first: the sensor noise, 0.2 µT + the 0.09 µT count quantisation.
  EXPECT_NEAR(s.residual_rms, std::hypot(0.2, 0.0917 / std::sqrt(12.0)), 0.02);
  const auto& truth = run.truth.sensors.at("comp").map;
  const auto e = imucal::compare(r->calibration.map, truth);
  std::printf("errors: scale %.0f ppm, misalignment %.3f mrad, offset %.4f uT, field %.4f uT\n", e.max_scale_ppm(),
              e.max_misalign_rad() * 1e3, e.max_offset(), (r->field_base - kField).cwiseAbs().maxCoeff());
  EXPECT_LT(e.max_scale_ppm(), kScaleTolPpm);
  EXPECT_LT(e.max_misalign_rad(), kMisalignTolRad);
  EXPECT_LT(e.max_offset(), kOffsetTolUt);
  EXPECT_LT((r->field_base - kField).cwiseAbs().maxCoeff(), kFieldTolUt) << r->field_base.transpose();
  EXPECT_EQ(r->calibration.unit, "uT");
  // The reported uncertainty is consistent with the actual error (within 5σ).
  for (int i = 0; i < 3; ++i) EXPECT_LT(std::abs(r->field_base[i] - kField[i]), 5 * s.field_base_stddev[i] + 1e-3);
}

TEST(MagFit, NormalisesTheFieldWhenItsStrengthIsUnknown) {
  const auto run = imucal::generate_synthetic_run(mag_run(12));
  auto r = fit_magnetometer(run.log, {});
  ASSERT_TRUE(r && r->summary.usable());
  EXPECT_EQ(r->calibration.unit, "normalised");
  EXPECT_NEAR(r->field_base.norm(), 1.0, 1e-12);
  EXPECT_LT((r->field_base - kField.normalized()).norm(), kFieldTolUt / kField.norm());
  imucal::AffineModel scaled = run.truth.sensors.at("comp").map;
  scaled.M /= kField.norm();
  scaled.b /= kField.norm();
  const auto e = imucal::compare(r->calibration.map, scaled);
  EXPECT_LT(e.max_scale_ppm(), kScaleTolPpm);
  EXPECT_LT(e.max_misalign_rad(), kMisalignTolRad);
}

TEST(MagFit, MirroredSensorNeedsTheLeftHandedGauge) {
  auto opt = mag_run(13);
  opt.sensors.at("comp").map.M.row(1) *= -1.0;  // y axis wired the other way round
  const auto run = imucal::generate_synthetic_run(opt);
  MagFitOptions o;
  o.field_uT = kField.norm();
  auto wrong = fit_magnetometer(run.log, o);
  o.right_handed = false;
  auto right = fit_magnetometer(run.log, o);
  ASSERT_TRUE(wrong && right);
  // The right-handed gauge gives the mirror solution: the field and M negated.
  EXPECT_LT((wrong->field_base + kField).norm(), kFieldTolUt);
  EXPECT_LT((right->field_base - kField).norm(), kFieldTolUt);
  EXPECT_LT(imucal::compare(right->calibration.map, run.truth.sensors.at("comp").map).max_misalign_rad(),
            kMisalignTolRad);
}

TEST(MagFit, WarnsWhenOnlyTheOuterAxisTurns) {
  auto opt = mag_run(14);
  opt.schedule = {{20.0, 90.0, 0.0}, {20.0, -60.0, 0.0}};
  const auto run = imucal::generate_synthetic_run(opt);
  auto r = fit_magnetometer(run.log, {});
  ASSERT_TRUE(r.has_value());
  // About x alone, m_W's x component is a constant that b absorbs.
  EXPECT_LT(r->summary.observability, 1e-3);
  EXPECT_FALSE(r->summary.warnings.empty());
}

TEST(MagFit, RejectsAnUnknownOrNonMagneticSensor) {
  MagFitOptions o;
  o.sensor = "gyr1";
  EXPECT_FALSE(o.validate().empty());
  o.sensor = "comp";
  o.field_uT = -3.0;
  EXPECT_FALSE(o.validate().empty());
}

// A held-out run: 16 static poses of the gimbal (moves, then 1.5 s holds), with
// a new motion and new noise. Heading of the calibrated field re-expressed in W
// (with the encoder angles) against the true field's heading, per pose from the
// mean of the hold (a compass is read filtered: one sample's noise alone is
// 0.2 µT / 20 µT horizontal = 0.6°).
constexpr double kHeadingTolRmsDeg = 0.5;

TEST(MagFit, HeadingOnAHeldOutRunWithinHalfADegree) {
  const auto cal_run = imucal::generate_synthetic_run(mag_run(21));
  MagFitOptions o;
  o.field_uT = kField.norm();
  auto r = fit_magnetometer(cal_run.log, o);
  ASSERT_TRUE(r && r->summary.usable());

  auto held = mag_run(99);
  held.schedule.clear();
  const double moves[][2] = {{90, 0},  {0, 120}, {-70, 50}, {40, -110}, {0, 90},  {120, 0},   {-50, -60}, {80, 80},
                             {0, -90}, {-90, 0}, {60, 140}, {-30, 45},  {0, 120}, {150, -40}, {-80, 0},   {20, -70}};
  constexpr double kMoveS = 0.9, kHoldS = 1.5;
  for (const auto& m : moves) {
    held.schedule.push_back({kMoveS, m[0], m[1]});
    held.schedule.push_back({kHoldS, 0.0, 0.0});
  }
  const auto run = imucal::generate_synthetic_run(held);
  const auto& t = run.log.at("t");
  const auto& ax = run.log.at("x_angle_meas");
  const auto& ay = run.log.at("y_angle_meas");
  const auto& cx = run.log.at("comp_x");
  const auto& cy = run.log.at("comp_y");
  const auto& cz = run.log.at("comp_z");
  const double true_heading = std::atan2(kField.y(), kField.x());
  double sum2 = 0, sum2_samples = 0;
  std::size_t n_samples = 0;
  for (std::size_t p = 0; p < std::size(moves); ++p) {
    const double hold_start = (p + 1) * kMoveS + p * kHoldS;
    Eigen::Vector3d raw = Eigen::Vector3d::Zero();
    double outer = 0, inner = 0;
    int n = 0;
    for (std::size_t i = 0; i < run.log.rows(); ++i) {
      if (t[i] < hold_start + 0.4 || t[i] > hold_start + kHoldS - 0.1) continue;
      const Eigen::Vector3d y(cx[i], cy[i], cz[i]);
      raw += y;
      outer += ax[i];
      inner += ay[i];
      ++n;
      const double hs = imucal::heading_in_base_rad(r->calibration.map.apply(y), ax[i] * imucal::kDegToRad,
                                                    ay[i] * imucal::kDegToRad);
      sum2_samples += std::pow(std::remainder(hs - true_heading, 2 * imucal::kPi), 2);
      ++n_samples;
    }
    ASSERT_GT(n, 100);
    const double h = imucal::heading_in_base_rad(r->calibration.map.apply(raw / n), outer / n * imucal::kDegToRad,
                                                 inner / n * imucal::kDegToRad);
    sum2 += std::pow(std::remainder(h - true_heading, 2 * imucal::kPi), 2);
  }
  const double rms_deg = std::sqrt(sum2 / std::size(moves)) * imucal::kRadToDeg;
  const double rms_samples_deg = std::sqrt(sum2_samples / n_samples) * imucal::kRadToDeg;
  std::printf("held-out heading error: %.3f deg rms over %zu poses, %.3f deg rms per sample\n", rms_deg,
              std::size(moves), rms_samples_deg);
  EXPECT_LT(rms_deg, kHeadingTolRmsDeg);
  // Per sample, the noise dominates: σ/|h|·(1 rad) ≈ 0.6° at most, for any pose.
  EXPECT_LT(rms_samples_deg, 1.0);
}

}  // namespace
