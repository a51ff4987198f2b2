// imucal-fit mag: hard/soft iron and alignment of the magnetometer from a gimbal run,
// or (--free) hard and soft iron from a hand-waved recording without a gimbal.
// Thin: arguments → imucal::MagFitOptions → imucal::fit_magnetometer → print
// (--free: imucal::MagFreeOptions → imucal::fit_magnetometer_free).

#include <fmt/format.h>

#include <cstdio>
#include <imucal/calibration.hpp>
#include <imucal/mag_fit.hpp>
#include <imucal/mag_free.hpp>
#include <imucal/run_log.hpp>
#include <memory>
#include <string>
#include <vector>

#include "calibration_io.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace imucal_fit {

namespace {

struct Args {
  std::string log, output, merge, format = "text", sensor = "comp", rate_source = "encoder";
  double field_ut = 0;
  double trim_start_s = 0, trim_end_s = 0;
  bool left_handed = false, quiet = false, verbose = false;
  bool free = false, no_accel = false;
  std::vector<int> columns;
  double coverage_warn = 0.5;
  CLI::App* app = nullptr;
};

// --free: any table of raw magnetometer samples (and optionally accelerometer ones).
int run_mag_free(const Args& a, imucal::Calibration cal) {
  for (const char* opt : {"--left-handed", "--rate-source", "--trim-start-s", "--trim-end-s"})
    if (a.app->count(opt) > 0) {
      fmt::print(stderr, "imucal-fit mag: {} needs a gimbal run; it does not apply with --free\n", opt);
      return cli::kUsage;
    }
  imucal::MagFreeOptions o;
  if (a.field_ut > 0) o.field_uT = a.field_ut;
  o.use_accel = !a.no_accel;
  o.coverage_warn = a.coverage_warn;
  if (a.verbose) o.log = [](std::string_view s) { fmt::print(stderr, "imucal-fit mag: {}\n", s); };
  imucal::MagTableColumns cols{a.columns};
  if (auto err = cols.validate(); !err.empty()) {
    fmt::print(stderr, "imucal-fit mag: --columns: {}\n", err);
    return cli::kUsage;
  }
  auto table = imucal::read_mag_table(a.log, cols);
  if (!table) {
    fmt::print(stderr, "imucal-fit mag: {}\n", table.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.quiet)
    for (const auto& n : table->notes) fmt::print(stderr, "imucal-fit mag: {}: note: {}\n", a.log, n);
  auto r = imucal::fit_magnetometer_free(table->mag, table->accel, o);
  if (!r) {
    fmt::print(stderr, "imucal-fit mag: {}: {}\n", a.log, r.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.quiet) {
    fmt::print(stderr, "imucal-fit mag: {}\n", r->brief());
    if (!r->aligned)
      fmt::print(stderr,
                 "imucal-fit mag: note: without accelerometer columns the magnetometer's rotation against the "
                 "vehicle is not observable: the calibration is into its own axes\n");
    for (const auto& w : r->warnings) fmt::print(stderr, "imucal-fit mag: warning: {}\n", w);
  }
  if (!r->usable()) {
    fmt::print(stderr, "imucal-fit mag: the fit is not usable; nothing written\n");
    return cli::kFitNotUsable;
  }
  cal.sensors[a.sensor] = r->calibration;
  return output_calibration("mag", cal, a.output, a.format, a.quiet, r->full());
}

// The calibration --merge names (empty without it); nullopt, after the message, when unreadable.
std::optional<imucal::Calibration> merge_base(const Args& a) {
  if (a.merge.empty()) return imucal::Calibration{};
  auto base = read_calibration_file(a.merge, "imucal-fit mag");
  if (!base) {
    fmt::print(stderr, "imucal-fit mag: {}\n", base.error().what());
    return std::nullopt;
  }
  return std::move(*base);
}

int run_mag(const Args& a) {
  if (const int rc = cli::check_outputs("imucal-fit mag", {a.output}); rc != cli::kOk) return rc;
  if (a.free) {
    auto cal = merge_base(a);
    if (!cal) return cli::kRuntimeFailure;
    return run_mag_free(a, std::move(*cal));
  }
  imucal::MagFitOptions o;
  o.sensor = a.sensor;
  if (a.field_ut > 0) o.field_uT = a.field_ut;
  o.right_handed = !a.left_handed;
  o.trim_start_s = a.trim_start_s;
  o.trim_end_s = a.trim_end_s;
  o.reference.rate_source = *imucal::parse_rate_source(a.rate_source);
  if (a.verbose) o.log = [](std::string_view s) { fmt::print(stderr, "imucal-fit mag: {}\n", s); };
  if (const auto err = o.validate(); !err.empty()) {
    fmt::print(stderr, "imucal-fit mag: {}\n", err);
    return cli::kUsage;
  }
  auto log = read_log("imucal-fit mag", a.log, a.quiet);
  if (!log) {
    fmt::print(stderr, "imucal-fit mag: {}\n", log.error().what());
    return cli::kRuntimeFailure;
  }
  auto merged = merge_base(a);
  if (!merged) return cli::kRuntimeFailure;
  imucal::Calibration cal = std::move(*merged);
  auto r = imucal::fit_magnetometer(*log, o);
  if (!r) {
    fmt::print(stderr, "imucal-fit mag: {}: {}\n", a.log, r.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.quiet) {
    fmt::print(stderr, "imucal-fit mag: {}\n", r->summary.brief());
    for (const auto& w : r->summary.warnings) fmt::print(stderr, "imucal-fit mag: warning: {}\n", w);
  }
  if (!r->summary.usable()) {
    fmt::print(stderr, "imucal-fit mag: the fit is not usable; nothing written\n");
    return cli::kFitNotUsable;
  }
  cal.sensors[a.sensor] = r->calibration;
  return output_calibration("mag", cal, a.output, a.format, a.quiet, r->summary.full());
}

}  // namespace

Command add_mag_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* c = parent.add_subcommand("mag", "Calibrate the magnetometer (hard/soft iron, alignment) from a gimbal run");
  a->app = c;
  c->add_option("log", a->log, "Run log (gimbal-log/1) with both axes turning; with --free any table of raw samples")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_flag("--free", a->free,
              "No gimbal: hard and soft iron from the sensor turned by hand (ellipsoid fit); accelerometer "
              "columns, when the table has them, give the rotation to the accelerometer and the dip");
  c->add_option("--columns", a->columns,
                "--free: 0-based columns T,MX,MY,MZ[,AX,AY,AZ] (T -1: no time); default: by header name or count")
      ->delimiter(',');
  c->add_flag("--no-accel", a->no_accel, "--free: ignore accelerometer columns");
  c->add_option("--coverage-warn", a->coverage_warn, "--free: warn below this share of the sphere covered")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  c->add_option("-o,--output", a->output, "Write the calibration JSON here ('-' for stdout)");
  c->add_option("--merge", a->merge, "Start from this calibration JSON (e.g. from `imucal-fit fit`) and add comp to it")
      ->check(CLI::ExistingFile);
  c->add_option("--field-ut", a->field_ut,
                "Local field strength, uT (unit uT); without it the field is normalised to 1")
      ->check(CLI::PositiveNumber);
  c->add_option("--sensor", a->sensor, "Magnetometer in the log")->capture_default_str();
  c->add_flag("--left-handed", a->left_handed, "The magnetometer's axes are mirrored (det M < 0)");
  c->add_option("--rate-source", a->rate_source, "Reference from the encoder angles or the servos' rates")
      ->capture_default_str()
      ->check(CLI::IsMember({"encoder", "servo"}));
  c->add_option("--trim-start-s", a->trim_start_s, "Ignore the first seconds of the run")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--trim-end-s", a->trim_end_s, "Ignore the last seconds of the run")->check(CLI::NonNegativeNumber);
  c->add_option("--format", a->format, "What stdout gets: the report (text) or the calibration JSON")
      ->capture_default_str()
      ->check(CLI::IsMember({"text", "json"}));
  c->add_flag("-q,--quiet", a->quiet, "No progress or warnings on stderr");
  c->add_flag("-v,--verbose", a->verbose, "More diagnostics on stderr");
  c->footer(
      "The field is a constant vector in the base frame W: keep magnetic objects still and away.\n\n"
      "Examples:\n"
      "  imucal-fit mag run.csv --field-ut 48.9 -o mag.json\n"
      "  imucal-fit mag run.csv --merge cal.json -o cal.json     # add comp to a gyro/accel calibration\n"
      "  imucal-fit mag --free waved.csv --field-ut 48.9 -o mag.json  # no gimbal: turned by hand\n\n"
      "--free reads CSV, blank- or semicolon-separated tables; with a header the columns are found by name\n"
      "(comp_x, mag_x, mx, ...; acc1_x, acc_x, ax, ...), without one by count (3: mag; 4: t, mag; 6: mag,\n"
      "accel; 7: t, mag, accel). Rows with NaN or empty values, repeats and -4096 overflows are dropped.\n\n" +
      cli::exit_codes_help(true, false));
  return {c, [a] { return run_mag(*a); }};
}

}  // namespace imucal_fit
