// gimbal-ctl status: connect, watch the link for a moment, report its health.

#include <chrono>
#include <cmath>
#include <iostream>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

namespace {
double deg(double rad) { return rad * gimbal::kRadToDeg; }
double finite_or_null(double v) { return std::isfinite(v) ? v : NAN; }
}  // namespace

Command add_status_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("status", "connect and report link health, servo angles and rates, IMU rate");
  static double duration_s = 1.0;
  static std::string format = "text";
  app->add_option("--duration-s", duration_s, "how long to watch the link")->check(CLI::Range(0.2, 3600.0));
  app->add_option("--format", format, "text or json")->check(CLI::IsMember({"text", "json"}));
  app->footer(
      "Exits 0 when telemetry flows, 4 when the link is down, 5 on a device fault (gateway reset, silent servo),\n"
      "6 when the servos move and no controller sends references (a WARNING line says so; `gimbal-ctl stop`\n"
      "stops them), 1 when the device cannot be opened or does not answer. It commands nothing and leaves the\n"
      "gateway's watchdog setting alone.\n"
      "\nExamples:\n  gimbal-ctl -d sim status\n  gimbal-ctl -d /dev/ttyUSB0@1000000 status --format json\n");
  return {app, [&g]() -> int {
            int code = 0;
            auto conn = open_receiving(g, code);
            if (!conn) return code;
            auto& session = conn->session();
            const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
            std::vector<gimbal::TelemetrySample> samples;
            while (std::chrono::steady_clock::now() < until && !cli::pending_signal()) {
              std::this_thread::sleep_for(std::chrono::milliseconds(20));
              session.take_samples(samples);
            }
            const auto h = session.health();
            const MotionSeen motion = motion_of(samples);
            const bool moving = !samples.empty() && !motion.at_rest();
            // This program holds the device lock, so no other gimbal-ctl can be driving; a
            // watchdog armed by fresh contact would mean another program sends references.
            const auto& wd = h.watchdog;
            const bool controlled = wd && wd->state == gimbal::WatchdogState::armed && wd->reference_timeout_ms > 0 &&
                                    wd->since_contact_ms <= wd->reference_timeout_ms;
            const bool unattended = moving && !controlled;
            std::string motion_line;
            if (unattended)
              motion_line = fmt::format(
                  "WARNING: the servos move ({}) and no controller sends references{}; `gimbal-ctl stop` stops them",
                  rates_text(motion),
                  !wd ? " (the gateway does not report a watchdog)"
                      : wd->state == gimbal::WatchdogState::off
                            ? " (the gateway's watchdog is off)"
                            : fmt::format(" (watchdog {}, last reference {})", gimbal::to_string(wd->state),
                                          wd->since_contact_ms == 0xFFFF ? std::string("never")
                                                                          : fmt::format("{:.3f} s ago",
                                                                                        wd->since_contact_ms * 1e-3)));
            else if (moving)
              motion_line = fmt::format("note: the servos move ({}) under references of another program", rates_text(motion));
            const auto latest = session.latest();
            const auto& gi = session.gateway_info();
            if (format == "json") {
              nlohmann::ordered_json j;
              j["schema_version"] = 1;
              j["device"] = conn->description;
              j["link_up"] = h.up;
              if (!h.up) j["down_reason"] = h.down_reason;
              j["gateway"] = {{"protocol_version", gi.protocol_version},
                              {"firmware", fmt::format("{}.{}.{}", gi.firmware_major, gi.firmware_minor, gi.firmware_patch)},
                              {"baud_bps", gi.baud_bps},
                              {"telemetry", std::string(gimbal::to_string(session.telemetry_mode()))}};
              j["frames_per_s"] = h.frames_per_s;
              j["servo_samples_per_s"] = h.samples_per_s;
              j["imu_samples_per_s"] = h.imu_samples_per_s;
              j["frames_good"] = h.decoder.good;
              j["frames_corrupt"] = h.decoder.corrupt;
              j["frames_dropped"] = h.decoder.dropped;
              j["since_telemetry_ms"] = h.since_telemetry_s * 1e3;
              j["faults"] = {{"bytes_discarded", h.decoder.bytes_discarded},
                             {"hangups", h.faults.hangups},
                             {"telemetry_timeouts", h.faults.telemetry_timeouts},
                             {"gateway_resets", h.faults.gateway_resets},
                             {"servo_silences", h.faults.servo_silences}};
              if (h.device_fault) j["device_fault"] = h.device_fault->message;
              j["moving"] = moving;
              j["unattended_motion"] = unattended;
              j["mean_rate_deg_s"] = {{"x", motion.x.mean_rate_deg_s}, {"y", motion.y.mean_rate_deg_s}};
              if (wd)
                j["watchdog"] = {{"state", std::string(gimbal::to_string(wd->state))},
                                 {"reference_timeout_ms", wd->reference_timeout_ms},
                                 {"trips", wd->trips},
                                 {"since_contact_ms", wd->since_contact_ms == 0xFFFF ? nlohmann::ordered_json()
                                                                                      : nlohmann::ordered_json(wd->since_contact_ms)}};
              if (latest) {
                for (auto [name, sv] : {std::pair{"servo_x", &latest->x}, std::pair{"servo_y", &latest->y}})
                  j[name] = {{"mode", std::string(gimbal::to_string(sv->mode))},
                             {"angle_deg", finite_or_null(deg(sv->angle_meas_rad))},
                             {"rate_deg_s", finite_or_null(deg(sv->rate_meas_rad_s))},
                             {"current_a", finite_or_null(sv->current_a)}};
                j["imu_data_index"] = latest->imu.data_index;
                j["temp_mpu6050_c"] = finite_or_null(latest->imu.temp_mpu6050_c);
              }
              if (h.gateway)
                j["gateway_counters"] = {{"uart_rx_corrupt", h.gateway->uart_rx_corrupt},
                                         {"uart_tx_dropped", h.gateway->uart_tx_dropped},
                                         {"can_lost_x", h.gateway->can_lost_x},
                                         {"can_lost_y", h.gateway->can_lost_y},
                                         {"can_lost_imu", h.gateway->can_lost_imu},
                                         {"can_bus_off_count", h.gateway->can_bus_off_count}};
              std::cout << j.dump(2) << "\n";
            } else {
              std::cout << fmt::format("device      {}\n", conn->description);
              std::cout << fmt::format("gateway     firmware {}.{}.{}, protocol {}, {} baud, telemetry {}\n",
                                       gi.firmware_major, gi.firmware_minor, gi.firmware_patch, gi.protocol_version,
                                       gi.baud_bps, gimbal::to_string(session.telemetry_mode()));
              std::cout << fmt::format("link        {}{}\n", h.up ? "up" : "DOWN",
                                       h.up ? "" : " (" + h.down_reason + ")");
              std::cout << fmt::format("frames      {:.0f}/s, {} good, {} corrupt, {} dropped\n", h.frames_per_s,
                                       h.decoder.good, h.decoder.corrupt, h.decoder.dropped);
              std::cout << fmt::format("servo ticks {:.1f}/s   IMU samples {:.1f}/s\n", h.samples_per_s,
                                       h.imu_samples_per_s);
              std::cout << fmt::format("faults      {} bytes discarded, {} hangups, {} telemetry timeouts, {} gateway "
                                       "resets, {} servo silences\n",
                                       h.decoder.bytes_discarded, h.faults.hangups, h.faults.telemetry_timeouts,
                                       h.faults.gateway_resets, h.faults.servo_silences);
              if (h.device_fault) std::cout << fmt::format("DEVICE FAULT {}\n", h.device_fault->message);
              if (latest)
                for (auto [name, sv] : {std::pair{"servo X", &latest->x}, std::pair{"servo Y", &latest->y}})
                  std::cout << fmt::format("{}     {:>5}  angle {:8.3f} deg  rate {:8.3f} deg/s  current {:.3f} A\n",
                                           name, gimbal::to_string(sv->mode), deg(sv->angle_meas_rad),
                                           deg(sv->rate_meas_rad_s), sv->current_a);
              if (h.gateway)
                std::cout << fmt::format("gateway     uart rx corrupt {}, tx dropped {}, CAN lost x/y/imu {}/{}/{}\n",
                                         h.gateway->uart_rx_corrupt, h.gateway->uart_tx_dropped, h.gateway->can_lost_x,
                                         h.gateway->can_lost_y, h.gateway->can_lost_imu);
              if (wd)
                std::cout << fmt::format("watchdog    {}, {} ms, {} trips, last reference {}\n",
                                         gimbal::to_string(wd->state), wd->reference_timeout_ms, wd->trips,
                                         wd->since_contact_ms == 0xFFFF
                                             ? std::string("never")
                                             : fmt::format("{:.3f} s ago{}", wd->since_contact_ms * 1e-3,
                                                           wd->since_contact_ms == 0xFFFE ? " or more" : ""));
              else
                std::cout << "watchdog    not reported by the gateway\n";
            }
            // Said on stderr too (even with -q): a spinning gimbal nobody controls.
            if (!motion_line.empty()) std::cerr << "gimbal-ctl: " << motion_line << "\n";
            if (const int sig = cli::pending_signal()) return 128 + sig;
            if (!h.up) return kExitLinkLost;
            if (h.device_fault) return kExitDeviceFault;
            return unattended ? kExitMoving : cli::kOk;
          }};
}

}  // namespace gimbal_ctl
