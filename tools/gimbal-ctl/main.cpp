// gimbal-ctl: drive the 2-axis calibration gimbal, record runs, watch the link.

#include <string>
#include <vector>

#include <gimbal/device_uri.hpp>

#include "cli.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  using namespace gimbal_ctl;
  CLI::App app{"gimbal-ctl: manual and automatic control of the calibration gimbal, recording, live view"};
  app.set_version_flag("--version", std::string("gimbal-ctl ") + GIMBALCAL_VERSION);
  app.require_subcommand(1);
  Globals g;
  app.add_option("-d,--device", g.device,
                 "gateway URI; else $GIMBAL_DEVICE, else `device =` in the config file. Forms:\n" +
                     std::string(gimbal::device_uri_forms()))
      ->type_name("URI");
  app.add_option("--config", g.config_path,
                 "settings file (key = value: device, zero_file, log_dir, imu, max_rate_deg_s); default "
                 "$XDG_CONFIG_HOME/gimbal-imucal/gimbal-ctl.conf")
      ->type_name("FILE");
  app.add_option("--zero-file", g.zero_file,
                 "where `zero` stores the levelled angles; default $XDG_CONFIG_HOME/gimbal-imucal/zero.json; "
                 "\"none\" ignores it")
      ->type_name("FILE");
  app.add_option("--telemetry", g.telemetry,
                 "auto (full at >= 500000 baud and for sim, else reduced), full, reduced, keep (the gateway's)")
      ->check(CLI::IsMember({"auto", "full", "reduced", "keep"}));
  app.add_option("--max-rate-deg-s", g.max_rate_deg_s, "rate limit (the slip rings' 600 deg/s always applies)")
      ->check(CLI::PositiveNumber);
  app.add_option("--link-lost-ms", g.link_lost_ms, "no telemetry for this long stops the motion")
      ->check(CLI::Range(10.0, 10000.0));
  app.add_option("--sim-config", g.sim_config, "virtual gimbal options (JSON) for --device sim")->type_name("FILE");
  app.add_option("--sim-faults", g.sim_faults,
                 "faults the in-process virtual gimbal plays (--device sim), e.g. \"flip@2:3,unplug@4:1.5,reset@8\" "
                 "(docs/gimbal-ctl.md)")
      ->type_name("SPEC");
  app.add_option("--sim-truth-out", g.sim_truth_out,
                 "write the true sensor parameters of the in-process virtual gimbal (--device sim) here at "
                 "connect: the calibration JSON of gimbal-sim --truth-out, for imucal-fit --truth")
      ->type_name("FILE");
  app.add_flag("--reconnect", g.reconnect,
               "after a lost link or a device fault: stop, reconnect, and go on recording into the same log (a "
               "`# gap:` line marks the gap)");
  app.add_option("--reconnect-timeout-s", g.reconnect_timeout_s, "how long one reconnect keeps trying")
      ->check(CLI::Range(0.1, 3600.0));
  app.add_option("--rt-priority", g.rt_priority,
                 "SCHED_FIFO priority of the 250 Hz loop, best effort (needs CAP_SYS_NICE or an rtprio limit); 0: off")
      ->check(CLI::Range(0, 99));
  app.add_option("--reference-timeout-ms", g.reference_timeout_ms,
                 "the gateway's watchdog, set at connect by commands that move the servos: no reference or "
                 "keep-alive for this long stops them (rate 0, then hold); 0 turns it off (unsafe)")
      ->check(CLI::Range(0, 0) | CLI::Range(20, 10000));
  app.add_flag("-q,--quiet", g.quiet, "no progress or diagnostics on stderr");
  app.add_flag("-v,--verbose", g.verbose, "more diagnostics on stderr");
  app.footer(cli::exit_codes_help(false, true) +
             "  4  the link was lost (no telemetry for --link-lost-ms, or the device hung up), after a stop was sent\n"
             "  5  the device faulted (the gateway reset, or a servo stopped answering), after a stop was sent\n"
             "  6  stop: the servos still move afterwards; status: they move and no controller sends references\n"
             "\nExamples:\n"
             "  gimbal-ctl list\n"
             "  gimbal-ctl --device sim status\n"
             "  gimbal-ctl -d sim --sim-truth-out truth.json run examples/profiles/calibration.txt --log run.csv\n"
             "  gimbal-ctl -d serial:/dev/ttyUSB0@1000000 run examples/profiles/calibration.txt --log run.csv\n"
             "  gimbal-ctl -d ftdi:A50285BI monitor\n"
             "  gimbal-ctl -d /dev/ttyUSB0@1000000 stop\n");

  std::vector<Command> commands = {
      add_list_command(app, g),   add_status_command(app, g), add_send_command(app, g),     add_zero_command(app, g),
      add_manual_command(app, g), add_run_command(app, g),    add_chirp_command(app, g),    add_monitor_command(app, g),
      add_stop_command(app, g),   add_upload_command(app, g), add_identify_command(app, g),
  };
  if (const int rc = cli::parse(app, argc, argv); rc >= 0) return rc;
  cli::install_signal_flag();
  for (const auto& c : commands)
    if (c.app->parsed()) return c.run();
  return cli::kUsage;
}
