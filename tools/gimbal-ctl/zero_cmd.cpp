// gimbal-ctl zero: store the levelled encoder angles, as the seed's slider did.

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <thread>

#include <fmt/format.h>
#include <gimbal/recorder.hpp>
#include <gimbal/zero_store.hpp>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

Command add_zero_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand(
      "zero", "store the inner rotor's zero (level) so later runs use it: the current angle, or one given");
  static bool outer = false, show = false, clear = false;
  static std::optional<double> y_deg, x_deg;
  app->add_flag("--outer", outer, "also zero the outer axis (servo X) at its current angle");
  app->add_option("--inner-deg", y_deg, "set the inner zero to this encoder angle instead of the current one");
  app->add_option("--outer-deg", x_deg, "set the outer zero to this encoder angle");
  app->add_flag("--show", show, "print the stored zero and where it is kept");
  app->add_flag("--clear", clear, "forget the stored zero");
  app->footer(
      "Level the IMU (gimbal-ctl send / manual), then run `gimbal-ctl zero`. Later references add the zero and\n"
      "recorded angles subtract it (the log's note says so). The file is --zero-file, default\n"
      "$XDG_CONFIG_HOME/gimbal-imucal/zero.json.\n"
      "\nExamples:\n  gimbal-ctl -d /dev/ttyUSB0 zero\n  gimbal-ctl zero --inner-deg 12.5\n  gimbal-ctl zero --show\n");
  return {app, [&g]() -> int {
            int code = 0;
            const bool need_device = !show && !clear && !y_deg && !x_deg;
            auto s = resolve_settings(g, need_device, code);
            if (!s) return code;
            if (s->zero_file.empty()) {
              error("--zero-file none: nowhere to store the zero");
              return cli::kUsage;
            }
            if (show) {
              std::cout << fmt::format("{}: x {:.4f} deg, y {:.4f} deg{}\n", s->zero_file.string(),
                                       s->zero.x_rad * gimbal::kRadToDeg, s->zero.y_rad * gimbal::kRadToDeg,
                                       std::filesystem::exists(s->zero_file) ? "" : " (no file: zero)");
              return cli::kOk;
            }
            gimbal::ZeroOffsets z = s->zero;
            if (clear) {
              z = {};
            } else if (y_deg || x_deg) {
              if (y_deg) z.y_rad = *y_deg * gimbal::kDegToRad;
              if (x_deg) z.x_rad = *x_deg * gimbal::kDegToRad;
            } else {
              auto conn = open_connection(g, *s);
              if (!conn) return cli::kRuntimeFailure;
              auto& session = conn->session();
              session.start_receiver();
              const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(300);
              while (std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(10));
              const auto l = session.latest();
              if (!l || !l->y.valid || (outer && !l->x.valid)) {
                error("no servo telemetry: cannot read the current angle");
                return kExitLinkLost;
              }
              z.y_rad = l->y.angle_meas_rad;
              if (outer) z.x_rad = l->x.angle_meas_rad;
            }
            if (auto w = gimbal::write_zero_file(s->zero_file, z, gimbal::iso8601_utc(std::chrono::system_clock::now())); !w) {
              error(w.error().what());
              return cli::kRuntimeFailure;
            }
            std::cout << fmt::format("zero: x {:.4f} deg, y {:.4f} deg (encoder angles) stored in {}\n",
                                     z.x_rad * gimbal::kRadToDeg, z.y_rad * gimbal::kRadToDeg, s->zero_file.string());
            return cli::kOk;
          }};
}

}  // namespace gimbal_ctl
