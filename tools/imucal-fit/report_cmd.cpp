// `--report DIR` of fit and validate: the run's calibrated signals, then write_report().

#include <fmt/format.h>

#include <cstdio>
#include <imucal/fit.hpp>
#include <imucal/validation.hpp>

#include "cli.hpp"
#include "report.hpp"

namespace imucal_fit {

namespace {

int finish(const imucal::Result<ReportSummary>& r, bool quiet) {
  if (!r) {
    fmt::print(stderr, "imucal-fit: report: {}\n", r.error().what());
    return cli::kRuntimeFailure;
  }
  if (!quiet)
    fmt::print(stderr, "imucal-fit: report {} ({} figures, index.html {:.0f} kB, folder {:.0f} kB, gnuplot {:.1f} s)\n",
               r->index.string(), r->figures, r->html_bytes / 1e3, r->folder_bytes / 1e3, r->render_s);
  return cli::kOk;
}

}  // namespace

int report_for_fit(const std::string& dir, const std::vector<std::string>& log_paths,
                   const std::vector<imucal::RunLog>& logs, const imucal::FitResult& result,
                   const imucal::FitOptions& options, const std::vector<std::string>& other_inputs, bool quiet) {
  imucal::ValidationOptions v;
  v.reference = options.reference;
  v.trim_start_s = options.trim_start_s;
  v.trim_end_s = options.trim_end_s;
  v.settle_s = options.settle_s;
  auto applied = imucal::apply_calibration(result.calibration, logs.front(), v);
  if (!applied) {
    fmt::print(stderr, "imucal-fit: report: {}\n", applied.error().what());
    return cli::kRuntimeFailure;
  }
  ReportInput in;
  in.title = "Calibration fit";
  in.input_files = log_paths;
  in.input_files.insert(in.input_files.end(), other_inputs.begin(), other_inputs.end());
  in.calibration = &result.calibration;
  in.parameter_text = result.summary.full();
  in.warnings = result.summary.warnings;
  in.signals_label = fmt::format("{}", log_paths.front());
  in.log = &logs.front();
  in.applied = &*applied;
  RunErrors fit_errors{"fit residual", {}};
  for (const auto& [name, s] : result.calibration.sensors)
    fit_errors.sensors[name] = {s.unit, s.residual.mean_abs};
  in.errors.push_back(std::move(fit_errors));
  if (options.reference.encoder_lut_x) in.luts["x"] = options.reference.encoder_lut_x;
  if (options.reference.encoder_lut_y) in.luts["y"] = options.reference.encoder_lut_y;
  return finish(write_report(dir, in), quiet);
}

int report_for_validate(const std::string& dir, const std::string& calibration_path, const imucal::Calibration& cal,
                        const std::vector<ValidatedRun>& runs, double trim_start_s, double trim_end_s, bool quiet) {
  imucal::ValidationOptions v;
  v.trim_start_s = trim_start_s;
  v.trim_end_s = trim_end_s;
  auto applied = imucal::apply_calibration(cal, runs.front().log, v);
  if (!applied) {
    fmt::print(stderr, "imucal-fit: report: {}\n", applied.error().what());
    return cli::kRuntimeFailure;
  }
  ReportInput in;
  in.title = "Calibration validation";
  in.input_files.push_back(calibration_path);
  for (const auto& r : runs) in.input_files.push_back(r.path);
  in.calibration = &cal;
  std::string text;
  for (const auto& r : runs) text += r.label + ": calibrated minus reference\n" + r.summary->table() + "\n";
  in.parameter_text = imucal::calibration_table(cal) + "\n" + text;
  in.signals_label = runs.front().path;
  in.log = &runs.front().log;
  in.applied = &*applied;
  for (const auto& r : runs) {
    RunErrors e{r.label, {}};
    for (const auto& [name, s] : r.summary->sensors) e.sensors[name] = {s.unit, s.errors.mean_abs};
    in.errors.push_back(std::move(e));
  }
  return finish(write_report(dir, in), quiet);
}

}  // namespace imucal_fit
