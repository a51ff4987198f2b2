#pragma once
// The calibration report of `imucal-fit … --report DIR`: gnuplot data files and
// scripts, PNG and SVG figures, and a self-contained index.html (PNGs embedded).
// docs/report.md describes the folder.

#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/encoder_lut.hpp>
#include <imucal/error.hpp>
#include <imucal/run_log.hpp>

namespace imucal_fit {

// Mean absolute error per axis of each sensor on one run (a bar group of figs 4.6/4.7).
struct RunErrors {
  std::string label;  // "fit run.csv", "validation run2.csv"
  std::map<std::string, std::pair<std::string, Eigen::Vector3d>> sensors;  // name → unit, mean |e|
};

struct ReportInput {
  std::string title;                       // "Calibration fit", "Validation"
  std::vector<std::string> input_files;    // listed with SHA-256
  const imucal::Calibration* calibration = nullptr;
  std::string parameter_text;              // the parameter table with ±1σ (monospace)
  std::vector<std::string> warnings;
  // The run whose signals are plotted, and its calibrated signals (imucal::apply_calibration).
  std::string signals_label;
  const imucal::RunLog* log = nullptr;
  const imucal::RunLog* applied = nullptr;
  std::vector<RunErrors> errors;           // bar charts, one group per run
  std::map<std::string, std::shared_ptr<const imucal::EncoderLut>> luts;  // "x"/"y"
};

struct ReportSummary {
  std::filesystem::path index;
  int figures = 0;
  std::uintmax_t html_bytes = 0;
  std::uintmax_t folder_bytes = 0;
  double render_s = 0;  // gnuplot's wall time
};

// Errc::unavailable when gnuplot is not installed (nothing rendered, the data and
// scripts are still written), Errc::io_error for the folder, Errc::invalid_data when
// gnuplot fails (its log is in DIR/gnuplot.log).
imucal::Result<ReportSummary> write_report(const std::filesystem::path& dir, const ReportInput& in);

// The command line as typed (shell-quoted), recorded by main() for the report.
void set_command_line(int argc, char** argv);
const std::string& command_line();

// Exposed for tests of the tool layer.
std::string sha256_hex_of_file(const std::filesystem::path& path);  // "" when unreadable
std::string base64(std::string_view bytes);

}  // namespace imucal_fit

namespace imucal {
struct FitResult;
struct FitOptions;
struct ValidationSummary;
}  // namespace imucal

namespace imucal_fit {

// The glue of `fit --report` and `validate --report`: returns the exit code and prints
// one line (or the error) on stderr.
int report_for_fit(const std::string& dir, const std::vector<std::string>& log_paths,
                   const std::vector<imucal::RunLog>& logs, const imucal::FitResult& result,
                   const imucal::FitOptions& options, const std::vector<std::string>& other_inputs, bool quiet);

struct ValidatedRun {
  std::string label, path;
  imucal::RunLog log;
  const imucal::ValidationSummary* summary = nullptr;
};
int report_for_validate(const std::string& dir, const std::string& calibration_path, const imucal::Calibration& cal,
                        const std::vector<ValidatedRun>& runs, double trim_start_s, double trim_end_s, bool quiet);

}  // namespace imucal_fit
