// gimbal-ctl stop: both servos to rate 0, then hold the angle; checks that the
// gimbal is at rest afterwards. Works whatever the last controller left behind
// (a killed run, a gateway without its watchdog): the new config counter makes
// the gateway restart the servos before it forwards the stop.

#include <chrono>
#include <iostream>
#include <thread>

#include <fmt/format.h>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

namespace {
constexpr double kBrakeLeadS = 0.2;   // rate 0 streamed before the controller's own safe stop
constexpr double kRestWindowS = 0.25;  // at rest = mean |rate| over this window below kRestRateDegS
}  // namespace

Command add_stop_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand(
      "stop", "stop both servos now (rate 0, then hold the angle) and check that the gimbal is at rest");
  app->footer(fmt::format(
      "Sends rate 0 to both servos for {:.1f} s, then the safe stop (rate 0 for 0.3 s, then an angle hold at the\n"
      "measured angles), then watches the telemetry for {:.2f} s: at rest when each servo's mean measured rate\n"
      "is below {:.1f} deg/s. It needs no running controller: use it when one died or was killed.\n"
      "Exits 0 at rest, 6 when a servo still moves (the message gives the rates), 4 when the link is lost,\n"
      "5 on a device fault, 1 when the device cannot be opened (e.g. another program holds it: its PID is named).\n"
      "\nExamples:\n  gimbal-ctl -d /dev/ttyUSB0@1000000 stop\n  gimbal-ctl -d /tmp/gimbal0 stop\n",
      kBrakeLeadS, kRestWindowS, kRestRateDegS));
  return {app, [&g]() -> int {
            int code = 0;
            const auto s = resolve_settings(g, true, code);
            if (!s) return code;
            auto conn = open_connection(g, *s);
            if (!conn) return cli::kRuntimeFailure;
            gimbal::Session& session = conn->session();
            session.start_receiver();
            gimbal::ControlOptions co;
            co.limits = s->limits;
            co.zero = s->zero;
            co.realtime_priority = g.rt_priority;
            gimbal::Controller controller(session, co);
            const auto lead_ticks = static_cast<std::int64_t>(kBrakeLeadS * co.tick_rate_hz);
            // Not cancellable: a stop runs to its hold even after Ctrl-C.
            const gimbal::RunSummary run = controller.run([&](const gimbal::TickInfo& t) -> std::optional<gimbal::GimbalCommand> {
              if (t.tick >= lead_ticks) return std::nullopt;
              return gimbal::GimbalCommand{gimbal::ServoCommand::rate(0), gimbal::ServoCommand::rate(0)};
            });
            if (run.reason == gimbal::StopReason::link_lost) {
              error("LINK LOST: " + run.message + "; the stop may not have arrived");
              return kExitLinkLost;
            }
            if (run.reason == gimbal::StopReason::device_fault) {
              error("DEVICE FAULT: " + run.message + "; the stop may not have taken effect");
              return kExitDeviceFault;
            }
            // Watch a window of telemetry while the hold stays in force (keep-alives).
            std::vector<gimbal::TelemetrySample> samples;
            session.take_samples(samples);
            samples.clear();
            std::this_thread::sleep_for(std::chrono::duration<double>(kRestWindowS));
            session.take_samples(samples);
            if (auto link = session.check_link(); !link) {
              error("LINK LOST: " + link.error().message + " (after the stop was sent)");
              return kExitLinkLost;
            }
            const MotionSeen m = motion_of(samples);
            const auto latest = session.latest();
            if (m.x.samples == 0 || m.y.samples == 0) {
              error(fmt::format("stop sent, but no servo telemetry came back in {:.2f} s to show the gimbal at rest",
                                kRestWindowS));
              return kExitMoving;
            }
            if (!m.at_rest()) {
              error(fmt::format("the servos still move after the stop: {} (mean over {:.2f} s; at rest is below "
                                "{:.1f} deg/s)",
                                rates_text(m), kRestWindowS, kRestRateDegS));
              return kExitMoving;
            }
            info(g, fmt::format("stopped: servo X at {:.2f} deg, servo Y at {:.2f} deg, holding ({}, mean over {:.2f} s)",
                                latest ? latest->x.angle_meas_rad * gimbal::kRadToDeg : NAN,
                                latest ? latest->y.angle_meas_rad * gimbal::kRadToDeg : NAN, rates_text(m),
                                kRestWindowS));
            return cli::kOk;
          }};
}

}  // namespace gimbal_ctl
