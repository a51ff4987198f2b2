#pragma once
// imucal-fit's subcommands. Each lives in its own <name>_cmd.cpp and registers
// itself with add_<name>_command(); main.cpp lists them and dispatches.

#include <CLI/CLI.hpp>
#include <functional>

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

// The command line as typed, for reports (report.cpp).
void set_command_line(int argc, char** argv);

}  // namespace imucal_fit
