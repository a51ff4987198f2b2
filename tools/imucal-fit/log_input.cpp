// How every imucal-fit subcommand reads run logs: the --map of other loggers'
// columns and one way of printing what the reader noticed.

#include <fmt/format.h>

#include <cstdio>
#include <string>

#include "commands.hpp"

namespace imucal_fit {

namespace {
std::string& map_text() {
  static std::string text;  // the --map of the one subcommand that runs
  return text;
}
}  // namespace

void add_map_option(CLI::App& app) {
  app.add_option("--map", map_text(),
                 "Make run-log columns from another logger's: NEW=OLD[*K|/K][+C|-C],... e.g. "
                 "t=time_ms*0.001,acc1_x=ax,acc1_y=-ay,gyr1_x=gx/131 (OLD is kept as an unknown column)")
      ->check(CLI::Validator(
          [](std::string& s) {
            auto m = imucal::parse_column_map(s);
            return m ? std::string() : m.error().message;
          },
          "NEW=OLD[*K],..."));
}

imucal::ReadLogOptions log_options() {
  imucal::ReadLogOptions o;
  if (!map_text().empty()) {
    auto m = imucal::parse_column_map(map_text());
    if (m) o.column_map = std::move(*m);  // checked when parsed
  }
  return o;
}

bool map_given() { return !map_text().empty(); }

void print_read_report(const std::string& who, const imucal::ReadLogReport& report, bool quiet) {
  if (quiet) return;
  for (const auto& n : report.notes) fmt::print(stderr, "{}: note: {}\n", who, n);
  for (const auto& w : report.warnings) fmt::print(stderr, "{}: warning: {}\n", who, w);
}

imucal::Result<imucal::RunLog> read_log(const std::string& who, const std::string& path, bool quiet) {
  imucal::ReadLogReport report;
  auto log = imucal::read_run_log(path, log_options(), &report);
  if (log) print_read_report(who, report, quiet);
  return log;
}

}  // namespace imucal_fit
