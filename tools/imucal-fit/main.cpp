// imucal-fit: calibrate an IMU's sensors from recorded gimbal runs.
//   imucal-fit RUN.csv -o CAL.json        (short for `imucal-fit fit …`)

#include <fmt/format.h>

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "cli.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  // `imucal-fit RUN.csv …` is short for `imucal-fit fit RUN.csv …`.
  imucal_fit::set_command_line(argc, argv);
  std::vector<char*> args(argv, argv + argc);
  static char fit_word[] = "fit";
  CLI::App app{"imucal-fit: calibrate an IMU's gyroscopes, accelerometers and magnetometer from gimbal run logs"};
  app.set_version_flag("--version", std::string("imucal-fit ") + GIMBALCAL_VERSION);
  app.require_subcommand(1);
  app.footer(cli::exit_codes_help(true, false));

  std::vector<imucal_fit::Command> commands = {
      imucal_fit::add_fit_command(app),
      imucal_fit::add_validate_command(app),
      imucal_fit::add_apply_command(app),
      imucal_fit::add_static_command(app),
      imucal_fit::add_mag_command(app),
      imucal_fit::add_noise_command(app),
      imucal_fit::add_export_command(app),
      imucal_fit::add_convert_command(app),
      imucal_fit::add_ferraris_command(app),
  };
  for (const auto& c : commands)
    if (c.app->get_name() != "export") imucal_fit::add_map_option(*c.app);
  // Whatever is not a subcommand goes to fit, options before the log too
  // (`imucal-fit -o cal.json run.csv`); only the top level's own flags stay.
  const std::string first = argc > 1 ? argv[1] : "";
  bool known = first == "-h" || first == "--help" || first == "--help-all" || first == "--version";
  for (const auto& c : commands) known = known || c.app->get_name() == first;
  if (first == "report" && !std::filesystem::is_regular_file(first)) {
    // The report is an option of fit and validate, not a subcommand of its own.
    std::string rest;
    for (int i = 2; i < argc; ++i)
      if (const std::string_view w = argv[i]; w != "-h" && w != "--help") rest += std::string(" ") + argv[i];
    fmt::print(stderr,
               "imucal-fit: report is not a subcommand; type imucal-fit{} --report DIR (fit and validate write "
               "reports: imucal-fit validate CAL.json RUN.csv --report DIR)\n",
               rest.empty() ? " RUN.csv" : rest);
    return cli::kUsage;
  }
  if (!known) args.insert(args.begin() + 1, fit_word);
  if (const int rc = cli::parse(app, static_cast<int>(args.size()), args.data()); rc >= 0) return rc;
  for (const auto& c : commands)
    if (c.app->parsed()) return c.run();
  return cli::kUsage;
}
