// imucal-synth: write a synthetic calibration run (a known IMU on a simulated
// gimbal) as a run log, and its true parameters as a calibration JSON.

#include <fmt/format.h>

#include <imucal/calibration.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/mag_free.hpp>
#include <imucal/run_log.hpp>
#include <imucal/synthetic.hpp>
#include <cstdio>
#include <string>

#include "cli.hpp"

namespace {

// --hand-waved: a magnetometer turned by hand (no gimbal), as a foreign logger's CSV
// (t, mag counts, accelerometer m/s²) with its truth as a calibration JSON.
int write_hand_waved(const std::string& out, const std::string& truth_out, const imucal::HandWavedOptions& o,
                     double rate_hz) {
  const imucal::HandWavedRun run = imucal::synthesize_hand_waved(o);
  std::string text = "t,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n";
  for (std::size_t i = 0; i < run.mag.size(); ++i)
    text += fmt::format("{:.4f},{},{},{},{:.4f},{:.4f},{:.4f}\n", static_cast<double>(i) / rate_hz, run.mag[i].x(),
                        run.mag[i].y(), run.mag[i].z(), run.accel[i].x(), run.accel[i].y(), run.accel[i].z());
  std::FILE* f = std::fopen(out.c_str(), "w");
  if (!f || std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fclose(f) != 0) {
    fmt::print(stderr, "imucal-synth: {}: cannot write\n", out);
    return cli::kRuntimeFailure;
  }
  if (!truth_out.empty()) {
    // Truth into the accelerometer's axes: x = R·S⁻¹·(y/gain − hard iron), in uT.
    imucal::Calibration truth;
    imucal::SensorCalibration& c = truth.sensors["comp"];
    c.kind = imucal::SensorKind::mag;
    c.unit = "uT";
    c.model = "ellipsoid";
    c.map.M = run.mag_to_accel * run.soft_iron.inverse() / o.gain_counts_per_uT;
    c.map.b = -c.map.M * (o.gain_counts_per_uT * run.hard_iron_uT);
    c.samples = run.mag.size();
    if (auto w = imucal::write_calibration(truth_out, truth); !w) {
      fmt::print(stderr, "imucal-synth: {}\n", w.error().what());
      return cli::kRuntimeFailure;
    }
  }
  fmt::print(stderr, "imucal-synth: wrote {} ({} hand-waved samples over {:.0f} % of the sphere, field {} uT)\n", out,
             run.mag.size(), 100 * o.coverage, o.field_uT);
  return cli::kOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"imucal-synth: generate a synthetic gimbal run with known sensor parameters"};
  app.set_version_flag("--version", std::string("imucal-synth ") + GIMBALCAL_VERSION);
  std::string out, truth_out, matlab;
  double duration_s = 90, encoder_error_deg = 0.15, time_offset_ms = 0, rate_hz = 250;
  std::vector<double> tilt_mrad = {1.5, -0.8};
  std::vector<double> constant_rate_deg_s;
  std::uint64_t seed = 1, truth_seed = 0;
  bool no_mag = false, temp_coefficients = false;
  double gsens_deg_s_g = 0, size_effect_mm = 0, temperature_c = 25, self_heating_c = 0, self_heating_s = 60;
  double speed_ripple_deg = 0;
  bool hand_waved = false;
  imucal::HandWavedOptions hw;
  app.add_option("-o,--output", out, "Run log to write (gimbal-log/1 CSV)")->required();
  app.add_option("--truth-out", truth_out, "Write the true parameters here (calibration JSON)");
  app.add_option("--matlab", matlab, "Also write the run as a Matlab/Octave .m script");
  app.add_option("--duration-s", duration_s, "Length of the multi-rate profile, s")
      ->capture_default_str()
      ->check(CLI::Range(10.0, 7200.0));
  app.add_option("--constant-rate-deg-s", constant_rate_deg_s,
                 "Instead of the multi-rate profile, turn both axes at these rates (X,Y) for the whole run: "
                 "the encoder-table recording of imucal-encoder")
      ->expected(2)
      ->delimiter(',');
  app.add_option("--rate-hz", rate_hz, "Sample rate, Hz")->capture_default_str()->check(CLI::Range(10.0, 2000.0));
  app.add_option("--encoder-error-deg", encoder_error_deg, "Once-per-revolution encoder error amplitude, deg")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--speed-ripple-deg", speed_ripple_deg,
                 "Once-per-revolution speed ripple of both servos (cogging, an eccentric load): the true angle "
                 "leads and lags the smooth motion by this amplitude, deg")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--time-offset-ms", time_offset_ms, "IMU time offset tau, ms")->capture_default_str()->check(CLI::Range(-100.0, 100.0));
  app.add_option("--tilt-mrad", tilt_mrad, "Base tilt about x and y, mrad")->expected(2)->delimiter(',')->capture_default_str();
  app.add_option("--seed", seed, "Random seed (truth and noise)")->capture_default_str();
  app.add_option("--truth-seed", truth_seed,
                 "Seed of the sensor truth only (default: --seed); another --seed with the same truth seed "
                 "is a second run of the same IMU");
  app.add_flag("--no-mag", no_mag, "Leave the magnetometer out");
  app.add_option("--gsens-deg-s-g", gsens_deg_s_g,
                 "Give each gyro a g-sensitivity, elements up to this, deg/s per g (0.1 is MEMS-typical)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--size-effect-mm", size_effect_mm,
                 "Place each accelerometer's y and z axes up to this far (per coordinate) from its x axis, mm")
      ->check(CLI::Range(0.0, 20.0));
  app.add_flag("--temp-coefficients", temp_coefficients,
               "Give the gyros and accelerometers datasheet-class temperature coefficients around 25 degC "
               "(offset 0.03 deg/s and 0.5 mg per degC, scale 200 and 150 ppm per degC)");
  app.add_option("--temperature-c", temperature_c, "Board temperature at the start of the run, degC")
      ->capture_default_str()
      ->check(CLI::Range(-40.0, 85.0));
  app.add_option("--self-heating-c", self_heating_c, "Warming during the run: T = T0 + this * (1 - exp(-t/tau)), degC")
      ->capture_default_str()
      ->check(CLI::Range(-20.0, 40.0));
  app.add_option("--self-heating-s", self_heating_s, "Time constant tau of the warming, s")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_flag("--hand-waved", hand_waved,
               "Instead of a gimbal run: a magnetometer turned by hand (HMC5883L, hard iron 30 uT, soft iron 5 %), "
               "as CSV t,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z (counts, m/s^2), for `imucal-fit mag --free`");
  app.add_option("--samples", hw.samples, "--hand-waved: number of samples")->capture_default_str()->check(CLI::Range(1, 100000000));
  app.add_option("--coverage", hw.coverage, "--hand-waved: share of the sphere the field directions cover")
      ->capture_default_str()
      ->check(CLI::Range(0.01, 1.0));
  app.add_option("--mount-deg", hw.mag_to_accel_deg,
                 "--hand-waved: rotation of the magnetometer's axes against the accelerometer's, deg")
      ->capture_default_str();
  app.footer(
      "Examples:\n"
      "  imucal-synth -o run.csv --truth-out truth.json\n"
      "  imucal-synth -o run.csv --duration-s 600 --seed 7 --encoder-error-deg 2\n"
      "  imucal-synth -o run2.csv --seed 8 --truth-seed 7   # the same IMU, another run\n"
      "  imucal-synth --hand-waved -o waved.csv --truth-out truth.json --coverage 0.6\n"
      "  imucal-synth -o warm.csv --seed 9 --truth-seed 7 --temp-coefficients --temperature-c 35 --self-heating-c 2\n\n" +
      cli::exit_codes_help(false, false));
  if (const int rc = cli::parse(app, argc, argv); rc >= 0) return rc;
  if (hand_waved) {
    hw.seed = seed;
    return write_hand_waved(out, truth_out, hw, rate_hz);
  }

  imucal::SyntheticOptions o;
  o.seed = seed;
  o.rate_hz = rate_hz;
  o.schedule = constant_rate_deg_s.size() == 2
                   ? std::vector<imucal::RateSegment>{{duration_s, constant_rate_deg_s[0], constant_rate_deg_s[1]}}
                   : imucal::multi_rate_schedule(duration_s);
  o.sensors = imucal::default_imu_truth(truth_seed ? truth_seed : seed);
  if (no_mag) o.sensors.erase("comp");
  o.encoder_x = imucal::realistic_encoder(encoder_error_deg, 0.3);
  o.encoder_y = imucal::realistic_encoder(encoder_error_deg, 1.7);
  o.speed_ripple_deg = speed_ripple_deg;
  for (auto& [name, s] : o.sensors) s.time_offset_s = time_offset_ms * 1e-3;
  o.base_tilt_rad = Eigen::Vector2d(tilt_mrad[0] * 1e-3, tilt_mrad[1] * 1e-3);
  imucal::add_example_terms(o.sensors,
                            {.gsens_deg_s_g = gsens_deg_s_g, .size_effect_m = size_effect_mm * 1e-3,
                             .temperature = temp_coefficients, .reference_c = 25.0},
                            truth_seed ? truth_seed : seed);
  o.temperature_c = temperature_c;
  o.temperature_rise_c = self_heating_c;
  o.temperature_time_constant_s = self_heating_s;
  if (const auto err = o.validate(); !err.empty()) {
    fmt::print(stderr, "imucal-synth: {}\n", err);
    return cli::kUsage;
  }
  const imucal::SyntheticRun run = imucal::generate_synthetic_run(o);
  if (auto w = imucal::write_run_log(out, run.log); !w) {
    fmt::print(stderr, "imucal-synth: {}\n", w.error().what());
    return cli::kRuntimeFailure;
  }
  if (!matlab.empty())
    if (auto w = imucal::write_matlab(matlab, run.log); !w) {
      fmt::print(stderr, "imucal-synth: {}\n", w.error().what());
      return cli::kRuntimeFailure;
    }
  if (!truth_out.empty())
    if (auto w = imucal::write_calibration(truth_out, run.truth); !w) {
      fmt::print(stderr, "imucal-synth: {}\n", w.error().what());
      return cli::kRuntimeFailure;
    }
  fmt::print(stderr, "imucal-synth: wrote {} ({} rows, {:.0f} s at {:.0f} Hz)\n", out, run.log.rows(),
             run.log.rows() / rate_hz, rate_hz);
  return cli::kOk;
}
