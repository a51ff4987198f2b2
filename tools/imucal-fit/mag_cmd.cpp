// imucal-fit mag: hard/soft iron and alignment of the magnetometer from a gimbal run.
// Thin: arguments → imucal::MagFitOptions → imucal::fit_magnetometer → print.

#include <fmt/format.h>

#include <cstdio>
#include <imucal/calibration.hpp>
#include <imucal/mag_fit.hpp>
#include <imucal/run_log.hpp>
#include <memory>
#include <string>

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
};

int run_mag(const Args& a) {
  if (const int rc = cli::check_outputs("imucal-fit mag", {a.output}); rc != cli::kOk) return rc;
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
  imucal::Calibration cal;
  if (!a.merge.empty()) {
    auto base = read_calibration_file(a.merge, "imucal-fit mag");
    if (!base) {
      fmt::print(stderr, "imucal-fit mag: {}\n", base.error().what());
      return cli::kRuntimeFailure;
    }
    cal = std::move(*base);
  }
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
  c->add_option("log", a->log, "Run log (gimbal-log/1) with both axes turning")->required()->check(CLI::ExistingFile);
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
      "  imucal-fit mag run.csv --merge cal.json -o cal.json     # add comp to a gyro/accel calibration\n\n" +
      cli::exit_codes_help(true, false));
  return {c, [a] { return run_mag(*a); }};
}

}  // namespace imucal_fit
