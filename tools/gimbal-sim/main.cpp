// gimbal-sim: serve the virtual gimbal on a pseudo-terminal, so any client
// (gimbal-ctl, a script, a lab program) opens it like /dev/ttyUSB0.

#include <fmt/format.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <system_error>
#include <thread>

#include <gimbal/fault_injection.hpp>
#include <gimbal/pty.hpp>
#include <gimbal/virtual_gimbal.hpp>
#include <imucal/calibration.hpp>
#include <imucal/encoder_lut.hpp>

#include "cli.hpp"

namespace {

imucal::Result<imucal::EncoderLut> load_lut(const std::string& path) {
  const auto ext = std::filesystem::path(path).extension().string();
  if (ext == ".h" || ext == ".hpp") return imucal::read_lut_c_header(path);
  return imucal::read_lut_csv(path);
}

// A PTY as an owned ByteStream, so a re-plug can hand the fault injector a new one.
class PtyStream final : public gimbal::ByteStream {
 public:
  explicit PtyStream(std::unique_ptr<gimbal::Pty> pty) : pty_(std::move(pty)) {}
  imucal::Result<std::size_t> read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) override {
    return pty_->master().read(buf, deadline_ns);
  }
  imucal::Result<void> write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) override {
    return pty_->master().write(data, deadline_ns);
  }
  void close() noexcept override { pty_->master().close(); }
  gimbal::ByteStreamStats stats() const override { return pty_->master().stats(); }
  gimbal::Clock& clock() const override { return pty_->master().clock(); }
  const std::string& path() const { return pty_->slave_path(); }

 private:
  std::unique_ptr<gimbal::Pty> pty_;
};

// Points `link` at `device` (replacing an old symlink).
bool point_link(const std::string& link, const std::string& device) {
  std::error_code ec;
  if (std::filesystem::is_symlink(std::filesystem::symlink_status(link, ec))) std::filesystem::remove(link, ec);
  std::filesystem::create_symlink(device, link, ec);
  if (ec) fmt::print(stderr, "gimbal-sim: cannot create the link {}: {}\n", link, ec.message());
  return !ec;
}

