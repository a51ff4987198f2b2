// imucal-fit apply: a run's calibrated signals in SI units next to the references.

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

namespace imucal_fit {

namespace {

struct Args {
  std::string calibration, run, output;
  std::vector<std::string> sensors;
  bool quiet = false;
  std::string encoder_lut_x, encoder_lut_y;
  bool no_encoder_correction = false;
};

int run_apply(const Args& a) {
  if (const int rc = cli::check_outputs("imucal-fit", {a.output}); rc != cli::kOk) return rc;
  auto cal = read_si_calibration(a.calibration);
  if (!cal) {
    fmt::print(stderr, "imucal-fit: {}\n", cal.error().what());
    return cli::kRuntimeFailure;
  }
  auto log = read_gimbal_run(a.run);
  if (!log) {
    fmt::print(stderr, "imucal-fit: {}\n", log.error().what());
    return cli::kRuntimeFailure;
  }
  imucal::ValidationOptions o;
  o.sensors = a.sensors;
  o.use_encoder_correction = !a.no_encoder_correction;
  if (const int rc = load_encoder_luts(a.encoder_lut_x, a.encoder_lut_y, o.reference); rc != cli::kOk) return rc;
  if (!a.quiet) o.log = [](std::string_view w) { fmt::print(stderr, "imucal-fit: warning: {}\n", w); };
  auto out = imucal::apply_calibration(*cal, *log, o);
  if (!out) {
    fmt::print(stderr, "imucal-fit: {}: {}\n", a.run, out.error().what());
    return cli::kRuntimeFailure;
  }
  if (a.output == "-") {
    std::fputs(imucal::format_run_log(*out).c_str(), stdout);
  } else if (auto w = imucal::write_run_log(a.output, *out); !w) {
    fmt::print(stderr, "imucal-fit: {}\n", w.error().what());
    return cli::kRuntimeFailure;
  } else if (!a.quiet) {
    fmt::print(stderr, "imucal-fit: wrote {} ({} rows)\n", a.output, out->rows());
  }
  return cli::kOk;
}

}  // namespace

Command add_apply_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* cmd = parent.add_subcommand("apply", "Write a run's calibrated signals (SI) next to the references");
  cmd->add_option("calibration", a->calibration, "Calibration JSON (imucal-calibration/1)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("run", a->run, "Run log")->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", a->output, "Output CSV ('-' for stdout)")->required();
  cmd->add_option("--sensors", a->sensors, "Sensors to apply (default: every calibrated gyro and accelerometer)")
      ->delimiter(',')
      ->check(CLI::IsMember({"acc1", "acc2", "gyr1", "gyr2"}));
  cmd->add_option("--encoder-lut-x", a->encoder_lut_x,
                  "Encoder table of servo X applied to x_angle_meas first, as in the fit (CSV or .h)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--encoder-lut-y", a->encoder_lut_y, "The same for servo Y")->check(CLI::ExistingFile);
  cmd->add_flag("--no-encoder-correction", a->no_encoder_correction,
                "Ignore the calibration's encoder self-calibration (encoder_harmonics)");
  cmd->add_flag("-q,--quiet", a->quiet, "No progress on stderr");
  cmd->footer(
      "Columns: t, x_angle_meas, y_angle_meas, then per sensor <s>_x_<unit> .. (calibrated, frame S) and\n"
      "<s>_ref_x_<unit> .. (reference), unit rad_s or m_s2; calibrated values are empty where the raw\n"
      "sample is missing, repeated or saturated.\n\n"
      "Examples:\n"
      "  imucal-fit apply cal.json run.csv -o calibrated.csv\n"
      "  imucal-fit apply cal.json run.csv -o - --sensors gyr1 | head\n\n" +
      cli::exit_codes_help(false, false));
  return {cmd, [a] { return run_apply(*a); }};
}

}  // namespace imucal_fit
