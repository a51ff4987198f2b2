#pragma once
// The calibration report of `imucal-fit … --report DIR`: gnuplot data files and
// scripts, PNG and SVG figures, and a self-contained index.html (PNGs embedded).
// docs/report.md describes the folder.

#include <Eigen/Core>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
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

// One line of the verdict panel at the top of the report.
struct SensorVerdict {
  std::string sensor, unit;
  Eigen::Vector3d rms = Eigen::Vector3d::Zero();  // residual RMS per axis, in unit
  double noise_sigma = 0;                         // the sensor's white noise per sample, in unit (0: unknown)
  std::string noise_source;                       // where noise_sigma comes from
  // Largest 1σ of each parameter group over the axes (NaN: not fitted / not known).
  double scale_ppm = std::numeric_limits<double>::quiet_NaN();
  double angle_deg = std::numeric_limits<double>::quiet_NaN();  // non-orthogonality, mounting
  double offset = std::numeric_limits<double>::quiet_NaN();     // in unit
  double lever_mm = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::string> warnings;  // this sensor's warnings and unidentified parameters
};

// A self-calibrated encoder's fitted error e(φ) = Σ_k c_k cos kφ + s_k sin kφ (deg), 1σ.
struct EncoderCurve {
  char axis = 'x';
  std::vector<int> order;
  std::vector<double> cos_deg, sin_deg, cos_sd_deg, sin_sd_deg;
};

// The magnetometer's figure: its calibrated field against C_SW·m_W.
struct MagFigureInput {
  std::string sensor = "comp";
  Eigen::Vector3d field_base = Eigen::Vector3d::Zero();  // m_W, in the sensor's unit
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
  std::vector<SensorVerdict> verdicts;                                    // the panel at the top (empty: none)
  std::string verdict_basis = "residual RMS of the fit";
  std::vector<std::string> general_warnings;  // warnings of no one sensor (verdict panel)
  std::string truth_label, truth_text;        // --truth: its path and the comparison table
  std::vector<EncoderCurve> encoder_curves;   // encoder self-calibration's e(φ)
  std::optional<MagFigureInput> magnetometer;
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
// `truth` (with its path in other_inputs) adds the comparison table.
int report_for_fit(const std::string& dir, const std::vector<std::string>& log_paths,
                   const std::vector<imucal::RunLog>& logs, const imucal::FitResult& result,
                   const imucal::FitOptions& options, const std::vector<std::string>& other_inputs, bool quiet,
                   const imucal::Calibration* truth = nullptr, const std::string& truth_path = {});

struct ValidatedRun {
  std::string label, path;
  imucal::RunLog log;
  const imucal::ValidationSummary* summary = nullptr;
};
int report_for_validate(const std::string& dir, const std::string& calibration_path, const imucal::Calibration& cal,
                        const std::vector<ValidatedRun>& runs, double trim_start_s, double trim_end_s, bool quiet);

}  // namespace imucal_fit
