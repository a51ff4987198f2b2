// imucal-fit apply: a run's calibrated signals in SI units next to the references.

#include <fmt/format.h>

#include <Eigen/Core>
#include <algorithm>
#include <imucal/output_file.hpp>
#include <imucal/sensor_terms.hpp>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>

#include <cstdio>
#include <imucal/calibration.hpp>
#include <imucal/run_log.hpp>
#include <imucal/validation.hpp>
#include <memory>
#include <string>
#include <vector>

#include "cli.hpp"
#include "calibration_io.hpp"
#include "commands.hpp"
#include "imu_table.hpp"

namespace imucal_fit {

namespace {

struct Args {
  std::string calibration, run, output;
  std::vector<std::string> sensors;
  bool quiet = false;
  std::string encoder_lut_x, encoder_lut_y;
  bool no_encoder_correction = false;
  double rate_hz = 0;
  std::vector<int> columns;
};

// A table of IMU samples (no gimbal): each calibrated sensor's values per row; a
// gyroscope with a g-sensitivity takes f from the accelerometer its
// "g_sensitivity_source" names (a Ferraris calibration's), else the first one.
int apply_to_table(const Args& a, const imucal::Calibration& cal) {
  auto t = read_named_imu_table(a.run, a.rate_hz, a.columns);
  if (!t) {
    fmt::print(stderr, "imucal-fit: {}\n", t.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.quiet)
    for (const auto& n : t->notes) fmt::print(stderr, "imucal-fit apply: {}: note: {}\n", a.run, n);
  struct Out {
    std::string name;
    const imucal::SensorCalibration* s;
    std::optional<Eigen::Matrix3d> G;
    std::string source;
  };
  std::vector<Out> outs;
  for (const auto& [name, s] : cal.sensors) {
    if (s.kind == imucal::SensorKind::mag) continue;
    if (!a.sensors.empty() && std::find(a.sensors.begin(), a.sensors.end(), name) == a.sensors.end()) continue;
    Out o{name, &s, std::nullopt, {}};
    if (s.kind == imucal::SensorKind::gyro) {
      auto terms = imucal::sensor_terms(s, "sensors." + name);
      if (!terms) {
        fmt::print(stderr, "imucal-fit: {}\n", terms.error().what());
        return cli::kRuntimeFailure;
      }
      o.G = terms->g_sensitivity;
      if (o.G) {
        const auto it = s.extra.find("g_sensitivity_source");
        if (it != s.extra.end()) o.source = nlohmann::json::parse(it->second, nullptr, false).get<std::string>();
        for (const auto& [n2, s2] : cal.sensors)
          if (o.source.empty() && s2.kind == imucal::SensorKind::accel) o.source = n2;
        if (!cal.sensors.contains(o.source)) {
          fmt::print(stderr, "imucal-fit: {}: g_sensitivity needs an accelerometer, the calibration has none\n", name);
          return cli::kRuntimeFailure;
        }
        if (!a.sensors.empty() && std::find(a.sensors.begin(), a.sensors.end(), o.source) == a.sensors.end()) {
          fmt::print(stderr, "imucal-fit: --sensors: {}'s g-sensitivity needs {}: add it\n", name, o.source);
          return cli::kUsage;
        }
      }
    }
    outs.push_back(o);
  }
  // Accelerometers first: the gyroscopes' g-sensitivity uses their output.
  std::stable_sort(outs.begin(), outs.end(), [](const Out& x, const Out& y) {
    return x.s->kind == imucal::SensorKind::accel && y.s->kind != imucal::SensorKind::accel;
  });
  std::string text = t->index_name.empty() ? std::string("index") : t->index_name;
  for (const auto& o : outs)
    for (char ax : {'x', 'y', 'z'})
      text += fmt::format(",{}_{}_{}", o.name, ax, o.s->kind == imucal::SensorKind::gyro ? "rad_s" : "m_s2");
  text += "\n";
  std::map<std::string, Eigen::Vector3d> value;
  for (std::size_t k = 0; k < t->series.size(); ++k) {
    text += t->index_text[k];
    for (const auto& o : outs) {
      const bool gyro = o.s->kind == imucal::SensorKind::gyro;
      Eigen::Vector3d v = o.s->map.apply(gyro ? t->series.gyro_counts[k] : t->series.accel_counts[k]);
      if (o.G) v += *o.G * value.at(o.source);
      value[o.name] = v;
      text += fmt::format(",{:.17g},{:.17g},{:.17g}", v[0], v[1], v[2]);
    }
    text += "\n";
  }
  return write_text_output(a.output, text, a.quiet, fmt::format("{} rows of IMU samples", t->series.size()));
}

int run_apply(const Args& a) {
  if (const int rc = cli::check_outputs("imucal-fit", {a.output}); rc != cli::kOk) return rc;
  auto cal = read_si_calibration(a.calibration);
  if (!cal) {
    fmt::print(stderr, "imucal-fit: {}\n", cal.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.columns.empty() || is_named_imu_table(a.run) || !is_run_log(a.run)) return apply_to_table(a, *cal);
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
  cmd->add_option("calibration", a->calibration, "Calibration JSON (imucal-calibration/1, or imucal's)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("run", a->run, "Run log, or a table of IMU samples (acc_x.., gyr_x.. header)")->required()->check(CLI::ExistingFile);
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
  cmd->add_option("--rate-hz", a->rate_hz, "A table of IMU samples without a t column: its sampling rate")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--columns", a->columns, "A table of IMU samples: 0-based columns t,ax,ay,az,gx,gy,gz")
      ->delimiter(',');
  cmd->add_flag("-q,--quiet", a->quiet, "No progress on stderr");
  cmd->footer(
      "Columns: t, x_angle_meas, y_angle_meas, then per sensor <s>_x_<unit> .. (calibrated, frame S) and\n"
      "<s>_ref_x_<unit> .. (reference), unit rad_s or m_s2; calibrated values are empty where the raw\n"
      "sample is missing, repeated or saturated. A table of IMU samples (not a run log) gets its first column\n"
      "and <s>_x_<unit> .. per calibrated sensor (a gyro's g-sensitivity with its accelerometer's output).\n\n"
      "Examples:\n"
      "  imucal-fit apply cal.json run.csv -o calibrated.csv\n"
      "  imucal-fit apply cal.json run.csv -o - --sensors gyr1 | head\n\n" +
      cli::exit_codes_help(false, false));
  return {cmd, [a] { return run_apply(*a); }};
}

}  // namespace imucal_fit
