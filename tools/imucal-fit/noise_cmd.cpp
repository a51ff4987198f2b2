// imucal-fit noise: Allan deviation and noise terms per axis from a static recording.
// Thin: input → per-sensor samples → imucal::characterise_noise → print / JSON `noise` block.

#include <fmt/format.h>

#include <cstdio>
#include <fstream>
#include <imucal/allan.hpp>
#include <imucal/calibration.hpp>
#include <imucal/imu_series.hpp>
#include <imucal/run_log.hpp>
#include <imucal/sensors.hpp>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calibration_io.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace imucal_fit {

namespace {

struct Args {
  std::string input, output, calibration, format = "text";
  std::vector<std::string> sensors;
  std::vector<int> columns;
  double time_scale_s = 1.0;
  int points_per_decade = 10;
  bool no_curves = false, quiet = false;
};

struct Series {
  std::vector<Eigen::Vector3d> samples;
  double rate_hz = 0;
};

imucal::Result<std::map<std::string, Series>> load(const Args& a) {
  std::map<std::string, Series> out;
  if (is_run_log(a.input)) {
    auto log = read_log("imucal-fit noise", a.input, a.quiet);
    if (!log) return std::unexpected(log.error());
    const auto names = a.sensors.empty() ? log->sensors() : a.sensors;
    for (const auto& name : names) {
      auto s = imucal::imu_series_from_log(*log, name, "");
      if (!s) return std::unexpected(s.error());
      out[name] = {std::move(s->accel_counts), s->rate_hz()};
    }
    return out;
  }
  imucal::TableColumns c = table_columns(a.columns, a.time_scale_s);
  if (a.columns.empty()) {
    std::ifstream f(a.input);  // a 4-column table is one sensor
    std::string line;
    while (std::getline(f, line) && (line.empty() || line[0] == '#')) {
    }
    std::size_t fields = 0;
    bool in = false;
    for (char ch : line) {
      const bool sep = ch == ' ' || ch == '\t' || ch == ',' || ch == ';' || ch == '\r';
      if (!sep && !in) ++fields;
      in = !sep;
    }
    if (fields < 7) c.gyro = {-1, -1, -1};
  }
  auto s = imucal::read_imu_table(a.input, c);
  if (!s) return std::unexpected(s.error());
  const double rate = s->rate_hz();
  const std::string acc = a.sensors.size() > 0 ? a.sensors[0] : "acc1";
  const std::string gyr = a.sensors.size() > 1 ? a.sensors[1] : "gyr1";
  out[acc] = {std::move(s->accel_counts), rate};
  if (!s->gyro_counts.empty()) out[gyr] = {std::move(s->gyro_counts), rate};
  return out;
}

int run_noise(const Args& a) {
  if (const int rc = cli::check_outputs("imucal-fit noise", {a.output}); rc != cli::kOk) return rc;
  imucal::AllanOptions opt;
  opt.points_per_decade = a.points_per_decade;
  if (const auto err = opt.validate(); !err.empty()) {
    fmt::print(stderr, "imucal-fit noise: {}\n", err);
    return cli::kUsage;
  }
  if (!a.columns.empty() && a.columns.size() != 4 && a.columns.size() != 7) {
    fmt::print(stderr, "imucal-fit noise: --columns takes 4 or 7 indices\n");
    return cli::kUsage;
  }
  imucal::Calibration cal;
  if (!a.calibration.empty()) {
    auto c = read_calibration_file(a.calibration, "imucal-fit noise");
    if (!c) {
      fmt::print(stderr, "imucal-fit noise: {}\n", c.error().what());
      return cli::kRuntimeFailure;
    }
    cal = std::move(*c);
  }
  auto data = load(a);
  if (!data) {
    fmt::print(stderr, "imucal-fit noise: {}\n", data.error().what());
    return cli::kRuntimeFailure;
  }
  nlohmann::ordered_json block = nlohmann::ordered_json::object();
  if (auto it = cal.extra.find("noise"); it != cal.extra.end()) block = nlohmann::ordered_json::parse(it->second);
  std::string text;
  for (auto& [name, s] : *data) {
    std::string unit = "counts";
    if (auto it = cal.sensors.find(name); it != cal.sensors.end()) {
      for (auto& v : s.samples) v = it->second.map.apply(v);  // into S, SI
      unit = it->second.unit;
    }
    if (s.samples.size() < 100 || !(s.rate_hz > 0)) {
      fmt::print(stderr, "imucal-fit noise: {}: too few samples ({})\n", name, s.samples.size());
      return cli::kRuntimeFailure;
    }
    auto n = imucal::characterise_noise(s.samples, s.rate_hz, opt);
    n.sensor = name;
    n.unit = unit;
    if (!a.quiet) fmt::print(stderr, "imucal-fit noise: {}\n", n.brief());
    block[name] = nlohmann::ordered_json::parse(n.json(!a.no_curves));
    text += n.full() + "\n";
  }
  cal.extra["noise"] = block.dump();
  return output_calibration("noise", cal, a.output, a.format, a.quiet, text);
}

}  // namespace

Command add_noise_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* c =
      parent.add_subcommand("noise", "Allan deviation and noise terms (N, B, K, Q) per axis of a static recording");
  c->add_option("input", a->input, "A static run log (gimbal-log/1) or a table: t x y z [x y z]")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("-o,--output", a->output, "Write the calibration JSON with its `noise` block here ('-' for stdout)");
  c->add_option("--calibration", a->calibration,
                "Convert raw counts through this calibration first (SI units, frame S); its content is kept in the "
                "output")
      ->check(CLI::ExistingFile);
  c->add_option("--sensors", a->sensors, "Run log: sensors to analyse (default all); table: names of the two triads")
      ->delimiter(',');
  c->add_option("--columns", a->columns, "0-based table columns: t,x,y,z[,x,y,z]")->delimiter(',');
  c->add_option("--time-scale-s", a->time_scale_s, "Seconds per unit of the time column")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  c->add_option("--points-per-decade", a->points_per_decade, "Log-spaced tau values per decade")->capture_default_str();
  c->add_flag("--no-curves", a->no_curves, "Leave the ADEV curves out of the JSON");
  c->add_option("--format", a->format, "What stdout gets: the report with the ADEV table (text) or the JSON")
      ->capture_default_str()
      ->check(CLI::IsMember({"text", "json"}));
  c->add_flag("-q,--quiet", a->quiet, "No progress on stderr");
  c->footer(
      "Record the sensor at rest, untouched, at constant temperature; hours for the bias terms.\n\n"
      "Examples:\n"
      "  imucal-fit noise static.csv --calibration cal.json -o cal-with-noise.json\n"
      "  imucal-fit noise gyro.txt --sensors acc1,gyr1 --format json\n\n" +
      cli::exit_codes_help(false, false));
  return {c, [a] { return run_noise(*a); }};
}

}  // namespace imucal_fit
