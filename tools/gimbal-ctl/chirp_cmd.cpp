// gimbal-ctl chirp: the seed's decreasing-period square wave.

#include <fmt/format.h>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

Command add_chirp_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand(
      "chirp", "square wave of decreasing period between --min and --max (first period 2 s longer), recorded");
  static std::string servo = "y", mode = "angle";
  static double min_v = 0, max_v = 0, p_start = 1.0, p_end = 0.1, duration_s = 10.0;
  static int repeats = 1;
  static RecordFlags rec;
  app->add_option("--servo", servo, "x (outer), y (inner) or both")->check(CLI::IsMember({"x", "y", "both"}));
  app->add_option("--mode", mode, "angle [deg] or rate [deg/s]")->check(CLI::IsMember({"angle", "rate"}));
  app->add_option("--min", min_v, "low level (deg or deg/s)")->required();
  app->add_option("--max", max_v, "high level (deg or deg/s)")->required();
  app->add_option("--period-start-s", p_start, "longest (first) period")->check(CLI::PositiveNumber);
  app->add_option("--period-end-s", p_end, "shortest (last) period")->check(CLI::PositiveNumber);
  app->add_option("--duration-s", duration_s, "length of one wave (without the 2 s settling)")->check(CLI::PositiveNumber);
  app->add_option("--repeats", repeats, "how many times the wave runs (averaging: SNR grows with sqrt(repeats))")
      ->check(CLI::Range(1, 10000));
  add_record_flags(*app, rec);
  app->footer(
      "\nExamples:\n  # the seed's test: 35 to 45 deg, periods 1 s to 0.1 s, 10 s, 3 repeats\n"
      "  gimbal-ctl -d sim chirp --servo y --mode angle --min 35 --max 45 --period-start-s 1 --period-end-s 0.1 "
      "--duration-s 10 --repeats 3\n");
  return {app, [&g]() -> int {
            int code = 0;
            auto s = resolve_settings(g, true, code);
            if (!s) return code;
            gimbal::ChirpOptions co;
            co.drive_x = servo != "y";
            co.drive_y = servo != "x";
            co.mode = mode == "angle" ? gimbal::ControlMode::angle : gimbal::ControlMode::rate;
            co.min_value = min_v * gimbal::kDegToRad;
            co.max_value = max_v * gimbal::kDegToRad;
            co.period_start_s = p_start;
            co.period_end_s = p_end;
            co.duration_s = duration_s;
            co.repeats = repeats;
            co.limits = s->limits;
            if (auto e = co.validate()) {
              error("chirp: " + *e);
              return cli::kUsage;
            }
            const auto traj = std::make_shared<gimbal::Trajectory>(gimbal::make_chirp(co));
            MotionJob job;
            job.what = fmt::format("chirp: servo {} {} {:g}..{:g}, period {:g} -> {:g} s over {:g} s, {} repeats", servo,
                                   mode, min_v, max_v, p_start, p_end, duration_s, repeats);
            job.profile_meta = job.what;
            job.total_s = traj->duration_s();
            job.source = [traj](const gimbal::TickInfo& t) -> std::optional<gimbal::GimbalCommand> {
              auto sp = traj->at(t.tick);
              if (!sp) return std::nullopt;
              return sp->command;
            };
            job.row_text = [traj, n = repeats](std::int64_t tick) {
              auto sp = traj->at(tick);
              return sp ? fmt::format("half period {}, pass {}/{}", sp->row, sp->pass, n) : std::string();
            };
            return run_motion(g, *s, rec, job);
          }};
}

}  // namespace gimbal_ctl
