// Issue "encoder error compensation", acceptance: a calibration run recorded
// with a 2° periodic encoder error, corrected by tables estimated from a
// constant-rate run of the same encoders, is as accurate as a run without the
// error.
#include <gtest/gtest.h>

#include <imucal/encoder_lut.hpp>
#include <imucal/fit.hpp>
#include <imucal/synthetic.hpp>

#include "encoder_error_runs.hpp"

using namespace imucal;

namespace {

SyntheticOptions calibration_run(std::uint64_t seed, bool with_error) {
  SyntheticOptions o = test::encoder_run_options(seed, 90.0);
  if (with_error) test::add_two_degree_encoder_error(o);
  return o;
}

// The seed's recording: a long constant-rate run of both axes.
std::shared_ptr<const EncoderLut> table_from_constant_rate_run(const EncoderModel& enc_x, const EncoderModel& enc_y,
                                                               bool x_axis) {
  SyntheticOptions o;
  o.seed = 99;
  o.sensors.clear();
  o.schedule = {{90.0, 60.0, 45.0}};
  o.ripple_rel = 0.01;
  o.encoder_x = enc_x;
  o.encoder_y = enc_y;
  const SyntheticRun run = generate_synthetic_run(o);
  // Skip the spin-up: the estimator wants a constant rate.
  std::vector<double> t, a;
  const auto& col = run.log.at(x_axis ? "x_angle_meas" : "y_angle_meas");
  for (std::size_t i = 0; i < run.log.rows(); ++i)
    if (run.log.at("t")[i] > 2.0) t.push_back(run.log.at("t")[i]), a.push_back(col[i]);
  auto est = estimate_lut_fourier(t, a, {});
  EXPECT_TRUE(est) << est.error().what();
  return std::make_shared<EncoderLut>(est->lut);
}

struct Worst {
  double scale_ppm = 0, misalign_rad = 0;
};
Worst worst_errors(const Calibration& est, const Calibration& truth) {
  Worst w;
  for (const auto& [name, c] : est.sensors) {
    const AffineError e = compare(c.map, truth.sensors.at(name).map);
    w.scale_ppm = std::max(w.scale_ppm, e.max_scale_ppm());
    w.misalign_rad = std::max(w.misalign_rad, e.max_misalign_rad());
  }
  return w;
}

}  // namespace

TEST(EncoderCompensation, TableMakesA2DegreeRunAsAccurateAsAPerfectEncoder) {
  const std::uint64_t seed = 5;
  const SyntheticRun clean = generate_synthetic_run(calibration_run(seed, false));
  const SyntheticOptions bad_options = calibration_run(seed, true);
  const SyntheticRun bad = generate_synthetic_run(bad_options);

  // The table's effect alone: no self-calibration (the default would remove the error).
  FitOptions plain;
  plain.encoder_harmonics = 0;
  const auto clean_fit = fit_calibration(clean.log, plain);
  const auto raw_fit = fit_calibration(bad.log, plain);
  FitOptions with_tables = plain;
  with_tables.reference.encoder_lut_x = table_from_constant_rate_run(bad_options.encoder_x, bad_options.encoder_y, true);
  with_tables.reference.encoder_lut_y = table_from_constant_rate_run(bad_options.encoder_x, bad_options.encoder_y, false);
  const auto lut_fit = fit_calibration(bad.log, with_tables);
  ASSERT_TRUE(clean_fit && raw_fit && lut_fit);

  const Worst w_clean = worst_errors(clean_fit->calibration, clean.truth);
  const Worst w_raw = worst_errors(raw_fit->calibration, bad.truth);
  const Worst w_lut = worst_errors(lut_fit->calibration, bad.truth);
  std::cout << "worst scale / misalignment: perfect encoder " << w_clean.scale_ppm << " ppm / "
            << w_clean.misalign_rad * 1e3 << " mrad; 2 deg error " << w_raw.scale_ppm << " ppm / "
            << w_raw.misalign_rad * 1e3 << " mrad; 2 deg + table " << w_lut.scale_ppm << " ppm / "
            << w_lut.misalign_rad * 1e3 << " mrad\n";
  EXPECT_GT(w_raw.scale_ppm, 5 * w_clean.scale_ppm);  // the error matters
  EXPECT_LE(w_lut.scale_ppm, 1.2 * w_clean.scale_ppm);
  EXPECT_LE(w_lut.misalign_rad, 1.2 * w_clean.misalign_rad);
}
