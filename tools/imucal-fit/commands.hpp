#pragma once
// imucal-fit's subcommands. Each lives in its own <name>_cmd.cpp and registers
// itself with add_<name>_command(); main.cpp lists them and dispatches.

#include <CLI/CLI.hpp>
#include <functional>
#include <imucal/calibration.hpp>
#include <imucal/reference.hpp>
#include <imucal/run_log.hpp>
#include <string>

namespace imucal_fit {

struct Command {
  CLI::App* app = nullptr;    // the parsed subcommand
  std::function<int()> run;   // returns the process exit code
};

Command add_fit_command(CLI::App& parent);
Command add_validate_command(CLI::App& parent);
Command add_apply_command(CLI::App& parent);
Command add_static_command(CLI::App& parent);
Command add_mag_command(CLI::App& parent);
Command add_noise_command(CLI::App& parent);
Command add_export_command(CLI::App& parent);
Command add_convert_command(CLI::App& parent);
Command add_ferraris_command(CLI::App& parent);

// --map NEW=OLD[*K|/K],… for another logger's columns, on every subcommand that
// reads run logs (log_input.cpp); log_options() carries it to the reader.
void add_map_option(CLI::App& app);
imucal::ReadLogOptions log_options();
bool map_given();
// The reader's notes (e.g. the field separator) and warnings on stderr, as
// "WHO: note: …" / "WHO: warning: …", unless `quiet`.
void print_read_report(const std::string& who, const imucal::ReadLogReport& report, bool quiet);
// read_run_log with log_options(), printing the report.
imucal::Result<imucal::RunLog> read_log(const std::string& who, const std::string& path, bool quiet);

// The command line as typed, for reports (report.cpp).
void set_command_line(int argc, char** argv);

// Reads a run log as fit, validate and apply need it: columns t, x_angle_meas and
// y_angle_meas, t increasing, at least one gyroscope or accelerometer. Every refusal
// names FILE:LINE and what was expected.
imucal::Result<imucal::RunLog> read_gimbal_run(const std::string& path, imucal::ReadLogReport* report = nullptr);

// Reads a calibration for validate and apply: its gyroscopes and accelerometers must map
// into SI (the reference is in SI), else a refusal naming the file and the key.
imucal::Result<imucal::Calibration> read_si_calibration(const std::string& path);

// Encoder tables (imucal-encoder's CSV or its .h; empty path: none) into the reference
// options; prints the error and returns its exit code, else cli::kOk.
int load_encoder_luts(const std::string& x_path, const std::string& y_path, imucal::ReferenceOptions& ref);

}  // namespace imucal_fit
