// imucal-fit export: a calibration in the format of another program (docs/exports.md).
// Thin: read the JSON → imucal::export_calibration → write; what the target cannot hold
// goes to stderr (and refuses the export under --strict).

#include <fmt/format.h>

#include <cstdio>
#include <imucal/calibration.hpp>
#include <imucal/export_formats.hpp>
#include <imucal/ferraris.hpp>
#include <imucal/output_file.hpp>
#include <memory>
#include <string>
#include <vector>

#include "calibration_io.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace imucal_fit {

namespace {

// --strict and the target cannot hold the whole calibration: nothing written.
constexpr int kNotRepresentable = 5;

struct Args {
  std::string calibration, target, output = "-";
  std::vector<std::string> input_scales;
  imucal::ExportOptions options;
  bool strict = false, quiet = false;
};

// imucal's calibration-info JSON (FerrarisCalibrationInfo.to_json's keys), from the
// imucal form a Ferraris calibration carries; imucal's load_calibration_info reads it.
int export_imucal(const Args& a, const imucal::Calibration& cal) {
  auto info = imucal::imucal_form(cal);
  if (!info) {
    fmt::print(stderr, "imucal-fit: export to imucal: {}\n", info.error().what());
    return cli::kRuntimeFailure;
  }
  return write_text_output(a.output, imucal::format_imucal_json(*info), a.quiet, "imucal");
}

int run_export(Args a) {
  if (const int rc = cli::check_outputs("imucal-fit", {a.output}); rc != cli::kOk) return rc;
  auto cal = read_calibration_file(a.calibration, "imucal-fit");
  if (!cal) {
    fmt::print(stderr, "imucal-fit: {}\n", cal.error().what());
    return cli::kRuntimeFailure;
  }
  for (const auto& s : a.input_scales) {
    const auto eq = s.find('=');
    double k = 0;
    try {
      k = eq == std::string::npos ? 0 : std::stod(s.substr(eq + 1));
    } catch (const std::exception&) {
    }
    if (eq == std::string::npos || !(k > 0)) {
      fmt::print(stderr, "imucal-fit: --input-scale wants SENSOR=SI_PER_COUNT (> 0), got '{}'\n", s);
      return cli::kUsage;
    }
    a.options.input_scale[s.substr(0, eq)] = k;
  }
  if (const auto why = a.options.validate(); !why.empty()) {
    fmt::print(stderr, "imucal-fit: {}\n", why);
    return cli::kUsage;
  }
  if (a.target == "imucal") return export_imucal(a, *cal);
  const auto target = *imucal::parse_export_target(a.target);
  auto r = imucal::export_calibration(*cal, target, a.options);
  if (!r) {
    fmt::print(stderr, "imucal-fit: export to {}: {}\n", a.target, r.error().what());
    return cli::kRuntimeFailure;
  }
  for (const auto& what : r->not_representable)
    if (!a.quiet || a.strict) fmt::print(stderr, "imucal-fit: {} cannot hold: {}\n", a.target, what);
  if (a.strict && !r->not_representable.empty()) {
    fmt::print(stderr, "imucal-fit: --strict: {} cannot hold the whole calibration; nothing written\n", a.target);
    return kNotRepresentable;
  }
  return write_text_output(a.output, r->text, a.quiet, a.target);
}

}  // namespace

Command add_export_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* cmd = parent.add_subcommand("export", "Write a calibration in the format of Kalibr, OpenVINS, PX4, ArduPilot or CSV");
  cmd->add_option("calibration", a->calibration, "Calibration JSON (imucal-calibration/1)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--to", a->target,
                  "kalibr (imu.yaml, scale-misalignment), openvins (kalibr_imu_chain.yaml), px4 (QGC .params), "
                  "ardupilot (.param), csv (the whole model), imucal (a Ferraris calibration as imucal's JSON)")
      ->required()
      ->check(CLI::IsMember({"kalibr", "openvins", "px4", "ardupilot", "csv", "imucal"}));
  cmd->add_option("-o,--output", a->output, "Output file ('-': stdout)")->capture_default_str();
  cmd->add_option("--accel", a->options.accel, "Accelerometer to export (default acc1, else the first)");
  cmd->add_option("--gyro", a->options.gyro, "Gyroscope to export (default gyr2 — the MPU-6050 with acc1 — else the first)");
  cmd->add_option("--mag", a->options.mag, "Magnetometer to export, autopilots (default comp)");
  cmd->add_option("--input-scale", a->input_scales,
                  "SENSOR=K: the SI-per-count scale the target's driver applies to SENSOR's counts (uT per "
                  "count for a magnetometer); default: the datasheet scale of the lab IMU's part (repeatable)");
  cmd->add_option("--instance", a->options.instance, "Autopilot sensor instance: PX4 CAL_ACC<n>, ArduPilot INS_ACC<n+1>")
      ->check(CLI::Range(0, 2))
      ->capture_default_str();
  cmd->add_option("--rostopic", a->options.rostopic, "Kalibr/OpenVINS IMU topic")->capture_default_str();
  cmd->add_option("--rate-hz", a->options.update_rate_hz,
                  "Kalibr/OpenVINS update_rate (default: the noise block's rate, else 250)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--strict", a->strict, "Refuse (exit 5, nothing written) when the target cannot hold the whole calibration");
  cmd->add_flag("-q,--quiet", a->quiet, "No messages on stderr (what the target cannot hold is still printed with --strict)");
  cmd->footer(
      "What the target cannot represent (offsets for Kalibr/OpenVINS, non-orthogonality and gyro scale for the\n"
      "autopilots, lever arms, mounting rotations, time offsets) is named on stderr, one line each; the file\n"
      "is still written unless --strict. Equations: docs/exports.md.\n\n"
      "Examples:\n"
      "  imucal-fit export cal.json --to px4 -o imu.params\n"
      "  imucal-fit export cal.json --to openvins --rostopic /mavros/imu/data_raw -o kalibr_imu_chain.yaml\n"
      "  imucal-fit export cal.json --to csv --strict > cal.csv\n\n" +
      cli::exit_codes_help(false, false) + "  5  --strict and the target cannot hold the whole calibration\n");
  return {cmd, [a] { return run_export(*a); }};
}

}  // namespace imucal_fit
