// imucal-encoder: the encoder's error-compensation table from a constant-rate run.
// Thin: read the run log → EncoderLutOptions (+ the gyro as rate reference) →
// estimate_lut_* → write files, print the side-by-side summary
// (docs/encoder-compensation.md).
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <imucal/encoder_lut.hpp>
#include <imucal/run_log.hpp>
#include <imucal/time_base.hpp>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "cli.hpp"

namespace {

int runtime_error(const imucal::Error& e) {
  std::fprintf(stderr, "imucal-encoder: %s\n", e.what().c_str());
  return cli::kRuntimeFailure;
}

int usage_error(const std::string& what) {
  std::fprintf(stderr, "imucal-encoder: %s\nRun with --help for more information.\n", what.c_str());
  return cli::kUsage;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "imucal-encoder: the servo encoder's periodic error from a constant-rate run, and the\n"
      "correction table (CSV for imucal-fit, C header for the servo firmware).\n"
      "The summary (stdout) puts the uncorrected run and each estimator side by side."};
  app.set_version_flag("--version", std::string("imucal-encoder ") + GIMBALCAL_VERSION);
  std::string run_path, axis, estimator_name = "both", lut_out, header_out, stats_out, check_lut, symbol,
      gyro = "auto";
  int harmonics = imucal::EncoderLutOptions{}.harmonics;
  double from_s = -std::numeric_limits<double>::infinity(), to_s = std::numeric_limits<double>::infinity();
  bool full = false;
  app.add_option("RUN", run_path, "run log (CSV, log-format.md) of one axis turning at a constant rate")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--axis", axis, "which servo: x (outer) or y (inner)")->required()->check(CLI::IsMember({"x", "y"}));
  app.add_option("--estimator", estimator_name,
                 "seed (the 2013 procedure), fourier (all samples, robust) or both; with both the\n"
                 "fourier table is written and the seed one only compared")
      ->check(CLI::IsMember({"seed", "fourier", "both"}))
      ->capture_default_str();
  app.add_option("--harmonics", harmonics, "Fourier harmonics K")->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--lut-out", lut_out, "write the table as CSV (4096 rows: count, counts, deg)");
  app.add_option("--header-out", header_out, "write the table as a C header with an int16_t array");
  app.add_option("--symbol", symbol, "C array name in the header (default encoder_lut_<axis>)");
  app.add_option("--stats-out", stats_out, "write the seed estimator's per-revolution statistics (CSV)");
  app.add_option("--check-lut", check_lut, "also evaluate this table (CSV) on the run, e.g. on a second run");
  app.add_option("--gyro", gyro,
                 "rate reference for the true motion: the IMU gyro (gyr1, gyr2) about the turning axis, so\n"
                 "that a speed ripple at a harmonic of the rotation is not taken for encoder error; auto:\n"
                 "the first gyro in the log; none: assume a constant rate")
      ->check(CLI::IsMember({"auto", "gyr1", "gyr2", "none"}))
      ->capture_default_str();
  app.add_option("--from-s", from_s, "use only rows with t ≥ this (cut the spin-up), s");
  app.add_option("--to-s", to_s, "use only rows with t ≤ this (cut the stop), s");
  app.add_flag("--full", full, "print remaining harmonics, the Fourier fit and the revolution table");
  app.footer(
      "Examples:\n"
      "  imucal-encoder run-x.csv --axis x --lut-out lut-x.csv --header-out lut_x.h\n"
      "  imucal-encoder run-x.csv --axis x --estimator seed --stats-out revs.csv --lut-out seed-x.csv --full\n"
      "  imucal-encoder run-x-2.csv --axis x --from-s 5 --estimator fourier --check-lut lut-x.csv\n"
      "  imucal-encoder run-x.csv --axis x --gyro gyr2 --lut-out lut-x.csv\n\n" +
      cli::exit_codes_help(false, false));
  if (const int rc = cli::parse(app, argc, argv); rc >= 0) return rc;

  const auto estimator = imucal::parse_lut_estimator(estimator_name);
  const bool want_seed = estimator_name != "fourier";
  const bool want_fourier = estimator_name != "seed";
  if (!stats_out.empty() && !want_seed) return usage_error("--stats-out needs --estimator seed or both");
  if (lut_out.empty() && header_out.empty() && check_lut.empty())
    return usage_error("nothing to do: give --lut-out, --header-out or --check-lut");
  if (symbol.empty()) symbol = "encoder_lut_" + axis;
  imucal::LutHeaderOptions header_options;
  header_options.symbol = symbol;
  if (const std::string why = header_options.validate(); !why.empty()) return usage_error("--symbol: " + why);
  imucal::EncoderLutOptions options;
  options.harmonics = harmonics;
  if (const std::string why = options.validate(); !why.empty()) return usage_error(why);

  imucal::ReadLogOptions read_options;
  read_options.unwrap_angles = false;  // the estimators unwrap, and must see the raw readings
  read_options.required_columns = {"t", axis + "_angle_meas"};
  read_options.require_increasing_time = true;
  auto log = imucal::read_run_log(run_path, read_options);
  if (!log) return runtime_error(log.error());
  const std::string angle_column = axis + "_angle_meas";
  const auto* t = log->find("t");
  const auto* angle = log->find(angle_column);
  if (!t || !angle)
    return runtime_error({imucal::Errc::invalid_data,
                          fmt::format("the log has no '{}' column", t ? angle_column : std::string("t")),
                          run_path});

