// imucal-fit convert: any run log the reader accepts (a seed `.m` log, another
// program's CSV with --map) written as our gimbal-log/1 CSV, or as the `.m` export.

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cstdio>
#include <imucal/run_log.hpp>
#include <memory>
#include <string>

#include "cli.hpp"
#include "commands.hpp"

namespace imucal_fit {

namespace {

struct Args {
  std::string input, output;
  bool quiet = false;
};

int run_convert(const Args& a) {
  if (const int rc = cli::check_outputs("imucal-fit convert", {a.output}); rc != cli::kOk) return rc;
  auto log = read_log("imucal-fit convert", a.input, a.quiet);
  if (!log) {
    fmt::print(stderr, "imucal-fit convert: {}\n", log.error().what());
    return cli::kRuntimeFailure;
  }
  if (a.output == "-") {
    std::fputs(imucal::format_run_log(*log).c_str(), stdout);
    return cli::kOk;
  }
  const bool matlab = a.output.size() > 2 && a.output.ends_with(".m");
  auto w = matlab ? imucal::write_matlab(a.output, *log) : imucal::write_run_log(a.output, *log);
  if (!w) {
    fmt::print(stderr, "imucal-fit convert: {}\n", w.error().what());
    return cli::kRuntimeFailure;
  }
  if (!a.quiet)
    fmt::print(stderr, "imucal-fit convert: wrote {} ({} rows; columns {})\n", a.output, log->rows(),
               fmt::join(log->column_names(), " "));
  return cli::kOk;
}

}  // namespace

Command add_convert_command(CLI::App& parent) {
  auto a = std::make_shared<Args>();
  auto* c = parent.add_subcommand("convert", "Write a run log (seed .m, other programs' CSV) as gimbal-log/1 CSV");
  c->add_option("input", a->input,
                "A run log: gimbal-log/1 CSV, a CSV of another program (',' ';' or tab separated), or a Matlab/"
                "Octave .m log (the seed's arrays t, x_angle_meas, IMU_Acc1, ...)")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("-o,--output", a->output, "The CSV to write ('-' for stdout); a name ending in .m gets the Matlab export")
      ->required();
  c->add_flag("-q,--quiet", a->quiet, "No progress, notes or warnings on stderr");
  c->footer(
      "Examples:\n"
      "  imucal-fit convert 2013-05-14_10-21.m -o run.csv\n"
      "  imucal-fit convert other.csv --map t=time_ms*0.001,acc1_x=ax,acc1_y=ay,acc1_z=az -o run.csv\n"
      "  imucal-fit convert run.csv -o run.m\n\n" +
      cli::exit_codes_help(false, false));
  return {c, [a] { return run_convert(*a); }};
}

}  // namespace imucal_fit
