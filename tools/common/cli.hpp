#pragma once
// What every tool shares: exit codes (documented in each --help), signal flags,
// and the CLI11 setup that maps parser errors to exit 2.

#include <CLI/CLI.hpp>
#include <atomic>
#include <string>
#include <string_view>
#include <vector>

namespace cli {

enum Exit : int {
  kOk = 0,
  kRuntimeFailure = 1,  // device, I/O, parse
  kUsage = 2,
  kFitNotUsable = 3,
};

// The exit-code paragraph for --help footers.
std::string exit_codes_help(bool with_fit_code, bool with_signal_code);

// Runs app.parse(); on a parse error prints CLI11's message and returns 2 (0 for --help).
// Returns -1 when parsing succeeded and the tool should go on.
int parse(CLI::App& app, int argc, char** argv);

// Input files given as positionals, checked after parsing rather than with CLI11's
// ExistingFile (on a list of positionals that turns a typo in the second name into
// "The following argument was not expected"). Prints "WHO: NAME: no such file" (or
// "WHO: NAME: is a folder, not a file") for the first bad one and returns kUsage;
// else kOk.
int check_input_files(std::string_view who, const std::vector<std::string>& paths);

// Output paths checked before the work that fills them (imucal::check_output_file,
// check_output_folder for folders the tool creates); empty names and "-" (stdout)
// are skipped. Prints "WHO: PATH: why" and returns kRuntimeFailure, else kOk.
int check_outputs(std::string_view who, const std::vector<std::string>& files,
                  const std::vector<std::string>& folders = {});

// SIGINT/SIGTERM only set this flag (value: the signal number); loops poll it.
void install_signal_flag();
int pending_signal() noexcept;
// The flag itself, for library loops that take a cancel flag (gimbal::Controller::run).
const std::atomic<int>& signal_flag() noexcept;

}  // namespace cli