  // The rows' sample instants (receive stamps that jitter or repeat are put on their grid).
  auto time_base = imucal::time_base(*log);
  if (!time_base) {
    imucal::Error e = time_base.error();
    e.file = run_path;
    return runtime_error(e);
  }
  t = &time_base->instant_s;

  if (!(from_s < to_s)) return usage_error("--from-s must be below --to-s");
  std::vector<std::size_t> rows;
  std::vector<double> t_cut, angle_cut;
  for (std::size_t i = 0; i < t->size(); ++i)
    if ((*t)[i] >= from_s && (*t)[i] <= to_s) {
      rows.push_back(i);
      t_cut.push_back((*t)[i]);
      angle_cut.push_back((*angle)[i]);
    }
  t = &t_cut;
  angle = &angle_cut;

  // The rate reference: a gyro about the turning axis, when the log has one and the
  // other axis holds still.
  std::optional<imucal::RateReference> reference;
  std::string no_reference_why = gyro == "none" ? "--gyro none" : "the log has no gyro";
  if (gyro != "none") {
    std::string sensor = gyro;
    if (gyro == "auto")
      for (const char* g : {"gyr1", "gyr2"})
        if (log->has_sensor(g)) {
          sensor = g;
          break;
        }
    if (sensor != "auto" && !log->has_sensor(sensor))
      return runtime_error({imucal::Errc::invalid_data, fmt::format("--gyro {}: the log has no {} columns", sensor, sensor),
                            run_path});
    if (sensor != "auto") {
      const std::string other_column = axis == "x" ? "y_angle_meas" : "x_angle_meas";
      auto cut = [&](std::string_view column) {
        std::vector<double> v;
        const auto* c = log->find(column);
        for (std::size_t i : rows) v.push_back(c ? (*c)[i] : std::numeric_limits<double>::quiet_NaN());
        return v;
      };
      auto ref = imucal::gyro_rate_reference(cut(sensor + "_x"), cut(sensor + "_y"), cut(sensor + "_z"),
                                             cut(other_column), *imucal::datasheet_gyro_scale_rad_s(sensor),
                                             sensor + " (gyro about the turning axis, datasheet scale)");
      if (ref) {
        reference = std::move(*ref);
      } else {
        if (gyro != "auto") return runtime_error(ref.error());
        no_reference_why = ref.error().message;
      }
    }
  }
  if (!reference)
    std::fprintf(stderr,
                 "imucal-encoder: warning: no rate reference (%s): the rate is assumed constant, so a speed ripple at "
                 "a harmonic of the rotation (once per revolution: cogging, an eccentric load) cannot be told from "
                 "the encoder error and goes into the table\n",
                 no_reference_why.c_str());
  const imucal::RateReference* ref = reference ? &*reference : nullptr;

  std::optional<imucal::EncoderLut> checked;
  if (!check_lut.empty()) {
    auto lut = imucal::read_lut_csv(check_lut);
    if (!lut) return runtime_error(lut.error());
    checked = std::move(*lut);
  }

  std::vector<imucal::EncoderLutEstimate> estimates;
  auto add = [&](auto estimate) -> std::optional<imucal::Error> {
    auto est = estimate(*t, *angle, options, ref);
    if (!est) return est.error();
    estimates.push_back(std::move(*est));
    return std::nullopt;
  };
  if (want_seed)
    if (auto e = add(&imucal::estimate_lut_seed)) return runtime_error(*e);
  if (want_fourier)
    if (auto e = add(&imucal::estimate_lut_fourier)) return runtime_error(*e);

  auto summary = imucal::summarize_encoder_luts(*t, *angle, estimates, options, ref);
  if (!summary) return runtime_error(summary.error());
  if (checked) {
    auto ev = imucal::evaluate_lut(*t, *angle, &*checked, std::filesystem::path(check_lut).filename().string(),
                                   options, ref);
    if (!ev) return runtime_error(ev.error());
    summary->columns.push_back(std::move(*ev));
  }

  // The table written: the chosen estimator's, the Fourier one when both ran.
  imucal::EncoderLut* chosen = nullptr;
  for (auto& e : estimates)
    if (!estimator || e.estimator == *estimator || e.estimator == imucal::LutEstimator::fourier) chosen = &e.lut;
  if (chosen) {
    auto provenance = chosen->provenance();
    provenance.source_run = std::filesystem::path(run_path).filename().string();
    provenance.axis = axis;
    chosen->set_provenance(std::move(provenance));
    if (!lut_out.empty())
      if (auto r = imucal::write_lut_csv(lut_out, *chosen); !r) return runtime_error(r.error());
    if (!header_out.empty())
      if (auto r = imucal::write_lut_c_header(header_out, *chosen, header_options); !r) return runtime_error(r.error());
  }
  if (!stats_out.empty())
    if (auto r = imucal::write_revolution_stats_csv(stats_out, summary->revolutions_seed); !r)
      return runtime_error(r.error());

  const std::string text = full ? summary->full() : summary->brief();
  std::fwrite(text.data(), 1, text.size(), stdout);
  for (const auto& e : estimates)
    if (!e.converged)
      std::fprintf(stderr, "imucal-encoder: warning: the %s fit stopped after %d iterations without converging\n",
                   std::string(imucal::to_string(e.estimator)).c_str(), e.iterations);
  return cli::kOk;
}
