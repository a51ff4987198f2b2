// imucal-synth: write a synthetic calibration run (a known IMU on a simulated
// gimbal) as a run log, and its true parameters as a calibration JSON.

#include <fmt/format.h>

#include <imucal/calibration.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/run_log.hpp>
#include <imucal/synthetic.hpp>
#include <string>

#include "cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{"imucal-synth: generate a synthetic gimbal run with known sensor parameters"};
  app.set_version_flag("--version", std::string("imucal-synth ") + GIMBALCAL_VERSION);
  std::string out, truth_out, matlab;
  double duration_s = 90, encoder_error_deg = 0.15, time_offset_ms = 0, rate_hz = 250;
  std::vector<double> tilt_mrad = {1.5, -0.8};
  std::vector<double> constant_rate_deg_s;
  std::uint64_t seed = 1, truth_seed = 0;
  bool no_mag = false;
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
  app.add_option("--time-offset-ms", time_offset_ms, "IMU time offset tau, ms")->capture_default_str()->check(CLI::Range(-100.0, 100.0));
  app.add_option("--tilt-mrad", tilt_mrad, "Base tilt about x and y, mrad")->expected(2)->delimiter(',')->capture_default_str();
  app.add_option("--seed", seed, "Random seed (truth and noise)")->capture_default_str();
  app.add_option("--truth-seed", truth_seed,
                 "Seed of the sensor truth only (default: --seed); another --seed with the same truth seed "
                 "is a second run of the same IMU");
  app.add_flag("--no-mag", no_mag, "Leave the magnetometer out");
  app.footer(
      "Examples:\n"
      "  imucal-synth -o run.csv --truth-out truth.json\n"
      "  imucal-synth -o run.csv --duration-s 600 --seed 7 --encoder-error-deg 2\n"
      "  imucal-synth -o run2.csv --seed 8 --truth-seed 7   # the same IMU, another run\n\n" +
      cli::exit_codes_help(false, false));
  if (const int rc = cli::parse(app, argc, argv); rc >= 0) return rc;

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
  for (auto& [name, s] : o.sensors) s.time_offset_s = time_offset_ms * 1e-3;
  o.base_tilt_rad = Eigen::Vector2d(tilt_mrad[0] * 1e-3, tilt_mrad[1] * 1e-3);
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
