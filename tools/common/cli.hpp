#pragma once
// What every tool shares: exit codes (documented in each --help), signal flags,
// and the CLI11 setup that maps parser errors to exit 2.

#include <CLI/CLI.hpp>
#include <atomic>
#include <string>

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

// SIGINT/SIGTERM only set this flag (value: the signal number); loops poll it.
void install_signal_flag();
int pending_signal() noexcept;
// The flag itself, for library loops that take a cancel flag (gimbal::Controller::run).
const std::atomic<int>& signal_flag() noexcept;

}  // namespace cli
