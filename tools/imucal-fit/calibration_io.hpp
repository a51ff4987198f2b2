#pragma once
// What the static, noise and mag subcommands read and write alike: a run log or a
// table of samples as input, a calibration JSON as output.

#include <string>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/imu_series.hpp>

namespace imucal_fit {

// Reads a calibration JSON and prints what the reader assumed (Calibration::notes) on
// stderr, once, as "WHO: PATH: note: ..." (WHO is "imucal-fit" or "imucal-fit COMMAND").
imucal::Result<imucal::Calibration> read_calibration_file(const std::string& path, const std::string& who);

// True when the file is a run log rather than a table: its first line names the
// format, its name ends in .m, its header (after '#' lines) has a column t, or a
// --map was given.
bool is_run_log(const std::string& path);

// The table layout from --columns (t,x,y,z[,x,y,z]; empty: the reader's default)
// and --time-scale-s. A 4-index list has no gyroscope.
imucal::TableColumns table_columns(const std::vector<int>& columns, double time_scale_s);

// Writes `cal` to `output` unless that is empty or "-" (saying so on stderr unless
// `quiet`), then prints the JSON to stdout for --format json or -o -, else `text`.
// Returns the exit code: cli::kOk, or cli::kRuntimeFailure when the file cannot be
// written (nothing printed to stdout then). Messages start "imucal-fit COMMAND: ".
int output_calibration(const std::string& command, const imucal::Calibration& cal, const std::string& output,
                       const std::string& format, bool quiet, const std::string& text);

// `text` to stdout for output "-", else into the file, saying "imucal-fit: wrote
// OUTPUT (WHAT)" unless `quiet`. cli::kOk, or cli::kRuntimeFailure with the reason printed.
int write_text_output(const std::string& output, const std::string& text, bool quiet, const std::string& what);

}  // namespace imucal_fit
