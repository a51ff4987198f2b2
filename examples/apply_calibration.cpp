// Applying a calibration in your own sample loop: load the JSON once, look the
// sensors up once, then correct each raw sample (no allocation, no exceptions).
//
//   example-apply_calibration CAL.json RUN.csv    # calibrate a recorded run's gyr1/acc1
//   example-apply_calibration                     # self-contained: synthetic run + fit first

#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <imucal/corrector.hpp>
#include <imucal/fit.hpp>
#include <imucal/run_log.hpp>
#include <imucal/synthetic.hpp>

int main(int argc, char** argv) {
  imucal::RunLog log;
  imucal::ImuCorrector corrector;
  if (argc == 3) {
    auto c = imucal::ImuCorrector::load(argv[1]);
    auto l = imucal::read_run_log(argv[2]);
    if (!c || !l) {
      std::fprintf(stderr, "%s\n", (!c ? c.error() : l.error()).what().c_str());
      return 1;
    }
    corrector = *c;
    log = std::move(*l);
  } else {
    imucal::SyntheticOptions o;
    o.schedule = imucal::multi_rate_schedule(24.0);
    auto run = imucal::generate_synthetic_run(o);
    auto fit = imucal::fit_calibration(run.log);
    if (!fit || !fit->summary.usable()) return 1;
    corrector = imucal::ImuCorrector(fit->calibration);
    log = std::move(run.log);
  }

  // Look the names up once; a misspelt name is an error here, not NaN in the loop.
  const auto gyr1_slot = imucal::ImuCorrector::slot("gyr1");
  const auto acc1_slot = imucal::ImuCorrector::slot("acc1");
  if (!gyr1_slot || !acc1_slot) {
    std::fprintf(stderr, "%s\n", (!gyr1_slot ? gyr1_slot : acc1_slot).error().what().c_str());
    return 1;
  }
  const int gyr1 = *gyr1_slot, acc1 = *acc1_slot;
  if (!corrector.has(gyr1) || !log.has_sensor("gyr1")) {
    std::fprintf(stderr, "the calibration or the log has no gyr1\n");
    return 1;
  }
  const auto& gx = log.at("gyr1_x");
  const auto& gy = log.at("gyr1_y");
  const auto& gz = log.at("gyr1_z");
  double sum_norm = 0;
  std::size_t n = 0;
  // The per-sample loop a lab program would run: raw int16 in, SI out.
  for (std::size_t r = 0; r < log.rows(); ++r) {
    if (!std::isfinite(gx[r])) continue;
    const std::int16_t raw[3] = {static_cast<std::int16_t>(gx[r]), static_cast<std::int16_t>(gy[r]),
                                 static_cast<std::int16_t>(gz[r])};
    double omega_rad_s[3];
    corrector.apply(gyr1, raw, omega_rad_s);
    sum_norm += std::sqrt(omega_rad_s[0] * omega_rad_s[0] + omega_rad_s[1] * omega_rad_s[1] +
                          omega_rad_s[2] * omega_rad_s[2]);
    ++n;
    if (r < 3)
      fmt::print("row {}: gyr1 = ({:+.4f}, {:+.4f}, {:+.4f}) {}\n", r, omega_rad_s[0], omega_rad_s[1], omega_rad_s[2],
                 corrector.unit(gyr1));
  }
  fmt::print("{} gyr1 samples, mean |omega| {:.3f} deg/s; gyr1 tau {:+.2f} ms\n", n,
             n ? sum_norm / n * imucal::kRadToDeg : 0.0, corrector.time_offset_s(gyr1) * 1e3);
  if (corrector.has(acc1) && log.has_sensor("acc1")) {
    const Eigen::Vector3d f = corrector.apply(acc1, Eigen::Vector3d(log.at("acc1_x")[0], log.at("acc1_y")[0],
                                                                     log.at("acc1_z")[0]));
    fmt::print("acc1 row 0: |f| = {:.4f} {}\n", f.norm(), corrector.unit(acc1));
  }
  return 0;
}
