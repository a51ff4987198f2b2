// gimbal-ctl send: an angle reference to both servos, held until reached.

#include <chrono>
#include <cmath>
#include <iostream>

#include <fmt/format.h>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

Command add_send_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("send", "angle reference to both servos; streams it until both are there");
  static double x_deg = 0, y_deg = 0, tolerance_deg = 0.5, timeout_s = 10;
  app->add_option("--x", x_deg, "outer axis (servo X) angle [deg]")->required();
  app->add_option("--y", y_deg, "inner axis (servo Y) angle [deg]")->required();
  app->add_option("--tolerance-deg", tolerance_deg, "done when both are this close")->check(CLI::PositiveNumber);
  app->add_option("--timeout-s", timeout_s, "give up after this long")->check(CLI::PositiveNumber);
  app->footer("The servos keep holding the angle afterwards.\n\nExamples:\n  gimbal-ctl -d sim send --x 0 --y 90\n");
  return {app, [&g]() -> int {
            int code = 0;
            auto s = resolve_settings(g, true, code);
            if (!s) return code;
            const gimbal::GimbalCommand cmd{gimbal::ServoCommand::angle(x_deg * gimbal::kDegToRad),
                                            gimbal::ServoCommand::angle(y_deg * gimbal::kDegToRad)};
            if (auto ok = gimbal::check_command(cmd, s->limits); !ok) {
              error(ok.error().message);
              return cli::kUsage;
            }
            auto conn = open_connection(g, *s);
            if (!conn) return cli::kRuntimeFailure;
            auto& session = conn->session();
            session.start_receiver();
            gimbal::ControlOptions co;
            co.limits = s->limits;
            co.zero = s->zero;
            co.safe_stop_when_finished = false;
            gimbal::Controller controller(session, co);
            const auto ticks = static_cast<std::int64_t>(timeout_s * 250);
            auto err_deg = [&](double meas_rad, double zero_rad, double want_deg) {
              return std::abs(std::remainder((meas_rad - zero_rad) * gimbal::kRadToDeg - want_deg, 360.0));
            };
            bool reached = false;
            const auto run = controller.run(
                [&](const gimbal::TickInfo& t) -> std::optional<gimbal::GimbalCommand> {
                  const auto l = session.latest();
                  if (t.tick > 25 && l && l->x.valid && l->y.valid &&
                      err_deg(l->x.angle_meas_rad, s->zero.x_rad, x_deg) <= tolerance_deg &&
                      err_deg(l->y.angle_meas_rad, s->zero.y_rad, y_deg) <= tolerance_deg) {
                    reached = true;
                    return std::nullopt;
                  }
                  if (t.tick >= ticks) return std::nullopt;
                  return cmd;
                },
                &cli::signal_flag());
            const auto l = session.latest();
            if (l)
              std::cout << fmt::format("x {:.3f} deg  y {:.3f} deg\n",
                                       std::remainder((l->x.angle_meas_rad - s->zero.x_rad) * gimbal::kRadToDeg, 360.0),
                                       std::remainder((l->y.angle_meas_rad - s->zero.y_rad) * gimbal::kRadToDeg, 360.0));
            switch (run.reason) {
              case gimbal::StopReason::cancelled: return 128 + cli::pending_signal();
              case gimbal::StopReason::link_lost: error("link lost: " + run.message); return kExitLinkLost;
              case gimbal::StopReason::limit: error(run.message); return cli::kRuntimeFailure;
              case gimbal::StopReason::device_fault:
                error("device fault: " + run.message + "; stop sent");
                return kExitDeviceFault;
              default: break;
            }
            if (!reached) {
              error(fmt::format("not within {} deg after {} s", tolerance_deg, timeout_s));
              return cli::kRuntimeFailure;
            }
            info(g, fmt::format("reached in {:.2f} s", run.elapsed_s));
            return cli::kOk;
          }};
}

}  // namespace gimbal_ctl