int fail(const imucal::Error& e) {
  fmt::print(stderr, "gimbal-sim: {}\n", e.what());
  return cli::kRuntimeFailure;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "gimbal-sim: the virtual gimbal (gateway, two servos, IMU) served on a pseudo-terminal.\n"
      "Prints the device path on stdout (one line), then serves until SIGINT/SIGTERM or --duration-s."};
  app.set_version_flag("--version", std::string("gimbal-sim ") + GIMBALCAL_VERSION);
  std::string config, truth_out, lut_x, lut_y, link, telemetry, faults, trace_out;
  std::optional<std::uint32_t> reference_timeout_ms;
  std::optional<std::uint32_t> baud;
  std::optional<std::uint64_t> seed;
  std::optional<double> encoder_error_deg, time_offset_ms;
  double duration_s = 0;
  bool print_config = false, quiet = false;
  app.add_option("--config", config, "Virtual gimbal config (JSON, see --print-config); flags override it")
      ->check(CLI::ExistingFile);
  app.add_option("--truth-out", truth_out, "Write the true sensor parameters here (calibration JSON, + time_offset_s)");
  app.add_option("--baud", baud, "Gateway baud at power-up (default 1000000)")->check(CLI::Range(1200u, 4000000u));
  app.add_option("--telemetry", telemetry, "Telemetry at power-up: full, reduced or off (default full)")
      ->check(CLI::IsMember({"full", "reduced", "off"}));
  app.add_option("--seed", seed,
                 "Noise seed; without --config also the seed of the true sensor parameters (with a config, its "
                 "\"seed\" picks them)");
  app.add_option("--encoder-error-deg", encoder_error_deg, "Once-per-revolution encoder error of both servos, deg")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--imu-time-offset-ms", time_offset_ms, "IMU time offset tau, ms (sample stamped t taken at t + tau)")
      ->check(CLI::Range(-100.0, 100.0));
  app.add_option("--lut-x", lut_x, "Encoder table loaded into servo X's firmware (.csv or .h)")->check(CLI::ExistingFile);
  app.add_option("--lut-y", lut_y, "Encoder table loaded into servo Y's firmware (.csv or .h)")->check(CLI::ExistingFile);
  app.add_option("--duration-s", duration_s, "Stop after this much simulated time, s (0: until a signal)")
      ->check(CLI::Range(0.0, 1e7));
  app.add_option("--link", link, "Also create a symlink here pointing at the device (removed at exit)");
  app.add_option("--faults", faults,
                 "Faults to play, e.g. \"garbage@2:64,flip@3:2,unplug@5:1.5,reset@9,silent@12:y\" (seconds since "
                 "start). An unplug closes the PTY; with an outage a new PTY comes up after it, its path is printed "
                 "on stdout and --link points at it")
      ->type_name("SPEC");
  app.add_option("--reference-timeout-ms", reference_timeout_ms,
                 "The gateway's reference watchdog at power-up (default 250; 0: off); a host's WatchdogConfig "
                 "changes it")
      ->check(CLI::Range(0u, 0u) | CLI::Range(20u, 10000u));
  app.add_option("--trace-out", trace_out,
                 "Write the true shaft motion and the watchdog state here while serving (CSV, every 5 ms of wall "
                 "time, flushed per line): what the gimbal does, not what the telemetry reports");
  app.add_flag("--print-config", print_config, "Print the effective config as JSON on stdout and exit");
  app.add_flag("-q,--quiet", quiet, "No statistics on stderr at the end");
  app.footer(
      "Examples:\n"
      "  gimbal-sim --link /tmp/gimbal0 --truth-out truth.json &    # serve in the background\n"
      "  until [ -e /tmp/gimbal0 ]; do sleep 0.1; done; gimbal-ctl -d /tmp/gimbal0 status\n"
      "  gimbal-sim > dev.txt &   # the device path is dev.txt's first line once it exists\n"
      "  gimbal-sim --link /tmp/gimbal0 --baud 115200 --telemetry reduced &\n"
      "  gimbal-sim --print-config > sim.json; gimbal-sim --config sim.json --duration-s 60\n\n" +
      cli::exit_codes_help(false, true) +
      "  (a signal is the normal way to end it: 130 after Ctrl-C, 143 after SIGTERM, once the\n"
      "   gimbal stopped cleanly; --duration-s ends with 0)\n");
  if (const int rc = cli::parse(app, argc, argv); rc >= 0) return rc;
  cli::install_signal_flag();

  gimbal::VirtualGimbalOptions o;
  if (!config.empty()) {
    auto loaded = gimbal::VirtualGimbalOptions::from_file(config);
    if (!loaded) return fail(loaded.error());
    o = std::move(*loaded);
    if (seed) o.seed = *seed;
  } else {
    o = gimbal::VirtualGimbalOptions::defaults(seed.value_or(1));
  }
  if (baud) o.baud_bps = *baud;
  if (!telemetry.empty()) o.telemetry = *gimbal::parse_telemetry_mode(telemetry);
  if (encoder_error_deg) {
    const auto keep_noise_x = o.servo_x.encoder.noise_rms_rad, keep_noise_y = o.servo_y.encoder.noise_rms_rad;
    o.servo_x.encoder = imucal::realistic_encoder(*encoder_error_deg, 0.3);
    o.servo_y.encoder = imucal::realistic_encoder(*encoder_error_deg, 1.7);
    o.servo_x.encoder.noise_rms_rad = keep_noise_x;
    o.servo_y.encoder.noise_rms_rad = keep_noise_y;
  }
  if (time_offset_ms) o.imu_time_offset_s = *time_offset_ms * 1e-3;
  if (reference_timeout_ms) o.reference_timeout_ms = *reference_timeout_ms;
  for (auto [path, servo] : {std::pair{&lut_x, &o.servo_x}, std::pair{&lut_y, &o.servo_y}}) {
    if (path->empty()) continue;
    auto lut = load_lut(*path);
    if (!lut) return fail(lut.error());
    servo->firmware_lut = std::move(*lut);
  }
  if (auto e = o.validate()) {
    fmt::print(stderr, "gimbal-sim: {}\n", *e);
    return cli::kUsage;
  }
  if (print_config) {
    fmt::print("{}", o.to_json());
    return cli::kOk;
  }

  gimbal::FaultPlan plan;
  if (!faults.empty()) {
    auto p = gimbal::FaultPlan::parse(faults);
    if (!p) {
      fmt::print(stderr, "gimbal-sim: --faults: {}\n", p.error().message);
      return cli::kUsage;
    }
    plan = std::move(*p);
  }

  gimbal::VirtualGimbal gimbal(o);
  gimbal.schedule_faults(plan);
  if (!truth_out.empty())
    if (auto w = imucal::write_calibration(truth_out, gimbal.truth()); !w) return fail(w.error());

  auto pty = gimbal::Pty::open();
  if (!pty) return fail(pty.error());
  const std::string device = (*pty)->slave_path();
  if (!link.empty() && !point_link(link, device)) return cli::kRuntimeFailure;
  fmt::print("{}\n", device);
  std::fflush(stdout);

  std::unique_ptr<gimbal::ByteStream> served_link = std::make_unique<PtyStream>(std::move(*pty));
  gimbal::FaultInjectingStream* faulty = nullptr;
  if (!plan.link_faults().empty()) {
    // A re-plug: a new PTY (a new /dev/pts/N, as a USB adapter may come back as
    // another ttyUSB), announced on stdout and behind --link.
    auto replug = [&link]() -> std::unique_ptr<gimbal::ByteStream> {
      auto next = gimbal::Pty::open();
      if (!next) return nullptr;
      auto stream = std::make_unique<PtyStream>(std::move(*next));
      if (!link.empty()) point_link(link, stream->path());
      fmt::print("{}\n", stream->path());
      std::fflush(stdout);
      return stream;
    };
    auto injector = std::make_unique<gimbal::FaultInjectingStream>(std::move(served_link), plan.link_faults(), replug);
    faulty = injector.get();
    served_link = std::move(injector);
  }

  std::FILE* trace = nullptr;
  if (!trace_out.empty()) {
    trace = std::fopen(trace_out.c_str(), "w");
    if (!trace) {
      fmt::print(stderr, "gimbal-sim: {}: cannot write: {}\n", trace_out, std::strerror(errno));
      return cli::kRuntimeFailure;
    }
    std::setvbuf(trace, nullptr, _IOLBF, 0);
    fmt::print(trace,
               "# gimbal-sim trace: true shaft motion (deg, deg/s) at the gateway time t (s); last_contact_s: "
               "the last Reference or accepted KeepAlive (-1: none)\n"
               "t_s,x_angle_deg,x_rate_deg_s,y_angle_deg,y_rate_deg_s,references,last_contact_s,watchdog,"
               "watchdog_trips\n");
  }
  double traced_t = -1.0;
  const auto trace_row = [&] {
    if (!trace) return;
    const gimbal::VirtualGimbalMotion m = gimbal.motion();
    if (m.t_s <= traced_t) return;
    traced_t = m.t_s;
    constexpr double kDeg = 180.0 / 3.14159265358979323846;
    fmt::print(trace, "{:.3f},{:.4f},{:.4f},{:.4f},{:.4f},{},{:.3f},{},{}\n", m.t_s, m.x_angle_rad * kDeg,
               m.x_rate_rad_s * kDeg, m.y_angle_rad * kDeg, m.y_rate_rad_s * kDeg, m.references_received,
               m.last_contact_s, gimbal::to_string(m.watchdog), m.watchdog_trips);
  };

  imucal::Result<void> served{};
  std::atomic<bool> done{false};
  std::thread server([&] {
    served = duration_s > 0 ? gimbal.serve_for(*served_link, static_cast<std::int64_t>(duration_s * 1e9))
                            : gimbal.serve(*served_link);
    done = true;
  });
  while (!done.load() && cli::pending_signal() == 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(trace ? 5 : 20));
    trace_row();
  }
  gimbal.stop();
  server.join();
  trace_row();
  if (trace) std::fclose(trace);
  if (!link.empty()) {
    std::error_code ec;
    std::filesystem::remove(link, ec);
  }

  const gimbal::VirtualGimbalStats s = gimbal.stats();
  if (!quiet)
    fmt::print(stderr,
               "gimbal-sim: {:.3f} s simulated, {} ticks ({} late); uplink {} frames, {} bytes, {} frames dropped "
               "(TX buffer), {} bytes lost (nobody reading); downlink {} frames, {} corrupt, {} rejected, {} config "
               "pulses; {} baud, telemetry {}{}\n",
               s.sim_time_s, s.ticks, s.late_ticks, s.frames_sent, s.bytes_sent, s.frames_dropped_tx_buffer,
               s.bytes_lost_link_full, s.commands_received, s.corrupt_frames_received, s.rejected_commands,
               s.config_pulses_seen, s.baud_bps, gimbal::to_string(s.telemetry),
               plan.empty() ? std::string()
                            : fmt::format("; faults played: {} resets, {} silent servos{}", s.gateway_resets,
                                          s.servos_silenced,
                                          faulty ? fmt::format(", {} bytes dropped, {} bits flipped, {} garbage "
                                                               "bytes, {} unplugs, {} replugs",
                                                               faulty->counters().bytes_dropped,
                                                               faulty->counters().bits_flipped,
                                                               faulty->counters().garbage_bytes,
                                                               faulty->counters().unplugs, faulty->counters().replugs)
                                                 : std::string()));
  if (!served) return fail(served.error());
  if (const int sig = cli::pending_signal(); sig != 0) return 128 + sig;
  return cli::kOk;
}
