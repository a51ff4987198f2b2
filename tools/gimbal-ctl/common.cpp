// Settings, device opening and the recorded motion run shared by the subcommands.

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <gimbal/device_uri.hpp>
#include <gimbal/fault_injection.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/zero_store.hpp>
#include <imucal/calibration.hpp>

#include "cli.hpp"
#include "commands.hpp"

#if __has_include(<gimbal/virtual_gimbal.hpp>)
#include <gimbal/virtual_gimbal.hpp>
#define GIMBAL_CTL_HAVE_SIM 1
#else
#define GIMBAL_CTL_HAVE_SIM 0
#endif

namespace gimbal_ctl {

namespace fs = std::filesystem;

void info(const Globals& g, const std::string& text) {
  if (!g.quiet) std::cerr << text << "\n";
}
void debug(const Globals& g, const std::string& text) {
  if (g.verbose > 0 && !g.quiet) std::cerr << text << "\n";
}
void error(const std::string& text) { std::cerr << "gimbal-ctl: " << text << "\n"; }

namespace {

std::string trim(std::string s) {
  const auto a = s.find_first_not_of(" \t\r");
  const auto b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
}

}  // namespace

std::optional<Settings> resolve_settings(const Globals& g, bool need_device, int& exit_code) {
  Settings s;
  exit_code = cli::kRuntimeFailure;
  std::string cfg_device, cfg_zero;
  const fs::path cfg = g.config_path.empty() ? gimbal::default_config_path("gimbal-ctl.conf") : fs::path(g.config_path);
  if (!g.config_path.empty() && !fs::exists(cfg)) {
    error(fmt::format("{}: config file not found", cfg.string()));
    return std::nullopt;
  }
  if (fs::exists(cfg)) {
    std::ifstream in(cfg);
    std::string line;
    for (std::size_t n = 1; std::getline(in, line); ++n) {
      if (const auto h = line.find('#'); h != std::string::npos) line.resize(h);
      line = trim(line);
      if (line.empty()) continue;
      const auto eq = line.find('=');
      if (eq == std::string::npos) {
        error(fmt::format("{}:{}: expected key = value", cfg.string(), n));
        return std::nullopt;
      }
      const std::string key = trim(line.substr(0, eq)), value = trim(line.substr(eq + 1));
      if (key == "device") cfg_device = value;
      else if (key == "zero_file") cfg_zero = value;
      else if (key == "log_dir") s.log_dir = value;
      else if (key == "imu") s.imu = value;
      else if (key == "max_rate_deg_s") {
        char* end = nullptr;
        const double v = std::strtod(value.c_str(), &end);
        if (end == value.c_str() || *end || !(v > 0)) {
          error(fmt::format("{}:{}: max_rate_deg_s: expected a number > 0, got \"{}\"", cfg.string(), n, value));
          return std::nullopt;
        }
        s.limits.max_rate_rad_s = v * gimbal::kDegToRad;
      } else {
        error(fmt::format("{}:{}: unknown key \"{}\" (device, zero_file, log_dir, imu, max_rate_deg_s)", cfg.string(),
                          n, key));
        return std::nullopt;
      }
    }
  }
  if (g.max_rate_deg_s != 360.0) s.limits.max_rate_rad_s = g.max_rate_deg_s * gimbal::kDegToRad;
  if (auto e = s.limits.validate()) {
    error(*e);
    exit_code = cli::kUsage;
    return std::nullopt;
  }
  if (!g.device.empty()) {
    s.device = g.device;
    s.device_source = "--device";
  } else if (const char* env = std::getenv("GIMBAL_DEVICE"); env && *env) {
    s.device = env;
    s.device_source = "GIMBAL_DEVICE";
  } else if (!cfg_device.empty()) {
    s.device = cfg_device;
    s.device_source = "config file " + cfg.string();
  } else if (need_device) {
    error("no device: give --device URI, set GIMBAL_DEVICE, or put `device = URI` in " + cfg.string() +
          " (`gimbal-ctl list` shows what is attached; `--device sim` is the virtual gimbal)");
    exit_code = cli::kUsage;
    return std::nullopt;
  }
  const std::string zero = !g.zero_file.empty() ? g.zero_file : cfg_zero;
  if (zero != "none") {
    s.zero_file = zero.empty() ? gimbal::default_config_path("zero.json") : fs::path(zero);
    if (fs::exists(s.zero_file)) {
      auto z = gimbal::read_zero_file(s.zero_file);
      if (!z) {
        error(z.error().what());
        return std::nullopt;
      }
      s.zero = *z;
    }
  }
  exit_code = cli::kOk;
  return s;
}

struct Connection::Sim {
#if GIMBAL_CTL_HAVE_SIM
  std::unique_ptr<gimbal::VirtualGimbal> gimbal;
  std::mutex m;
  std::unique_ptr<gimbal::ByteStream> replugged;  // the host end of the link after a re-plug
#endif
  ~Sim() {
#if GIMBAL_CTL_HAVE_SIM
    if (gimbal) gimbal->stop();
#endif
  }
};

Connection::Connection() = default;
Connection::~Connection() {
  if (session_) session_->close();
  session_.reset();
  sim_.reset();
}
Connection::Connection(Connection&&) noexcept = default;
Connection& Connection::operator=(Connection&&) noexcept = default;

namespace {

// One attempt at the stream of a serial-like device: locked (flock + the UUCP
// lock file; GIMBAL_LOCK_DIR moves the lock files out of /run/lock).
gimbal::Result<std::unique_ptr<gimbal::ByteStream>> open_stream(const gimbal::DeviceUri& uri) {
  gimbal::DeviceOpenOptions o;
  if (const char* dir = std::getenv("GIMBAL_LOCK_DIR"); dir) o.serial.lock_options.lock_dir = dir;
  o.serial.on_notice = [](const std::string& text) { std::cerr << "gimbal-ctl: note: " << text << "\n"; };
  auto st = gimbal::open_byte_stream(uri, o);
  if (!st) return std::unexpected(st.error());
  return std::move(*st);
}

}  // namespace

gimbal::Result<void> Connection::reconnect(bool after_device_fault, double timeout_s, const std::atomic<int>& cancel) {
  if (session_) session_->close();
  session_.reset();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  auto uri = gimbal::parse_device_uri(uri_text);
  if (!uri) return std::unexpected(uri.error());
  gimbal::Error last{gimbal::Errc::timeout, "the device did not come back", "", 0, 0};
  while (std::chrono::steady_clock::now() < deadline && cancel.load() == 0) {
    std::unique_ptr<gimbal::ByteStream> stream;
    if (uri->kind == gimbal::DeviceKind::sim) {
#if GIMBAL_CTL_HAVE_SIM
      {
        std::lock_guard lock(sim_->m);
        stream = std::move(sim_->replugged);
      }
      if (!stream && after_device_fault) {
        // The link is fine: serve the same gimbal (its state goes on) on a new pipe.
        sim_->gimbal->stop();
        auto pipe = gimbal::make_memory_pipe(gimbal::MemoryPipeOptions{});
        sim_->gimbal->start(std::move(pipe.device));
        stream = std::move(pipe.host);
      }
#endif
    } else {
      auto st = open_stream(*uri);
      if (st) stream = std::move(*st);
      else last = st.error();
    }
    if (stream) {
      auto session = gimbal::Session::connect(std::move(stream), session_options);
      if (session) {
        session_ = std::move(*session);
        return {};
      }
      last = session.error();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return std::unexpected(last);
}

std::optional<Connection> open_connection(const Globals& g, const Settings& s, bool watch_only) {
  using gimbal::DeviceKind;
  auto uri = gimbal::parse_device_uri(s.device);
  if (!uri) {
    error(fmt::format("--device {}: {}", s.device, uri.error().message));
    return std::nullopt;
  }
  gimbal::SessionOptions so;
  so.link_lost_ms = static_cast<std::int64_t>(g.link_lost_ms);
  if (watch_only) so.reference_timeout_ms = std::nullopt;
  else so.reference_timeout_ms = static_cast<std::uint16_t>(g.reference_timeout_ms);
  if (g.telemetry == "auto" && uri->kind == DeviceKind::sim) {
    so.telemetry = gimbal::TelemetryMode::full;
  } else if (g.telemetry == "auto") {
    // By the baud the gateway reports (a bare path names none; a URI's must be the gateway's).
    so.telemetry = std::nullopt;
    so.full_telemetry_min_baud = 500000;
  } else if (g.telemetry == "keep")
    so.telemetry = std::nullopt;
  else
    so.telemetry = gimbal::parse_telemetry_mode(g.telemetry);

  Connection c;
  c.description = gimbal::to_string(*uri);
  c.uri_text = s.device;
  c.session_options = so;
  if (!g.sim_faults.empty() && uri->kind != DeviceKind::sim) {
    error("--sim-faults needs --device sim (gimbal-sim --faults plays them on a PTY)");
    return std::nullopt;
  }
  if (!g.sim_truth_out.empty() && uri->kind != DeviceKind::sim) {
    error("--sim-truth-out needs --device sim (gimbal-sim --truth-out writes the truth of a PTY gimbal)");
    return std::nullopt;
  }
  std::unique_ptr<gimbal::ByteStream> stream;
  switch (uri->kind) {
    case DeviceKind::serial:
    case DeviceKind::ftdi: {
      auto st = open_stream(*uri);
      if (!st) {
        error(st.error().what());
        return std::nullopt;
      }
      stream = std::move(*st);
      break;
    }
    case DeviceKind::socketcan:
      error(fmt::format("{}: the CAN data path is not implemented; gimbal-ctl talks to the gateway over its UART "
                        "(serial:/dev/ttyUSB0, ftdi:SERIAL). `gimbal-ctl list` shows CAN interfaces only.",
                        c.description));
      return std::nullopt;
    case DeviceKind::pty:
      error("pty: start `gimbal-sim`, then pass the slave path it prints (e.g. --device /dev/pts/3@1000000)");
      return std::nullopt;
    case DeviceKind::replay:
      error(fmt::format("{}: replay is not supported by gimbal-ctl", c.description));
      return std::nullopt;
    case DeviceKind::sim: {
#if GIMBAL_CTL_HAVE_SIM
      gimbal::VirtualGimbalOptions vo;
      if (!g.sim_config.empty()) {
        auto loaded = gimbal::VirtualGimbalOptions::from_file(g.sim_config);
        if (!loaded) {
          error(loaded.error().what());
          return std::nullopt;
        }
        vo = *loaded;
      }
      gimbal::FaultPlan plan;
      if (!g.sim_faults.empty()) {
        auto p = gimbal::FaultPlan::parse(g.sim_faults);
        if (!p) {
          error("--sim-faults: " + p.error().message);
          return std::nullopt;
        }
        plan = *p;
      }
      auto pipe = gimbal::make_memory_pipe(gimbal::MemoryPipeOptions{});
      c.sim_ = std::make_unique<Connection::Sim>();
      c.sim_->gimbal = std::make_unique<gimbal::VirtualGimbal>(vo);
      c.sim_->gimbal->schedule_faults(plan);
      // gimbal-sim --truth-out's code path: the same truth, the same writer and format.
      if (!g.sim_truth_out.empty())
        if (auto w = imucal::write_calibration(g.sim_truth_out, c.sim_->gimbal->truth()); !w) {
          error(w.error().what());
          return std::nullopt;
        }
      std::unique_ptr<gimbal::ByteStream> device = std::move(pipe.device);
      if (!plan.link_faults().empty()) {
        Connection::Sim* sim = c.sim_.get();
        device = std::make_unique<gimbal::FaultInjectingStream>(
            std::move(device), plan.link_faults(), [sim]() -> std::unique_ptr<gimbal::ByteStream> {
              auto p = gimbal::make_memory_pipe(gimbal::MemoryPipeOptions{});
              std::lock_guard lock(sim->m);
              sim->replugged = std::move(p.host);
              return std::move(p.device);
            });
      }
      c.sim_->gimbal->start(std::move(device));
      stream = std::move(pipe.host);
      c.description = "sim (in-process virtual gimbal)";
      break;
#else
      error("sim: this build has no virtual gimbal");
      return std::nullopt;
#endif
    }
  }
  debug(g, fmt::format("connecting to {} ({})", c.description, s.device_source));
  auto session = gimbal::Session::connect(std::move(stream), so);
  if (!session) {
    error(fmt::format("{}: {}", c.description, session.error().what()));
    return std::nullopt;
  }
  c.session_ = std::move(*session);
  const auto& gi = c.session_->gateway_info();
  if (uri->kind != DeviceKind::sim && !uri->baud_given) {
    if (gi.baud_bps > 0) {
      c.description += fmt::format("@{}", gi.baud_bps);
    } else {
      info(g, fmt::format("{}: the gateway does not report its baud; kept its telemetry ({}); name the baud in the "
                          "URI (e.g. {}@1000000) to choose",
                          c.description, gimbal::to_string(c.session_->telemetry_mode()), s.device));
    }
  }
  debug(g, fmt::format("gateway firmware {}.{}.{}, protocol {}, {} baud, telemetry {}", gi.firmware_major,
                       gi.firmware_minor, gi.firmware_patch, gi.protocol_version, gi.baud_bps,
                       gimbal::to_string(c.session_->telemetry_mode())));
  return c;
}

std::optional<Connection> open_receiving(const Globals& g, int& exit_code) {
  const auto s = resolve_settings(g, true, exit_code);
  if (!s) return std::nullopt;
  auto conn = open_connection(g, *s, true);
  if (!conn) {
    exit_code = cli::kRuntimeFailure;
    return std::nullopt;
  }
  conn->session().start_receiver();
  return conn;
}

MotionSeen motion_of(const std::vector<gimbal::TelemetrySample>& samples) {
  MotionSeen m;
  for (const auto& t : samples)
    for (auto [axis, sv] : {std::pair{&m.x, &t.x}, std::pair{&m.y, &t.y}}) {
      if (!sv->valid || !std::isfinite(sv->rate_meas_rad_s)) continue;
      const double r = sv->rate_meas_rad_s * gimbal::kRadToDeg;
      axis->mean_rate_deg_s += r;
      axis->max_abs_rate_deg_s = std::max(axis->max_abs_rate_deg_s, std::abs(r));
      ++axis->samples;
    }
  for (auto* axis : {&m.x, &m.y})
    if (axis->samples) axis->mean_rate_deg_s /= static_cast<double>(axis->samples);
  return m;
}

std::string rates_text(const MotionSeen& m) {
  return fmt::format("x {:+.1f} deg/s, y {:+.1f} deg/s", m.x.mean_rate_deg_s, m.y.mean_rate_deg_s);
}

void add_record_flags(CLI::App& app, RecordFlags& f) {
  app.add_option_function<std::string>(
         "--log", [&f](const std::string& v) { f.log = v, f.log_given = true; },
         "record to this CSV (docs/spec/log-format.md); without a value or without the flag: "
         "logs/gimbal_YYYYmmdd_HHMMSS.csv (only the default logs/ folder is created)")
      ->expected(0, 1)
      ->type_name("FILE.csv");
  app.add_flag("--no-log", f.no_log, "do not record");
  app.add_option_function<std::string>(
         "--matlab", [&f](const std::string& v) { f.matlab = v, f.matlab_given = true; },
         "also write a Matlab/Octave script of the run at the end (without a value: beside the CSV, .m); the name "
         "must be a Matlab identifier that shadows no function (run.m, plot.m, ... are refused)")
      ->expected(0, 1)
      ->type_name("FILE.m");
  app.add_flag("--force", f.force, "replace an existing log or Matlab file (refused otherwise)");
  app.add_flag("--no-live-feed", f.no_live_feed, "do not publish the telemetry for `gimbal-ctl monitor --attach`");
  app.add_option("--note", f.note, "free text for the log's `note` metadata");
  app.add_option_function<std::string>(
         "--calibrated", [&f](const std::string& v) { f.calibrated = v, f.calibrated_given = true; },
         "also record the IMU's own calibrated values (its uploaded calibration, float32) as the columns "
         "GYRO_cal_x..z (rad/s) and ACCEL_cal_x..z (m/s^2); without a value: gyr1,acc1. Needs full telemetry")
      ->expected(0, 1)
      ->type_name("GYRO,ACCEL");
}

namespace {

// "gyr1,acc1" (also for ""); nullopt for other names.
std::optional<gimbal::ImuOutputConfig> parse_calibrated_output(const std::string& text) {
  const std::string v = text.empty() ? "gyr1,acc1" : text;
  const auto comma = v.find(',');
  if (comma == std::string::npos) return std::nullopt;
  const std::string g = v.substr(0, comma), a = v.substr(comma + 1);
  gimbal::ImuOutputConfig c;
  c.calibrated = true;
  if (g == "gyr1")
    c.gyro_sensor = gimbal::kImuSensorGyr1;
  else if (g == "gyr2")
    c.gyro_sensor = gimbal::kImuSensorGyr2;
  else
    return std::nullopt;
  if (a == "acc1")
    c.accel_sensor = gimbal::kImuSensorAcc1;
  else if (a == "acc2")
    c.accel_sensor = gimbal::kImuSensorAcc2;
  else
    return std::nullopt;
  return c;
}

}  // namespace

namespace {

std::string link_text(const gimbal::LinkHealth& h) {
  return fmt::format("link {} {:.0f} frames/s, {} corrupt, {} dropped", h.up ? "up" : "DOWN", h.frames_per_s,
                     h.decoder.corrupt, h.decoder.dropped);
}

// The counters of a run's sessions (one more after each reconnect), added up.
struct LinkTotals {
  std::uint64_t good = 0, corrupt = 0, dropped = 0, discarded = 0;
  std::uint64_t samples = 0, unpaired = 0, imu = 0;
  std::uint64_t hangups = 0, timeouts = 0, resets = 0, silences = 0;
};

LinkTotals add_up(const std::vector<gimbal::LinkHealth>& sessions) {
  LinkTotals t;
  for (const auto& h : sessions) {
    t.good += h.decoder.good;
    t.corrupt += h.decoder.corrupt;
    t.dropped += h.decoder.dropped;
    t.discarded += h.decoder.bytes_discarded;
    t.samples += h.assembler.samples;
    t.unpaired += h.assembler.unpaired_y;
    t.imu += h.assembler.imu_samples;
    t.hangups += h.faults.hangups;
    t.timeouts += h.faults.telemetry_timeouts;
    t.resets += h.faults.gateway_resets;
    t.silences += h.faults.servo_silences;
  }
  return t;
}

std::string fault_summary(const LinkTotals& t, std::uint64_t reconnects) {
  return fmt::format("faults: {} corrupt frames, {} frames dropped, {} bytes discarded, {} hangups, {} telemetry "
                     "timeouts, {} gateway resets, {} servo silences; {} reconnects",
                     t.corrupt, t.dropped, t.discarded, t.hangups, t.timeouts, t.resets, t.silences, reconnects);
}

}  // namespace

int run_motion(const Globals& g, const Settings& s, const RecordFlags& rec, const MotionJob& job) {
  // The recording's names are checked before anything moves.
  std::optional<gimbal::RecorderOptions> ro;
  const auto now = std::chrono::system_clock::now();
  if (!rec.no_log) {
    ro.emplace();
    ro->csv_path = rec.log.empty() ? gimbal::dated_log_path(s.log_dir, ".csv", now) : fs::path(rec.log);
    ro->create_directory = rec.log.empty() && s.log_dir == Settings{}.log_dir;
    if (rec.matlab_given) ro->matlab_path = rec.matlab.empty() ? fs::path(ro->csv_path).replace_extension(".m") : fs::path(rec.matlab);
    ro->overwrite = rec.force;
    if (ro->matlab_path)
      if (auto problem = gimbal::matlab_name_problem(*ro->matlab_path)) {
        error(fmt::format("--matlab {}: {}", ro->matlab_path->string(), *problem));
        return cli::kUsage;
      }
    if (auto ok = gimbal::check_recording_paths(*ro); !ok) {
      error(ok.error().what());
      return cli::kRuntimeFailure;
    }
  } else if (rec.matlab_given) {
    error("--matlab needs a recording (drop --no-log)");
    return cli::kUsage;
  }
  std::optional<gimbal::ImuOutputConfig> calibrated;
  if (rec.calibrated_given) {
    calibrated = parse_calibrated_output(rec.calibrated);
    if (!calibrated) {
      error(fmt::format("--calibrated {}: give GYRO,ACCEL with GYRO gyr1 or gyr2 and ACCEL acc1 or acc2",
                        rec.calibrated));
      return cli::kUsage;
    }
    if (rec.no_log) {
      error("--calibrated needs a recording (drop --no-log)");
      return cli::kUsage;
    }
  }
  auto conn = open_connection(g, s);
  if (!conn) return cli::kRuntimeFailure;
  if (const int sig = cli::pending_signal()) return 128 + sig;
  if (calibrated) {
    // Before anything moves: the IMU must hold a valid calibration and stream it.
    auto st = conn->session().set_imu_output(*calibrated);
    if (!st) {
      error(fmt::format("--calibrated: {}", st.error().what()));
      return cli::kRuntimeFailure;
    }
    const auto names = gimbal::calibrated_columns(*calibrated);
    std::string problem;
    switch (st->state) {
      case gimbal::ImuOutputState::streaming:
        break;
      case gimbal::ImuOutputState::no_calibration:
        problem = "the IMU holds no calibration (gimbal-ctl upload CAL.json)";
        break;
      case gimbal::ImuOutputState::invalid_calibration:
        problem =
            fmt::format("the IMU's stored calibration (CRC 0x{:04X}) fails its check: upload it again", st->blob_crc16);
        break;
      case gimbal::ImuOutputState::not_full_telemetry:
        problem = "calibrated values come in full telemetry only (500 kbaud or more; --telemetry full)";
        break;
      case gimbal::ImuOutputState::off:
        problem = "the IMU did not switch its calibrated output on";
        break;
    }
    if (problem.empty() && st->gyro_sensor != calibrated->gyro_sensor)
      problem = fmt::format("the IMU's calibration has no {}", names[0].substr(0, 4));
    if (problem.empty() && st->accel_sensor != calibrated->accel_sensor)
      problem = fmt::format("the IMU's calibration has no {}", names[3].substr(0, 4));
    if (!problem.empty()) {
      (void)conn->session().set_imu_output(gimbal::ImuOutputConfig{});  // leave it as it was
      error("--calibrated: " + problem);
      return cli::kRuntimeFailure;
    }
    debug(g, fmt::format("IMU calibrated output on (calibration CRC 0x{:04X})", st->blob_crc16));
  }

  // Declared before the recorder, whose drain thread publishes on it: destroyed after it.
  const std::unique_ptr<gimbal::LiveFeed> feed = rec.no_live_feed ? nullptr : open_live_feed(g, s, *conn, job);
  std::unique_ptr<gimbal::Recorder> recorder;
  if (ro) {
    ro->device = conn->description;
    ro->profile = job.profile_meta;
    ro->imu = s.imu;
    ro->note = rec.note;
    ro->zero = s.zero;
    ro->created = gimbal::iso8601_utc(now);
    ro->set_telemetry(conn->session().telemetry_mode());
    ro->calibrated = calibrated;
    auto r = gimbal::Recorder::open(*ro);
    if (!r) {
      error(r.error().what());
      return cli::kRuntimeFailure;
    }
    recorder = std::move(*r);
  }

  gimbal::ControlOptions co;
  co.limits = s.limits;
  co.zero = s.zero;
  co.realtime_priority = g.rt_priority;

  const bool tty = isatty(STDERR_FILENO) != 0;
  const std::int64_t progress_every = tty ? 250 : 1250;
  info(g, fmt::format("{} on {}{}", job.what, conn->description,
                      job.total_s > 0 ? fmt::format(", {:.1f} s", job.total_s) : std::string(", until Ctrl-C")));
  // Ticks done in earlier sessions: after a reconnect the job goes on where it stopped.
  std::int64_t tick_offset = 0;
  std::vector<gimbal::LinkHealth> healths;
  std::uint64_t reconnects = 0;
  gimbal::RunSummary run;
  gimbal::TickStats timing_total;
  int code = cli::kOk;
  std::string stop_text;
  for (;;) {
    gimbal::Session& session = conn->session();
    session.start_receiver();
    if (recorder) recorder->start(session, feed.get());
    else if (feed) feed->start(session);
    gimbal::Controller controller(session, co);
    // The tick latencies since the last progress line: its p99 says whether the loop keeps up now.
    std::vector<std::int64_t> window;
    window.reserve(static_cast<std::size_t>(progress_every));
    auto observer = [&](const gimbal::TickInfo& t, const gimbal::GimbalCommand&) {
      const std::int64_t tick = t.tick + tick_offset;
      if (g.quiet) return;
      if (window.size() < static_cast<std::size_t>(progress_every)) window.push_back(t.latency_ns);
      if (tick % progress_every != 0 || tick == 0) return;
      const std::string total = job.total_s > 0 ? fmt::format(" / {:6.1f}", job.total_s) : std::string();
      const std::string row = job.row_text ? " " + job.row_text(tick) : std::string();
      double p99_ms = 0;
      if (!window.empty()) {
        const auto k = window.begin() + static_cast<std::ptrdiff_t>((window.size() - 1) * 99 / 100);
        std::nth_element(window.begin(), k, window.end());
        p99_ms = static_cast<double>(*k) * 1e-6;
        window.clear();
      }
      std::cerr << fmt::format("{}[{:6.1f}{} s]{} | {} | tick p99 {:.3f} ms", tty ? "\r" : "",
                               static_cast<double>(tick) / co.tick_rate_hz, total, row, link_text(session.health()),
                               p99_ms)
                << (tty ? "\x1b[K" : "\n") << std::flush;
    };
    const gimbal::CommandSource source = [&](const gimbal::TickInfo& t) {
      gimbal::TickInfo shifted = t;
      shifted.tick += tick_offset;
      shifted.t_s = static_cast<double>(shifted.tick) / co.tick_rate_hz;
      return job.source(shifted);
    };
    run = controller.run(source, &cli::signal_flag(), observer);
    if (tty && !g.quiet) std::cerr << "\n";
    timing_total.ticks += run.timing.ticks;
    timing_total.late_ticks += run.timing.late_ticks;
    timing_total.p50_ms = std::max(timing_total.p50_ms, run.timing.p50_ms);
    timing_total.p99_ms = std::max(timing_total.p99_ms, run.timing.p99_ms);
    timing_total.max_ms = std::max(timing_total.max_ms, run.timing.max_ms);
    tick_offset += static_cast<std::int64_t>(run.timing.ticks);
    healths.push_back(session.health());
    gimbal::Result<void> stopped = recorder ? recorder->stop() : gimbal::Result<void>{};
    if (!recorder && feed) feed->stop();
    if (!stopped) {
      error(stopped.error().what());
      code = cli::kRuntimeFailure;
    }

    const bool fault = run.reason == gimbal::StopReason::link_lost || run.reason == gimbal::StopReason::device_fault;
    if (fault) {
      const bool device = run.reason == gimbal::StopReason::device_fault;
      const std::string what = device ? "DEVICE FAULT: " + run.message : "LINK LOST: " + run.message;
      error(fmt::format("{} (at t = {:.2f} s of the job); {}", what, static_cast<double>(tick_offset) / co.tick_rate_hz,
                        run.safe_stop_done ? "servos stopped (rate 0, then hold)" : "stop sent (rate 0)"));
      if (recorder) (void)recorder->mark("fault", fmt::format("{}: {}", gimbal::to_string(run.reason), run.message));
      if (g.reconnect && reconnects < static_cast<std::uint64_t>(g.max_reconnects) && cli::pending_signal() == 0) {
        info(g, fmt::format("reconnecting to {} (up to {:g} s)...", conn->description, g.reconnect_timeout_s));
        auto back = conn->reconnect(device, g.reconnect_timeout_s, cli::signal_flag());
        if (back) {
          ++reconnects;
          info(g, fmt::format("reconnected; the job goes on at t = {:.2f} s", static_cast<double>(tick_offset) / co.tick_rate_hz));
          if (recorder) recorder->begin_gap(fmt::format("reconnected after {}: {}", gimbal::to_string(run.reason), run.message));
          continue;
        }
        error(fmt::format("reconnect failed: {}", back.error().what()));
      }
      code = device ? kExitDeviceFault : kExitLinkLost;
      stop_text.clear();
      break;
    }
    switch (run.reason) {
      case gimbal::StopReason::finished:
        stop_text = job.limit_is_time ? "time limit reached" : "finished";
        break;
      case gimbal::StopReason::time_limit: stop_text = "time limit reached"; break;
      case gimbal::StopReason::cancelled:
        code = 128 + cli::pending_signal();
        stop_text = fmt::format("interrupted by signal {}; servos stopped (rate 0, then hold)", cli::pending_signal());
        break;
      case gimbal::StopReason::limit:
        code = cli::kRuntimeFailure;
        stop_text = "refused a command over the limits: " + run.message;
        error(stop_text);
        stop_text.clear();
        break;
      default: break;
    }
    break;
  }
  if (!stop_text.empty()) info(g, stop_text);
  info(g, fmt::format("ticks: {} sent, {} late (> 1 ms), latency p50 {:.3f} ms, p99 {:.3f} ms, max {:.3f} ms ({})",
                      timing_total.ticks, timing_total.late_ticks, timing_total.p50_ms, timing_total.p99_ms,
                      timing_total.max_ms, run.realtime ? fmt::format("SCHED_FIFO {}", g.rt_priority) : "normal scheduling"));
  const LinkTotals totals = add_up(healths);
  info(g, fmt::format("link: {} frames, {} corrupt, {} dropped, {} servo ticks, {} without servo Y, {} IMU samples",
                      totals.good, totals.corrupt, totals.dropped, totals.samples, totals.unpaired, totals.imu));
  // Always said when anything went wrong, even with -q.
  const std::string faults = fault_summary(totals, reconnects);
  if (code == kExitLinkLost || code == kExitDeviceFault || reconnects > 0 || totals.corrupt > 0 || totals.dropped > 0)
    std::cerr << faults << "\n";
  else
    info(g, faults);
  // The IMU's calibrated output back off (it keeps the setting otherwise); best effort.
  if (calibrated && code == cli::kOk) (void)conn->session().set_imu_output(gimbal::ImuOutputConfig{});
  if (recorder) {
    (void)recorder->mark("stop", std::string(gimbal::to_string(run.reason)));
    auto sum = recorder->close();
    if (!sum) {
      error(sum.error().what());
      if (code == cli::kOk) code = cli::kRuntimeFailure;
    } else {
      // Always said, even with -q: it is what the run produced.
      std::cerr << sum->brief() << (sum->gaps > 0 ? fmt::format(", {} gaps marked", sum->gaps) : "") << "\n";
      std::cout << sum->csv_path.string() << "\n";
    }
  }
  return code;
}

}  // namespace gimbal_ctl
