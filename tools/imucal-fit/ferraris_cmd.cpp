// imucal-fit ferraris: six static poses and three full turns, calibrated in closed
// form exactly as imucal does it (docs/ferraris.md). Thin: read the session, take the
// sections (section list, label column, or found), calibrate_ferraris, write.

#include <fmt/format.h>

#include <cstdio>
#include <imucal/ferraris.hpp>
#include <imucal/imu_series.hpp>
#include <memory>
#include <string>
#include <vector>

#include "calibration_io.hpp"
#include "cli.hpp"
#include "commands.hpp"
#include "imu_table.hpp"

namespace imucal_fit {

namespace {

constexpr const char* kWho = "imucal-fit ferraris";

struct Args {
  std::string session, sections, output, format = "text", imucal_output;
  std::vector<int> columns;
  bool find = false, quiet = false;
  imucal::FerrarisOptions options;
};

int run_ferraris(Args a) {
  if (const int rc = cli::check_outputs(kWho, {a.output, a.imucal_output}); rc != cli::kOk) return rc;
  if (const auto err = a.options.validate(); !err.empty()) {
    fmt::print(stderr, "{}: {}\n", kWho, err);
    return cli::kUsage;
  }
  if (a.find && !a.sections.empty()) {
    fmt::print(stderr, "{}: give --sections or --find, not both\n", kWho);
    return cli::kUsage;
  }
  imucal::ImuSeries series;
  std::vector<std::string> labels;
  if (a.columns.empty() && !is_named_imu_table(a.session) && is_run_log(a.session)) {
    auto log = read_log(kWho, a.session, a.quiet);
    auto s = log ? imucal::imu_series_from_log(*log, a.options.accel_name, a.options.gyro_name)
                 : imucal::Result<imucal::ImuSeries>(std::unexpected(log.error()));
    if (!s) {
      fmt::print(stderr, "{}: {}\n", kWho, s.error().what());
      return cli::kRuntimeFailure;
    }
    series = std::move(*s);
  } else {
    auto t = read_named_imu_table(a.session, a.options.rate_hz, a.columns);
    if (!t) {
      fmt::print(stderr, "{}: {}\n", kWho, t.error().what());
      return cli::kRuntimeFailure;
    }
    if (!a.quiet)
      for (const auto& n : t->notes) fmt::print(stderr, "{}: {}: note: {}\n", kWho, a.session, n);
    series = std::move(t->series);
    labels = std::move(t->labels);
  }
  if (!a.quiet)
    fmt::print(stderr, "{}: {} samples at {:g} Hz ({})\n", kWho, series.size(),
               a.options.rate_hz > 0 ? a.options.rate_hz : series.rate_hz(),
               a.options.rate_hz > 0 ? "--rate-hz" : "from t");
  imucal::Result<imucal::FerrarisSections> sections = std::unexpected(imucal::Error{});
  std::string source;
  if (!a.sections.empty()) {
    sections = imucal::read_ferraris_section_list(a.sections, series.size());
    source = "section list " + a.sections;
  } else if (!labels.empty() && !a.find) {
    sections = imucal::ferraris_sections_from_labels(labels);
    if (!sections) sections.error().message = a.session + ": " + sections.error().message;
    source = "label column part";
  } else {
    std::vector<std::string> report;
    sections = imucal::find_ferraris_sections(series, a.options, &report);
    source = "found automatically";
    if (!a.quiet)
      for (const auto& l : report) fmt::print(stderr, "{}: {}\n", kWho, l);
  }
  if (!sections) {
    fmt::print(stderr, "{}: {}\n", kWho, sections.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.quiet) fmt::print(stderr, "{}: sections: {}\n", kWho, source);
  auto r = imucal::calibrate_ferraris(series, *sections, a.options);
  if (!r) {
    fmt::print(stderr, "{}: {}\n", kWho, r.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.quiet)
    for (const auto& w : r->warnings) fmt::print(stderr, "{}: warning: {}\n", kWho, w);
  if (!a.imucal_output.empty()) {
    std::FILE* f = std::fopen(a.imucal_output.c_str(), "wb");
    const std::string text = imucal::format_imucal_json(r->info);
    if (!f || std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fclose(f) != 0) {
      fmt::print(stderr, "{}: cannot write {}\n", kWho, a.imucal_output);
      return cli::kRuntimeFailure;
    }
    if (!a.quiet) fmt::print(stderr, "{}: wrote {} (imucal's calibration-info JSON)\n", kWho, a.imucal_output);
  }
  return output_calibration("ferraris", r->calibration, a.output, a.format, a.quiet, r->summary());
}

}  // namespace

Command add_ferraris_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* c = parent.add_subcommand("ferraris", "Six static poses and three full turns, calibrated as imucal does it");
  c->add_option("session", a->session,
                "CSV with a header naming acc_x..acc_z and gyr_x..gyr_z (imucal's layout; a `part` column labels "
                "the sections), or a gimbal-log/1 run log")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("-o,--output", a->output, "Write the calibration JSON here ('-' for stdout)");
  c->add_option("--sections", a->sections, "imucal's section-list JSON: {\"x_p\": {\"start\": S, \"end\": E}, ...}")
      ->check(CLI::ExistingFile);
  c->add_flag("--find", a->find, "Find the sections even if the session has a label column");
  c->add_option("--imucal-output", a->imucal_output, "Also write imucal's calibration-info JSON here");
  c->add_option("--rate-hz", a->options.rate_hz,
                "Sampling rate (imucal's sampling_rate_hz); needed without a t column, used instead of t if given")
      ->check(CLI::PositiveNumber);
  c->add_option("--columns", a->columns, "0-based columns t,ax,ay,az,gx,gy,gz instead of the header names")
      ->delimiter(',');
  c->add_option("--acc-unit", a->options.acc_unit, "Unit of the accelerometer input (imucal's from_acc_unit)")
      ->capture_default_str();
  c->add_option("--gyr-unit", a->options.gyr_unit,
                "Unit of the gyroscope input: deg/s, rad/s, or another (e.g. a.u.: turns not checked)")
      ->capture_default_str();
  c->add_option("--gravity", a->options.gravity, "imucal's grav, m/s^2 (negative if +axis up reads -g)")
      ->capture_default_str();
  c->add_option("--expected-angle", a->options.expected_angle,
                "imucal's expected_angle of each turn, in the gyro unit x s (clockwise: -360)")
      ->capture_default_str();
  c->add_option("--max-angle-error-deg", a->options.max_angle_error_deg,
                "Refuse a turn further than this from the expected angle")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  c->add_option("--accel-sensor", a->options.accel_name, "Accelerometer key in the JSON (and run log)")
      ->capture_default_str();
  c->add_option("--gyro-sensor", a->options.gyro_name, "Gyroscope key in the JSON (and run log)")->capture_default_str();
  c->add_option("--format", a->format, "What stdout gets: the report (text) or the calibration JSON")
      ->capture_default_str()
      ->check(CLI::IsMember({"text", "json"}));
  c->add_flag("-q,--quiet", a->quiet, "No progress or warnings on stderr");
  c->footer(
      "Sections: --sections FILE, else the session's `part` column, else found (static detector and\n"
      "full turns between the poses; what was found is printed). Equations and units: docs/ferraris.md.\n\n"
      "Examples:\n"
      "  imucal-fit ferraris session.csv --sections list.json --rate-hz 102.4 -o cal.json\n"
      "  imucal-fit ferraris labelled.csv --rate-hz 100 --imucal-output imucal.json -o cal.json\n\n" +
      cli::exit_codes_help(false, false));
  return {c, [a] { return run_ferraris(*a); }};
}

}  // namespace imucal_fit
