// imucal-fit validate: errors of a calibration's signals against the gimbal's
// reference on another run (the seed's Table 4.2), and on the fit run if given.

#include <fmt/format.h>

#include <cstdio>
#include <imucal/calibration.hpp>
#include <imucal/run_log.hpp>
#include <imucal/validation.hpp>
#include <memory>
#include <string>
#include <vector>

#include "cli.hpp"
#include "commands.hpp"
#include "report.hpp"

namespace imucal_fit {

namespace {

struct Args {
  std::string calibration, run, fit_run, report;
  std::vector<std::string> sensors;
  std::string format = "text";
  double trim_start_s = 0, trim_end_s = 0;
  bool quiet = false;
  std::string encoder_lut_x, encoder_lut_y;
  bool no_encoder_correction = false;
};

std::string json_errors(const imucal::ValidationSummary& v) {
  std::string s = "{";
  bool first = true;
  for (const auto& [name, e] : v.sensors) {
    s += fmt::format("{}\"{}\": {{\"unit\": \"{}\", \"samples\": {}, \"mean_abs\": [{}, {}, {}], \"rms\": [{}, {}, {}]}}",
                     first ? "" : ", ", name, e.unit, e.samples, e.errors.mean_abs[0], e.errors.mean_abs[1],
                     e.errors.mean_abs[2], e.errors.rms[0], e.errors.rms[1], e.errors.rms[2]);
    first = false;
  }
  return s + "}";
}

int run_validate(const Args& a) {
  if (const int rc = cli::check_outputs("imucal-fit", {}, {a.report}); rc != cli::kOk) return rc;
  auto cal = read_si_calibration(a.calibration);
  if (!cal) {
    fmt::print(stderr, "imucal-fit: {}\n", cal.error().what());
    return cli::kRuntimeFailure;
  }
  imucal::ValidationOptions o;
  o.sensors = a.sensors;
  o.use_encoder_correction = !a.no_encoder_correction;
  if (const int rc = load_encoder_luts(a.encoder_lut_x, a.encoder_lut_y, o.reference); rc != cli::kOk) return rc;
  o.trim_start_s = a.trim_start_s;
  o.trim_end_s = a.trim_end_s;
  if (!a.quiet) o.log = [](std::string_view w) { fmt::print(stderr, "imucal-fit: warning: {}\n", w); };
  std::vector<std::pair<std::string, imucal::ValidationSummary>> results;
  std::vector<ValidatedRun> runs;
  for (const auto& [label, path] : {std::pair<std::string, std::string>{"validation run", a.run},
                                    std::pair<std::string, std::string>{"fit run", a.fit_run}}) {
    if (path.empty()) continue;
    auto log = read_gimbal_run(path);
    if (!log) {
      fmt::print(stderr, "imucal-fit: {}\n", log.error().what());
      return cli::kRuntimeFailure;
    }
    auto v = imucal::validate_calibration(*cal, *log, o);
    if (!v) {
      fmt::print(stderr, "imucal-fit: {}: {}\n", path, v.error().what());
      return cli::kRuntimeFailure;
    }
    results.emplace_back(label + " " + path, std::move(*v));
    if (!a.report.empty()) runs.push_back({label + " " + path, path, std::move(*log), nullptr});
  }
  if (!a.report.empty()) {
    for (std::size_t i = 0; i < runs.size(); ++i) runs[i].summary = &results[i].second;
    if (const int rc = report_for_validate(a.report, a.calibration, *cal, runs, a.trim_start_s, a.trim_end_s, a.quiet);
        rc != cli::kOk)
      return rc;
  }
  if (a.format == "json") {
    std::string s = "{\"schema_version\": 1, \"validation\": " + json_errors(results[0].second);
    if (results.size() > 1) s += ", \"fit\": " + json_errors(results[1].second);
    std::puts((s + "}").c_str());
  } else {
    for (std::size_t i = 0; i < results.size(); ++i)
      fmt::print("{}{}: calibrated minus reference\n{}", i ? "\n" : "", results[i].first, results[i].second.table());
  }
  return cli::kOk;
}

}  // namespace

Command add_validate_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* cmd = parent.add_subcommand("validate", "Errors of a calibration against the reference on another run");
  cmd->add_option("calibration", a->calibration, "Calibration JSON (imucal-calibration/1)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("run", a->run, "Run log to validate on (not the one the fit used)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--fit-run", a->fit_run, "Also report the figures on the fit's own run")->check(CLI::ExistingFile);
  cmd->add_option("--sensors", a->sensors, "Sensors to check (default: every calibrated gyro and accelerometer)")
      ->delimiter(',')
      ->check(CLI::IsMember({"acc1", "acc2", "gyr1", "gyr2"}));
  cmd->add_option("--trim-start-s", a->trim_start_s, "Ignore the first seconds of each run")->check(CLI::NonNegativeNumber);
  cmd->add_option("--trim-end-s", a->trim_end_s, "Ignore the last seconds of each run")->check(CLI::NonNegativeNumber);
  cmd->add_option("--report", a->report,
                  "Write a report folder here: index.html with bar charts of the errors per run, the signals of "
                  "the validation run, figures as PNG and SVG (needs gnuplot)");
  cmd->add_option("--encoder-lut-x", a->encoder_lut_x,
                  "Encoder table of servo X applied to x_angle_meas first, as in the fit (CSV or .h)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--encoder-lut-y", a->encoder_lut_y, "The same for servo Y")->check(CLI::ExistingFile);
  cmd->add_flag("--no-encoder-correction", a->no_encoder_correction,
                "Ignore the calibration's encoder self-calibration (encoder_harmonics)");
  cmd->add_flag("-q,--quiet", a->quiet, "No progress on stderr");
  cmd->add_option("--format", a->format, "Output: text table or json")
      ->capture_default_str()
      ->check(CLI::IsMember({"text", "json"}));
  cmd->footer(
      "Per sensor and axis: mean absolute and RMS error of (matrix*raw + offset) against the gimbal's\n"
      "reference (encoder kinematics at t + tau, with the calibration's lever arms, tilt and gravity).\n\n"
      "Examples:\n"
      "  imucal-fit validate cal.json run2.csv\n"
      "  imucal-fit validate cal.json run2.csv --fit-run run1.csv --format json\n\n" +
      cli::exit_codes_help(false, false));
  return {cmd, [a] { return run_validate(*a); }};
}

}  // namespace imucal_fit
