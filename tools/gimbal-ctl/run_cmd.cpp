// gimbal-ctl run PROFILE: a motion profile file (docs/spec/control-files.md),
// validated whole before anything moves.

#include <iostream>

#include <fmt/format.h>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

Command add_run_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("run", "run a PERIODIC, SEQ_ANGLE or SEQ_RATE profile file, recording it");
  static std::string path;
  static bool check_only = false;
  static RecordFlags rec;
  app->add_option("PROFILE", path, "the profile file")->required()->check(CLI::ExistingFile);
  app->add_flag("--check", check_only, "validate the file and print its length; move nothing");
  add_record_flags(*app, rec);
  app->footer(
      "The whole file is checked first (kind, every line, the limits); a bad file is refused with FILE:LINE: reason\n"
      "and nothing moves. Records unless --no-log.\n"
      "\nExamples:\n  gimbal-ctl -d sim run examples/profiles/calibration.txt --log run.csv --matlab\n"
      "  gimbal-ctl run --check my_profile.txt\n");
  return {app, [&g]() -> int {
            int code = 0;
            auto s = resolve_settings(g, !check_only, code);
            if (!s) return code;
            gimbal::ProfileParseOptions po;
            po.limits = s->limits;
            auto profile = gimbal::read_profile(path, po);
            if (!profile) {
              error(profile.error().what());
              return cli::kRuntimeFailure;
            }
            const auto traj = std::make_shared<gimbal::Trajectory>(*profile);
            const std::size_t rows =
                profile->kind == gimbal::ProfileKind::periodic ? profile->rows.size() : profile->samples.size();
            if (check_only) {
              std::cout << fmt::format("{}: {} with {} rows{}, {:.2f} s\n", path, gimbal::to_string(profile->kind), rows,
                                       profile->repeat > 1 ? fmt::format(" x {} repeats", profile->repeat) : "",
                                       traj->duration_s());
              return cli::kOk;
            }
            MotionJob job;
            job.what = fmt::format("profile {} ({}, {} rows)", path, gimbal::to_string(profile->kind), rows);
            job.profile_meta = std::filesystem::path(path).filename().string();
            job.total_s = traj->duration_s();
            job.source = [traj](const gimbal::TickInfo& t) -> std::optional<gimbal::GimbalCommand> {
              auto sp = traj->at(t.tick);
              if (!sp) return std::nullopt;
              return sp->command;
            };
            const int repeats = profile->repeat;
            job.row_text = [traj, rows, repeats](std::int64_t tick) {
              auto sp = traj->at(tick);
              if (!sp) return std::string();
              return fmt::format("row {}/{}{}{}", sp->row, rows, sp->line ? fmt::format(" (line {})", sp->line) : "",
                                 repeats > 1 ? fmt::format(", pass {}/{}", sp->pass, repeats) : "");
            };
            return run_motion(g, *s, rec, job);
          }};
}

}  // namespace gimbal_ctl
