// imucal-fit fit: calibrate an IMU's sensors from a recorded gimbal run.
// Thin: arguments → imucal::FitOptions → imucal::fit_calibration → print.

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <imucal/calibration.hpp>
#include <imucal/encoder_lut.hpp>
#include <imucal/fit.hpp>
#include <imucal/mag_fit.hpp>
#include <imucal/run_log.hpp>
#include <imucal/time_base.hpp>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "calibration_io.hpp"
#include "cli.hpp"
#include "commands.hpp"
#include "report.hpp"

namespace imucal_fit {

namespace {

struct Args {
  std::vector<std::string> logs;
  std::string output;
  std::string report;
  std::string truth;
  std::string encoder_lut_x, encoder_lut_y;
  std::string encoder_harmonics = "auto";
  std::string encoder_lut_out_x, encoder_lut_out_y;
  double field_ut = 0;
  std::vector<std::string> sensors;
  std::string rate_source = "encoder";
  std::string format = "text";
  double gravity = imucal::kStandardGravity;
  double trim_start_s = 0, trim_end_s = 0;
  std::vector<double> trim;
  std::string model = "affine", loss = "none";
  double loss_scale = 0, tau_bound_ms = 20, time_offset_ms = 0, settle_ms = 0;
  bool no_time_offset = false, no_stddev = false;
  bool no_tilt = false;
  bool no_matched_filter = false;
  double rate_window_ms = imucal::DifferentiatorOptions{}.rate_window_s * 1e3;
  double accel_window_ms = imucal::DifferentiatorOptions{}.accel_window_s * 1e3;
  bool quiet = false, verbose = false;
  bool gyro_gsens = false, size_effect = false, temperature = false, temp_matrix = false;
  int temp_degree = 1;
  double temp_reference_c = std::numeric_limits<double>::quiet_NaN();
  std::string temp_column;
};

// The names on the command line, before any work: the logs exist, every output can be
// written (a typo in a folder must not cost the fit).
int check_paths(const Args& a) {
  if (a.logs.empty()) {
    fmt::print(stderr,
               "imucal-fit: no run log given; type imucal-fit RUN.csv -o CAL.json (imucal-fit --help lists the "
               "subcommands)\n");
    return cli::kUsage;
  }
  std::error_code ec;
  if (!std::filesystem::exists(a.logs.front(), ec)) {
    fmt::print(stderr,
               "imucal-fit: {}: no such file; type a run log first (imucal-fit RUN.csv -o CAL.json) or a "
               "subcommand (imucal-fit --help lists them)\n",
               a.logs.front());
    return cli::kUsage;
  }
  if (const int rc = cli::check_input_files("imucal-fit", a.logs); rc != cli::kOk) return rc;
  return cli::check_outputs("imucal-fit", {a.output, a.encoder_lut_out_x, a.encoder_lut_out_y}, {a.report});
}

int run_fit(const Args& a) {
  if (const int rc = check_paths(a); rc != cli::kOk) return rc;
  imucal::FitOptions o;
  o.sensors = a.sensors;
  o.gravity_m_s2 = a.gravity;
  o.fit_base_tilt = !a.no_tilt;
  o.matched_filter = !a.no_matched_filter;
  o.trim_start_s = a.trim.size() == 2 ? a.trim[0] : a.trim_start_s;
  o.trim_end_s = a.trim.size() == 2 ? a.trim[1] : a.trim_end_s;
  o.model = *imucal::parse_fit_model(a.model);
  o.loss = *imucal::parse_robust_loss(a.loss);
  o.loss_scale = a.loss_scale;
  o.fit_time_offset = !a.no_time_offset;
  o.time_offset_bound_s = std::max(a.tau_bound_ms * 1e-3, std::abs(a.time_offset_ms) * 1e-3);
  o.time_offset_s = a.time_offset_ms * 1e-3;
  o.settle_s = a.settle_ms * 1e-3;
  o.compute_stddev = !a.no_stddev;
  o.reference.rate_source = *imucal::parse_rate_source(a.rate_source);
  o.encoder_harmonics =
      a.encoder_harmonics == "auto" ? imucal::FitOptions::kAutoEncoderHarmonics : std::stoi(a.encoder_harmonics);
  if (a.field_ut > 0) o.field_uT = a.field_ut;
  if ((!a.encoder_lut_out_x.empty() || !a.encoder_lut_out_y.empty()) && o.encoder_harmonics == 0) {
    fmt::print(stderr, "imucal-fit: --encoder-lut-out-x/-y need the encoder self-calibration (--encoder-harmonics "
                       "auto or K, not 0)\n");
    return cli::kUsage;
  }
  o.reference.differentiator.rate_window_s = a.rate_window_ms * 1e-3;
  o.reference.differentiator.accel_window_s = a.accel_window_ms * 1e-3;
  o.terms.gyro_g_sensitivity = a.gyro_gsens;
  o.terms.size_effect = a.size_effect;
  o.terms.temperature = a.temperature;
  o.terms.temperature_degree = a.temp_degree;
  o.terms.temperature_matrix = a.temp_matrix;
  o.terms.temperature_reference_c = a.temp_reference_c;
  o.terms.temperature_column = a.temp_column;
  if (a.verbose) o.log = [](std::string_view s) { fmt::print(stderr, "imucal-fit: {}\n", s); };
  if (const int rc = load_encoder_luts(a.encoder_lut_x, a.encoder_lut_y, o.reference); rc != cli::kOk) return rc;
  if (const auto err = o.validate(); !err.empty()) {
    fmt::print(stderr, "imucal-fit: {}\n", err);
    return cli::kUsage;
  }
  std::vector<imucal::RunLog> logs;
  std::vector<imucal::TimeBase> time_bases;
  for (const auto& path : a.logs) {
    imucal::ReadLogReport report;
    auto log = read_gimbal_run(path, &report);
    if (!log) {
      fmt::print(stderr, "imucal-fit: {}\n", log.error().what());
      return cli::kRuntimeFailure;
    }
    print_read_report("imucal-fit", report, a.quiet);
    if (!a.quiet)
      fmt::print(stderr, "imucal-fit: {}: {} rows, sensors: {}\n", path, log->rows(), fmt::join(log->sensors(), " "));
    auto tb = imucal::time_base(*log);
    if (!tb) {
      fmt::print(stderr, "imucal-fit: {}: {}\n", path, tb.error().what());
      return cli::kRuntimeFailure;
    }
    if (!a.quiet) {
      fmt::print(stderr, "imucal-fit: {}\n", tb->describe());
      for (const auto& w : tb->warnings) fmt::print(stderr, "imucal-fit: warning: {}: {}\n", path, w);
    }
    time_bases.push_back(std::move(*tb));
    logs.push_back(std::move(*log));
  }

  auto result = imucal::fit_calibration(logs, o);
  if (!result) {
    fmt::print(stderr, "imucal-fit: {}\n", result.error().what());
    return cli::kRuntimeFailure;
  }
  imucal::record_time_bases(result->calibration, time_bases);
  const auto& summary = result->summary;
  if (!a.quiet) {
    fmt::print(stderr, "imucal-fit: {}\n", summary.brief());
    for (const auto& w : summary.warnings) fmt::print(stderr, "imucal-fit: warning: {}\n", w);
  }
  if (!summary.usable()) {
    fmt::print(stderr, "imucal-fit: the fit is not usable ({}); no calibration written\n",
               imucal::to_string(summary.termination));
    return cli::kFitNotUsable;
  }
  if (!a.output.empty()) {
    if (a.output == "-") {
      std::fputs(imucal::format_calibration(result->calibration).c_str(), stdout);
    } else if (auto w = imucal::write_calibration(a.output, result->calibration); !w) {
      fmt::print(stderr, "imucal-fit: {}\n", w.error().what());
      return cli::kRuntimeFailure;
    } else if (!a.quiet) {
      fmt::print(stderr, "imucal-fit: wrote {}\n", a.output);
    }
  }
  for (auto [path, axis] : {std::pair{&a.encoder_lut_out_x, 'x'}, std::pair{&a.encoder_lut_out_y, 'y'}}) {
    if (path->empty()) continue;
    const auto it = std::find_if(summary.encoder.begin(), summary.encoder.end(),
                                 [axis](const auto& r) { return r.axis == axis; });
    if (it == summary.encoder.end() || !it->lut) {
      fmt::print(stderr, "imucal-fit: encoder {} was not self-calibrated (see the warnings); {} not written\n", axis,
                 *path);
      return cli::kFitNotUsable;
    }
    imucal::EncoderLut lut = *it->lut;
    auto prov = lut.provenance();
    prov.source_run = std::filesystem::path(a.logs.front()).filename().string();
    lut.set_provenance(prov);
    imucal::LutHeaderOptions ho;
    ho.symbol = fmt::format("encoder_lut_{}", axis);
    auto w = std::filesystem::path(*path).extension() == ".h" ? imucal::write_lut_c_header(*path, lut, ho)
                                                              : imucal::write_lut_csv(*path, lut);
    if (!w) {
      fmt::print(stderr, "imucal-fit: {}\n", w.error().what());
      return cli::kRuntimeFailure;
    }
    if (!a.quiet) fmt::print(stderr, "imucal-fit: wrote {}\n", *path);
  }
  if (a.format == "json") {
    if (a.output != "-") std::fputs(imucal::format_calibration(result->calibration).c_str(), stdout);
  } else {
    if (!summary.comparison.empty()) std::fputs((imucal::model_comparison_table(summary) + "\n").c_str(), stdout);
    std::fputs(imucal::fit_table(summary).c_str(), stdout);
    if (summary.magnetometer) std::fputs(("\n" + summary.magnetometer->full()).c_str(), stdout);
  }
  std::optional<imucal::Calibration> truth;
  if (!a.truth.empty()) {
    auto t = read_calibration_file(a.truth, "imucal-fit");
    if (!t) {
      fmt::print(stderr, "imucal-fit: {}\n", t.error().what());
      return cli::kRuntimeFailure;
    }
    truth = std::move(*t);
  }
  if (!a.report.empty()) {
    std::vector<std::string> others;
    for (const auto* p : {&a.encoder_lut_x, &a.encoder_lut_y})
      if (!p->empty()) others.push_back(*p);
    if (truth) others.push_back(a.truth);
    if (const int rc =
            report_for_fit(a.report, a.logs, logs, *result, o, others, a.quiet, truth ? &*truth : nullptr, a.truth);
        rc != cli::kOk)
      return rc;
  }
  if (truth) std::fputs(("\n" + imucal::truth_comparison_table(result->calibration, *truth)).c_str(), stdout);
  return cli::kOk;
}

}  // namespace

imucal::Result<imucal::RunLog> read_gimbal_run(const std::string& path, imucal::ReadLogReport* report) {
  imucal::ReadLogOptions o = log_options();
  o.required_columns = {"t", "x_angle_meas", "y_angle_meas"};
  o.require_increasing_time = true;
  imucal::ReadLogReport local;
  const bool print = !report;  // a caller without a report gets its notes and warnings printed
  if (!report) report = &local;
  auto log = imucal::read_run_log(path, o, report);
  if (log && print) print_read_report("imucal-fit", *report, false);
  if (log && log->sensors().empty())
    return imucal::fail(imucal::Errc::invalid_data,
                        "no sensor columns in the header (expected e.g. gyr1_x, gyr1_y, gyr1_z or acc1_x, acc1_y, "
                        "acc1_z; log-format.md)",
                        path, report->header_line);
  if (log && log->recording_end == imucal::RecordingEnd::interrupted)
    fmt::print(stderr,
               "imucal-fit: warning: {}: no final `# stop:` line: the recording was interrupted (killed or power "
               "lost), its last rows may be missing\n",
               path);
  return log;
}

int load_encoder_luts(const std::string& x_path, const std::string& y_path, imucal::ReferenceOptions& ref) {
  for (auto [path, lut] : {std::pair{&x_path, &ref.encoder_lut_x}, std::pair{&y_path, &ref.encoder_lut_y}}) {
    if (path->empty()) continue;
    // The C header imucal-encoder writes for the firmware, or its CSV table.
    auto table = std::filesystem::path(*path).extension() == ".h" ? imucal::read_lut_c_header(*path)
                                                                  : imucal::read_lut_csv(*path);
    if (!table) {
      fmt::print(stderr, "imucal-fit: {}\n", table.error().what());
      return cli::kRuntimeFailure;
    }
    *lut = std::make_shared<imucal::EncoderLut>(std::move(*table));
  }
  return cli::kOk;
}

imucal::Result<imucal::Calibration> read_si_calibration(const std::string& path) {
  // The reader refuses a gyro or accelerometer whose unit is not SI (calibration.hpp).
  return read_calibration_file(path, "imucal-fit");
}

Command add_fit_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* fit = parent.add_subcommand("fit", "Fit the gyros, accelerometers and magnetometer of a run log (the default subcommand)");
  // No ->required() and no CLI::ExistingFile here: run_fit checks the names, because
  // CLI11 answers a missing one with "logs is required" or "argument was not expected".
  fit->add_option("logs", a->logs,
                  "Run log(s) in the gimbal-log/1 CSV format; several runs of one IMU are fitted together "
                  "(shared parameters and tilt, one time offset per log)");
  fit->add_option("--model", a->model,
                  "Sensor model: affine (M, b), seed1 diag(s)(DCM y + o), seed2 diag(s) DCM y + o, or best "
                  "(all three, lowest BIC per sensor, comparison table)")
      ->capture_default_str()
      ->check(CLI::IsMember({"affine", "seed1", "seed2", "best"}));
  fit->add_option("--loss", a->loss, "Robust loss against glitches: none, huber or cauchy")
      ->capture_default_str()
      ->check(CLI::IsMember({"none", "huber", "cauchy"}));
  fit->add_option("--loss-scale", a->loss_scale,
                  "Loss threshold in robust standard deviations (0: Huber 1.345, Cauchy 2.385)")
      ->check(CLI::NonNegativeNumber);
  fit->add_option("--tau-bound-ms", a->tau_bound_ms, "Search range of the IMU time offset tau, +-ms")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1000.0));
  fit->add_option("--time-offset-ms", a->time_offset_ms, "Start value of tau (the fixed value with --no-time-offset), ms")
      ->check(CLI::Range(-1000.0, 1000.0));
  fit->add_flag("--no-time-offset", a->no_time_offset, "Do not estimate tau");
  fit->add_option("--trim", a->trim, "Ignore the first and last seconds of each run: START_S,END_S")
      ->expected(2)
      ->delimiter(',')
      ->check(CLI::NonNegativeNumber);
  fit->add_option("--settle-ms", a->settle_ms, "Ignore this long after each change of a commanded reference")
      ->check(CLI::NonNegativeNumber);
  fit->add_flag("--no-stddev", a->no_stddev, "Skip the standard deviations (slightly faster)");
  fit->add_option("-o,--output", a->output, "Write the calibration JSON here ('-' for stdout)");
  fit->add_option("--sensors", a->sensors, "Sensors to fit (default: every gyro and accelerometer in the log and, when the log has it, "
                  "the magnetometer comp, normalised to a field of 1 unless --field-ut)")
      ->delimiter(',')
      ->check(CLI::IsMember({"acc1", "acc2", "gyr1", "gyr2", "comp"}));
  fit->add_option("--gravity", a->gravity, "Local gravity, m/s^2")->capture_default_str()->check(CLI::PositiveNumber);
  fit->add_flag("--no-tilt", a->no_tilt, "Assume a level base instead of estimating its tilt");
  fit->add_flag("--no-matched-filter", a->no_matched_filter,
                "Compare raw samples with the smoothed reference (biases the lever arms at sharp ramps)");
  fit->add_option("--rate-window-ms", a->rate_window_ms, "Differentiator window for the encoder rates, ms")
      ->capture_default_str()
      ->check(CLI::Range(8.0, 2000.0));
  fit->add_option("--accel-window-ms", a->accel_window_ms, "Differentiator window for the encoder accelerations, ms")
      ->capture_default_str()
      ->check(CLI::Range(8.0, 2000.0));
  fit->add_option("--rate-source", a->rate_source, "Reference rates from the encoder angles or the servos' measured rates")
      ->capture_default_str()
      ->check(CLI::IsMember({"encoder", "servo"}));
  fit->add_option("--trim-start-s", a->trim_start_s, "Ignore the first seconds of the run")->check(CLI::NonNegativeNumber);
  fit->add_option("--trim-end-s", a->trim_end_s, "Ignore the last seconds of the run")->check(CLI::NonNegativeNumber);
  fit->add_option("--encoder-lut-x", a->encoder_lut_x,
                  "Encoder table of servo X (imucal-encoder's CSV, or its .h): correct x_angle_meas first. "
                  "Only for logs recorded without the table in the servo firmware")
      ->check(CLI::ExistingFile);
  fit->add_option("--encoder-lut-y", a->encoder_lut_y, "Encoder table of servo Y, as --encoder-lut-x")
      ->check(CLI::ExistingFile);
  fit->add_option("--encoder-harmonics", a->encoder_harmonics,
                  "Self-calibrate the encoders: fit harmonics 1..K of each encoder's periodic error with the "
                  "sensors, for every axis that turns a full revolution. auto: K in 0..8 chosen from the data "
                  "(printed with each harmonic's amplitude); 0: off; K: forced (3 covers a misaligned magnet)")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& v) -> std::string {
            if (v == "auto") return {};
            int k = -1;
            const auto r = std::from_chars(v.data(), v.data() + v.size(), k);
            if (r.ec != std::errc() || r.ptr != v.data() + v.size() || k < 0 || k > 16)
              return "expected auto or an integer in [0, 16], got " + v;
            return {};
          },
          "auto|0..16"));
  fit->add_option("--encoder-lut-out-x", a->encoder_lut_out_x,
                  "With --encoder-harmonics: write servo X's table (CSV, or the firmware header for a .h name)");
  fit->add_option("--encoder-lut-out-y", a->encoder_lut_out_y, "The same for servo Y");
  fit->add_option("--field-ut", a->field_ut,
                  "Magnetometer (comp, fitted when the log has it): local field strength, uT; without it the "
                  "field is normalised to 1")
      ->check(CLI::PositiveNumber);
  fit->add_option("--report", a->report,
                  "Write a report folder here: index.html (self-contained), figures as PNG and SVG, their data "
                  "and gnuplot scripts (needs gnuplot)");
  fit->add_flag("--gyro-gsens", a->gyro_gsens,
                "Fit each gyro's g-sensitivity (3x3; stored as the correction G, omega = M y + b + G f, f the "
                "reference specific force at the gimbal centre; printed as the datasheet's S = -G in deg/s/g)");
  fit->add_flag("--size-effect", a->size_effect,
                "Fit the accelerometers' size effect: the y and z axes' positions relative to the x axis");
  fit->add_flag("--temperature", a->temperature,
                "Fit offset and scale as polynomials in each sensor's temperature column (give logs recorded at "
                "several temperatures)");
  fit->add_option("--temp-degree", a->temp_degree, "Degree of the temperature polynomials")
      ->capture_default_str()
      ->check(CLI::Range(1, imucal::kMaxTemperatureDegree));
  fit->add_flag("--temp-matrix", a->temp_matrix, "Let the whole matrix vary with temperature, not only the scales");
  fit->add_option("--temp-reference", a->temp_reference_c,
                  "Reference temperature, degC (default: each sensor's mean temperature in the logs)");
  fit->add_option("--temp-column", a->temp_column,
                  "Temperature column for every sensor (default: temp_l3g4200d for gyr1, temp_mpu6050 otherwise)");
  fit->add_option("--truth", a->truth, "A calibration JSON with the true parameters (simulator): print the errors")
      ->check(CLI::ExistingFile);
  fit->add_option("--format", a->format, "What stdout gets: the parameter table (text) or the calibration JSON")
      ->capture_default_str()
      ->check(CLI::IsMember({"text", "json"}));
  fit->add_flag("-q,--quiet", a->quiet, "No progress or warnings on stderr");
  fit->add_flag("-v,--verbose", a->verbose, "More diagnostics on stderr");
  fit->footer(
      "Examples:\n"
      "  imucal-fit run.csv -o cal.json\n"
      "  imucal-fit run.csv --sensors gyr1,acc1 --gravity 9.8086 -o cal.json\n"
      "  imucal-fit slow.csv fast.csv --model best --loss huber -o cal.json\n"
      "  imucal-fit run.csv --trim 2,1 --settle-ms 200 --tau-bound-ms 50\n"
      "  imucal-fit cold.csv room.csv warm.csv --temperature --gyro-gsens --size-effect -o cal.json\n"
      "  imucal-fit run.csv --truth truth.json      # simulator runs: errors against the truth\n"
      "  imucal-fit run.csv --encoder-lut-out-x lut-x.csv --encoder-lut-out-y lut-y.h   # the fit's encoder tables\n"
      "  imucal-fit run.csv --encoder-harmonics 0      # no encoder self-calibration\n"
      "  imucal-fit run.csv --field-ut 48.9 -o cal.json   # gyros, accelerometers and comp in one file\n\n" +
      cli::exit_codes_help(true, false));

  return {fit, [a] { return run_fit(*a); }};
}

}  // namespace imucal_fit
