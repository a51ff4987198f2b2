// gimbal-ctl manual: one angle or rate reference to the chosen servos, held until
// --time passes or Ctrl-C.

#include <fmt/format.h>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

Command add_manual_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("manual", "drive the chosen servos at one angle or rate until --time or Ctrl-C");
  static std::string servo = "both", mode = "rate";
  static double value = 0;
  static std::optional<double> time_s;
  static RecordFlags rec;
  app->add_option("--servo", servo, "x (outer), y (inner) or both")
      ->capture_default_str()
      ->check(CLI::IsMember({"x", "y", "both"}));
  app->add_option("--mode", mode, "angle [deg] or rate [deg/s]")
      ->capture_default_str()
      ->check(CLI::IsMember({"angle", "rate"}));
  app->add_option("--value", value, "the reference: deg (angle) or deg/s (rate)")->required();
  app->add_option("--time", time_s, "stop after this many seconds (default: until Ctrl-C)")->check(CLI::PositiveNumber);
  add_record_flags(*app, rec);
  app->footer(
      "Stops with rate 0, then holds the angle. Records unless --no-log.\n"
      "\nExamples:\n  gimbal-ctl -d sim manual --servo both --mode rate --value 60 --time 20 --log spin.csv\n"
      "  gimbal-ctl -d sim manual --servo y --mode angle --value 90\n");
  return {app, [&g]() -> int {
            int code = 0;
            auto s = resolve_settings(g, true, code);
            if (!s) return code;
            const double si = value * gimbal::kDegToRad;
            const gimbal::ServoCommand c = mode == "angle" ? gimbal::ServoCommand::angle(si) : gimbal::ServoCommand::rate(si);
            const gimbal::GimbalCommand cmd{servo != "y" ? c : gimbal::ServoCommand::none(),
                                            servo != "x" ? c : gimbal::ServoCommand::none()};
            if (auto ok = gimbal::check_command(cmd, s->limits); !ok) {
              error(ok.error().message);
              return cli::kUsage;
            }
            MotionJob job;
            job.what = fmt::format("manual: servo {} {} {:g} {}", servo, mode, value, mode == "angle" ? "deg" : "deg/s");
            job.profile_meta = job.what;
            const std::int64_t ticks = time_s ? static_cast<std::int64_t>(std::llround(*time_s * 250)) : -1;
            job.total_s = time_s.value_or(0);
            job.limit_is_time = time_s.has_value();
            job.source = [cmd, ticks](const gimbal::TickInfo& t) -> std::optional<gimbal::GimbalCommand> {
              if (ticks >= 0 && t.tick >= ticks) return std::nullopt;
              return cmd;
            };
            return run_motion(g, *s, rec, job);
          }};
}

}  // namespace gimbal_ctl
