// imucal-fit static: calibrate an accelerometer and a gyroscope from static poses
// placed by hand (no gimbal). Thin: arguments → StaticCalibrationOptions → calibrate_static.

#include <fmt/format.h>

#include <cstdio>
#include <imucal/calibration.hpp>
#include <imucal/imu_series.hpp>
#include <imucal/run_log.hpp>
#include <imucal/static_calibration.hpp>
#include <memory>
#include <string>
#include <vector>

#include "calibration_io.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace imucal_fit {

namespace {

struct Args {
  std::vector<std::string> inputs;
  std::string output, format = "text";
  std::vector<int> columns;
  double time_scale_s = 1.0;
  std::string accel_sensor = "acc1", gyro_sensor = "gyr1";
  double gravity = imucal::kStandardGravity;
  double window_s = 1.0, init_rest_s = 0.0, min_pose_s = 1.0, gyro_scale_guess = 0.0;
  std::size_t min_poses = 9, samples_per_pose = 0;
  std::string gyro_bias = "initial-rest";
  bool no_gyro = false, quiet = false, verbose = false;
};

imucal::Result<imucal::ImuSeries> load(const Args& a) {
  if (a.inputs.size() == 2) return imucal::read_imu_tables(a.inputs[0], a.inputs[1]);
  if (is_run_log(a.inputs[0])) {
    auto log = read_log("imucal-fit static", a.inputs[0], a.quiet);
    if (!log) return std::unexpected(log.error());
    return imucal::imu_series_from_log(*log, a.accel_sensor, a.no_gyro ? "" : a.gyro_sensor);
  }
  imucal::TableColumns c = table_columns(a.columns, a.time_scale_s);
  if (a.no_gyro) c.gyro = {-1, -1, -1};
  return imucal::read_imu_table(a.inputs[0], c);
}

int run_static(const Args& a) {
  if (const int rc = cli::check_outputs("imucal-fit static", {a.output}); rc != cli::kOk) return rc;
  imucal::StaticCalibrationOptions o;
  o.gravity_m_s2 = a.gravity;
  o.detector.window_s = a.window_s;
  o.detector.init_rest_s = a.init_rest_s;
  o.detector.min_pose_s = a.min_pose_s;
  o.min_poses = a.min_poses;
  o.samples_per_pose = a.samples_per_pose;
  o.gyro_scale_guess = a.gyro_scale_guess;
  o.gyro_bias = *imucal::parse_gyro_bias(a.gyro_bias);
  o.fit_gyro = !a.no_gyro;
  o.accel_name = a.accel_sensor;
  o.gyro_name = a.gyro_sensor;
  if (a.verbose) o.log = [](std::string_view s) { fmt::print(stderr, "imucal-fit static: {}\n", s); };
  if (const auto err = o.validate(); !err.empty()) {
    fmt::print(stderr, "imucal-fit static: {}\n", err);
    return cli::kUsage;
  }
  if (a.inputs.size() > 2 || (!a.columns.empty() && a.columns.size() != 4 && a.columns.size() != 7)) {
    fmt::print(stderr,
               "imucal-fit static: give one table (or run log), or an accelerometer and a gyroscope file; "
               "--columns takes 4 or 7 indices\n");
    return cli::kUsage;
  }
  auto series = load(a);
  if (!series) {
    fmt::print(stderr, "imucal-fit static: {}\n", series.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.quiet)
    fmt::print(stderr, "imucal-fit static: {} samples at {:.1f} Hz{}\n", series->size(), series->rate_hz(),
               series->gyro_counts.empty() ? " (no gyroscope)" : "");
  auto result = imucal::calibrate_static(*series, o);
  if (!result) {
    fmt::print(stderr, "imucal-fit static: {}\n", result.error().what());
    return cli::kRuntimeFailure;
  }
  const auto& summary = result->summary;
  if (!a.quiet) {
    if (!summary.options_used.empty()) fmt::print(stderr, "imucal-fit static: options: {}\n", summary.options_used);
    fmt::print(stderr, "imucal-fit static: {}\n", summary.brief());
    for (const auto& w : summary.warnings) fmt::print(stderr, "imucal-fit static: warning: {}\n", w);
  }
  if (!summary.usable()) {
    fmt::print(stderr, "imucal-fit static: the calibration is not usable; nothing written\n");
    return cli::kFitNotUsable;
  }
  return output_calibration("static", result->calibration, a.output, a.format, a.quiet, summary.full());
}

}  // namespace

Command add_static_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* c = parent.add_subcommand("static", "Calibrate accelerometer and gyroscope from static poses placed by hand");
  c->add_option("inputs", a->inputs,
                "A table (time ax ay az gx gy gz), a gimbal-log/1 run log, or two files "
                "ACCEL GYRO of 'time x y z' each (imu_tk's layout)")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("-o,--output", a->output, "Write the calibration JSON here ('-' for stdout)");
  c->add_option("--columns", a->columns, "0-based table columns: t,ax,ay,az[,gx,gy,gz] (default 0..6)")->delimiter(',');
  c->add_option("--time-scale-s", a->time_scale_s, "Seconds per unit of the time column (1e-9 for ns)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  c->add_option("--accel-sensor", a->accel_sensor, "Accelerometer key: run-log sensor and JSON name")
      ->capture_default_str();
  c->add_option("--gyro-sensor", a->gyro_sensor, "Gyroscope key: run-log sensor and JSON name")->capture_default_str();
  c->add_flag("--no-gyro", a->no_gyro, "Calibrate the accelerometer only");
  c->add_option("--gravity", a->gravity, "Local gravity, m/s^2")->capture_default_str()->check(CLI::PositiveNumber);
  c->add_option("--window-s", a->window_s, "Variance window of the static detector, s")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  c->add_option("--init-rest-s", a->init_rest_s,
                "Length of the initial rest (threshold unit, gyro bias), s; 0: detected (it ends where the "
                "variance leaves the static range)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  c->add_option("--min-pose-s", a->min_pose_s, "Shortest static interval counted as a pose, s")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  c->add_option("--min-poses", a->min_poses,
                "Fewest poses for a threshold to be a candidate (9: the accelerometer's unknowns; a warning below 12)")
      ->capture_default_str();
  c->add_option("--samples-per-pose", a->samples_per_pose,
                "0: one residual per pose mean; N: the N central samples each (imu_tk: 100)")
      ->capture_default_str();
  c->add_option("--gyro-bias", a->gyro_bias, "Gyro bias from the initial rest, or estimated")
      ->capture_default_str()
      ->check(CLI::IsMember({"initial-rest", "estimate"}));
  c->add_option("--gyro-scale-guess", a->gyro_scale_guess,
                "Start of the gyro scale search, rad/s per count (0: from the data)")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--format", a->format, "What stdout gets: the report (text) or the calibration JSON")
      ->capture_default_str()
      ->check(CLI::IsMember({"text", "json"}));
  c->add_flag("-q,--quiet", a->quiet, "No progress or warnings on stderr");
  c->add_flag("-v,--verbose", a->verbose, "Threshold candidates and more on stderr");
  c->footer(
      "Record: 30-50 s at rest, then 12-40 poses (9 at the very least) held 2-5 s each, turned by hand\n"
      "between them, covering all directions of gravity. The rest's length is detected; the warnings name\n"
      "what the poses leave undetermined and which poses would fix it.\n\n"
      "Examples:\n"
      "  imucal-fit static imu.txt -o cal.json                  # t ax ay az gx gy gz per line\n"
      "  imucal-fit static acc.mat gyro.mat --gravity 9.81744   # imu_tk's two files\n"
      "  imucal-fit static run.csv --accel-sensor acc2 --gyro-sensor gyr2 -o cal.json\n\n" +
      cli::exit_codes_help(true, false));
  return {c, [a] { return run_static(*a); }};
}

}  // namespace imucal_fit
