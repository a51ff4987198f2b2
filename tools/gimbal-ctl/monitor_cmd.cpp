// gimbal-ctl monitor: a live terminal view like the seed's RX tab. Plain ANSI
// escapes (no curses): a strip chart of the servo angles or rates as wide as the
// terminal, the IMU's numbers (with --calibration also in SI) and the link
// statistics, redrawn at 10 Hz; `q` quits, `r` toggles the chart. From the device
// itself, or with --attach from the live feed of a running `run` or `manual`.

#include <poll.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gimbal/live_feed.hpp>
#include <imucal/corrector.hpp>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

namespace {

// Raw, unechoed stdin while the view is up; restored on every way out.
class RawTerminal {
 public:
  RawTerminal() {
    if (tty_in_ && tcgetattr(STDIN_FILENO, &saved_) == 0) {
      termios raw = saved_;
      raw.c_lflag &= static_cast<tcflag_t>(~(ICANON | ECHO));
      raw.c_cc[VMIN] = 0;
      raw.c_cc[VTIME] = 0;
      active_ = tcsetattr(STDIN_FILENO, TCSANOW, &raw) == 0;
    }
    std::cout << "\x1b[?1049h\x1b[?25l" << std::flush;  // alternate screen, hide cursor
  }
  ~RawTerminal() {
    std::cout << "\x1b[?25h\x1b[?1049l" << std::flush;
    if (active_) tcsetattr(STDIN_FILENO, TCSANOW, &saved_);
  }
  RawTerminal(const RawTerminal&) = delete;
  RawTerminal& operator=(const RawTerminal&) = delete;

  // Waits up to timeout_ms for a key or for `fd` (-1: none) to be readable; the key
  // pressed, or 0. stdin that is no terminal (a pipe, /dev/null) is not read: it
  // would be readable forever and spin the loop.
  char wait(int timeout_ms, int fd) const {
    pollfd p[2]{};
    nfds_t n = 0;
    if (fd >= 0) p[n++] = {fd, POLLIN, 0};
    const nfds_t key_at = n;
    if (tty_in_) p[n++] = {STDIN_FILENO, POLLIN, 0};
    if (::poll(p, n, timeout_ms) > 0 && tty_in_ && (p[key_at].revents & POLLIN)) {
      char c = 0;
      if (read(STDIN_FILENO, &c, 1) == 1) return c;
    }
    return 0;
  }

 private:
  bool tty_in_ = isatty(STDIN_FILENO) != 0;
  termios saved_{};
  bool active_ = false;
};

// Columns of the terminal on stdout: TIOCGWINSZ, else $COLUMNS, else 80.
int terminal_columns() {
  winsize ws{};
  if (ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0) return ws.ws_col;
  if (const char* c = std::getenv("COLUMNS")) {
    const int n = std::atoi(c);
    if (n > 0) return n;
  }
  return 80;
}

struct Point {
  double t, x_angle, y_angle, x_rate, y_rate;
};

constexpr int kLabelColumns = 9;  // "%7.1f |"

std::string chart(const std::deque<Point>& hist, bool rates, int width, int height) {
  std::vector<std::string> grid(static_cast<std::size_t>(height), std::string(static_cast<std::size_t>(width), ' '));
  double lo = -180, hi = 180;
  if (rates) {
    double m = 10;
    for (const auto& p : hist) m = std::max({m, std::abs(p.x_rate), std::abs(p.y_rate)});
    lo = -m * 1.1;
    hi = m * 1.1;
  }
  const double span_s = 10.0;
  const double t_end = hist.empty() ? 0 : hist.back().t;
  auto plot = [&](double t, double v, char c) {
    if (!std::isfinite(v)) return;
    const int col = static_cast<int>((t - (t_end - span_s)) / span_s * (width - 1));
    const int row = static_cast<int>(std::lround((hi - v) / (hi - lo) * (height - 1)));
    if (col >= 0 && col < width && row >= 0 && row < height) {
      char& cell = grid[static_cast<std::size_t>(row)][static_cast<std::size_t>(col)];
      cell = (cell == ' ' || cell == c) ? c : '*';
    }
  };
  for (const auto& p : hist) {
    plot(p.t, rates ? p.x_rate : std::remainder(p.x_angle, 360.0), 'x');
    plot(p.t, rates ? p.y_rate : std::remainder(p.y_angle, 360.0), 'y');
  }
  std::string out;
  for (int r = 0; r < height; ++r) {
    const double v = hi - (hi - lo) * r / (height - 1);
    const bool label = r == 0 || r == height - 1 || r == height / 2;
    out += (label ? fmt::format("{:>7.1f} |", v) : std::string("        |")) + grid[static_cast<std::size_t>(r)] + "\x1b[K\n";
  }
  out += fmt::format("        +{}\x1b[K\n", std::string(static_cast<std::size_t>(width), '-'));
  out += fmt::format("         -10 s{:>{}}\x1b[K\n", "now", std::max(3, width - 5));
  return out;
}

std::string vec(const gimbal::Vec3Lsb& v) { return fmt::format("{:>7} {:>7} {:>7}", v[0], v[1], v[2]); }

// The IMU block: raw counts, and with a calibration the SI values beside them.
std::string imu_block(const gimbal::ImuSampleSi& m, const imucal::ImuCorrector* cal) {
  struct Row {
    const char* name;
    const char* chip;
    const gimbal::Vec3Lsb* raw;
  };
  const Row rows[] = {{"acc1", "MPU-6050 ", &m.acc1_lsb},
                      {"acc2", "LIS331DLH", &m.acc2_lsb},
                      {"gyr1", "L3G4200D ", &m.gyr1_lsb},
                      {"gyr2", "MPU-6050 ", &m.gyr2_lsb},
                      {"comp", "HMC5883L ", &m.comp_lsb}};
  std::string s = fmt::format("IMU sample {:>5}   raw counts: x       y       z{}\x1b[K\n", m.data_index,
                              cal ? "       calibrated (SI, frame S):    x          y          z     |v|" : "");
  for (const Row& r : rows) {
    s += fmt::format("  {} {}      {}", r.name, r.chip, vec(*r.raw));
    const auto slot = imucal::ImuCorrector::slot(r.name);  // the rows name known sensors
    if (cal && slot && cal->has(*slot)) {
      const Eigen::Vector3d raw((*r.raw)[0], (*r.raw)[1], (*r.raw)[2]);
      const Eigen::Vector3d v = cal->apply(*slot, raw);
      s += fmt::format("      {:>10.4f} {:>10.4f} {:>10.4f} {:>9.4f} {}", v[0], v[1], v[2], v.norm(), cal->unit(*slot));
    }
    s += "\x1b[K\n";
  }
  s += fmt::format("  temp L3G {:.1f} C  MPU {:.2f} C   p {:.0f} Pa ({:.1f} C)  diff {:.1f} Pa\x1b[K\n",
                   m.temp_l3g4200d_c, m.temp_mpu6050_c, m.abs_p_pa, m.abs_p_temp_c, m.diff_p_pa);
  return s;
}

std::string servo_lines(const gimbal::TelemetrySample& l) {
  std::string s;
  for (auto [name, sv] : {std::pair{"servo X", &l.x}, std::pair{"servo Y", &l.y}})
    s += fmt::format("{}  {:>5}  angle {:8.2f} deg  rate {:8.2f} deg/s  I {:6.3f} A  pwm {:5.2f}\x1b[K\n", name,
                     gimbal::to_string(sv->mode), sv->angle_meas_rad * gimbal::kRadToDeg,
                     sv->rate_meas_rad_s * gimbal::kRadToDeg, sv->current_a, sv->pwm_duty);
  return s;
}

// What the view shows, from either source.
struct View {
  std::deque<Point> hist;
  std::optional<gimbal::TelemetrySample> latest;
  double t0 = NAN, last_t = -1;

  void add(const gimbal::TelemetrySample& b) {
    latest = b;
    if (std::isnan(t0)) t0 = b.t_device_s;
    const double t = b.t_device_s - t0;
    if (t - last_t < 0.04) return;  // 25 points per second are enough for the chart
    last_t = t;
    hist.push_back({t, b.x.angle_meas_rad * gimbal::kRadToDeg, b.y.angle_meas_rad * gimbal::kRadToDeg,
                    b.x.rate_meas_rad_s * gimbal::kRadToDeg, b.y.rate_meas_rad_s * gimbal::kRadToDeg});
    while (!hist.empty() && hist.back().t - hist.front().t > 10.0) hist.pop_front();
  }

  std::string draw(const std::string& title, const std::string& link, bool rates,
                   const imucal::ImuCorrector* cal) const {
    const int width = std::max(20, terminal_columns() - kLabelColumns - 1);
    std::string screen = "\x1b[H";
    screen += fmt::format("gimbal-ctl monitor  {}    [q] quit  [r] {}\x1b[K\n", title, rates ? "show angles" : "show rates");
    screen += link + "\x1b[K\n";
    screen += latest ? servo_lines(*latest) : std::string("waiting for telemetry...\x1b[K\n\x1b[K\n");
    screen += fmt::format("{} [{}]   x: servo X   y: servo Y\x1b[K\n", rates ? "rates" : "angles", rates ? "deg/s" : "deg");
    screen += chart(hist, rates, width, 11);
    if (latest && latest->imu.valid) screen += imu_block(latest->imu, cal);
    screen += "\x1b[J";
    return screen;
  }
};

// The feed to attach to: DEVICE (or -d), else the only one running.
gimbal::Result<std::string> feed_to_attach(const std::string& device) {
  const auto feeds = gimbal::list_live_feeds();
  auto listing = [&] {
    std::string s;
    for (const auto& f : feeds) s += (s.empty() ? "" : ", ") + f.substr(gimbal::kLiveFeedPrefix.size());
    return s;
  };
  if (device.empty()) {
    if (feeds.size() == 1) return feeds.front();
    if (feeds.empty())
      return imucal::fail(imucal::Errc::unavailable,
                          "no live feed: no `gimbal-ctl run` or `manual` is running on this machine");
    return imucal::fail(imucal::Errc::invalid_data,
                        fmt::format("{} live feeds ({}); name the device: monitor --attach DEVICE", feeds.size(), listing()));
  }
  if (device == "sim") {  // the in-process sims are told apart by their pid
    std::vector<std::string> sims;
    for (const auto& f : feeds)
      if (f.starts_with(std::string(gimbal::kLiveFeedPrefix) + "sim:")) sims.push_back(f);
    if (sims.size() == 1) return sims.front();
    if (sims.empty()) return imucal::fail(imucal::Errc::unavailable, "no live feed of a `-d sim` job is running");
    return imucal::fail(imucal::Errc::invalid_data,
                        fmt::format("{} `-d sim` jobs run; name one: monitor --attach sim:PID ({})", sims.size(), listing()));
  }
  if (device.starts_with("sim:")) return std::string(gimbal::kLiveFeedPrefix) + device;
  auto name = gimbal::live_feed_name(device);
  if (!name) return name;
  if (std::find(feeds.begin(), feeds.end(), *name) == feeds.end())
    return imucal::fail(imucal::Errc::unavailable,
                        fmt::format("no live feed of {}: nothing runs on it now{}", device,
                                    feeds.empty() ? std::string() : "\nlive feeds running now: " + listing()));
  return name;
}

}  // namespace

std::unique_ptr<gimbal::LiveFeed> open_live_feed(const Globals& g, const Settings& s, Connection& c,
                                                 const MotionJob& job) {
  auto name = gimbal::live_feed_name(s.device, static_cast<int>(::getpid()));
  if (!name) {
    info(g, fmt::format("no live feed: {}", name.error().message));
    return nullptr;
  }
  gimbal::LiveFeedOptions o;
  o.name = *name;
  o.hello.device = c.description;
  o.hello.job = job.what;
  o.hello.telemetry = c.session().telemetry_mode();
  o.hello.rate_hz = c.session().telemetry_mode() == gimbal::TelemetryMode::reduced ? 125.0 : 250.0;
  o.hello.pid = ::getpid();
  auto feed = gimbal::LiveFeed::open(o);
  if (!feed) {
    info(g, fmt::format("no live feed: {}", feed.error().what()));
    return nullptr;
  }
  debug(g, fmt::format("live feed @{} (gimbal-ctl monitor --attach)", *name));
  return std::move(*feed);
}

Command add_monitor_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("monitor", "live view: servo strip chart, IMU numbers, link statistics; q quits");
  static double duration_s = 0;
  static std::string attach, calibration;
  static bool attach_given = false;
  app->add_option("--duration-s", duration_s, "quit after this long (default: on q or Ctrl-C)")->check(CLI::NonNegativeNumber);
  app->add_option_function<std::string>(
         "--attach", [](const std::string& v) { attach = v, attach_given = true; },
         "watch the job that `run` or `manual` drives on DEVICE (default: -d, else the only one running) through its "
         "live feed, without opening the device")
      ->expected(0, 1)
      ->type_name("DEVICE");
  app->add_option("--calibration", calibration, "show the IMU also calibrated, in SI (a calibration JSON of imucal-fit)")
      ->check(CLI::ExistingFile)
      ->type_name("CAL.json");
  app->footer(
      "Keys: q quit, r switch the chart between angles and rates.\n"
      "With --attach, at the end stderr says how many samples arrived and how many the feed could not deliver.\n"
      "\nExamples:\n  gimbal-ctl -d sim monitor\n  gimbal-ctl monitor --attach /dev/ttyUSB0 --calibration cal.json\n");
  return {app, [&g]() -> int {
            std::optional<imucal::ImuCorrector> cal;
            if (!calibration.empty()) {
              auto c = imucal::ImuCorrector::load(calibration);
              if (!c) {
                error(c.error().what());
                return cli::kRuntimeFailure;
              }
              cal = std::move(*c);
            }
            const imucal::ImuCorrector* calp = cal ? &*cal : nullptr;
            const auto t_start = std::chrono::steady_clock::now();
            auto expired = [&] {
              return duration_s > 0 && std::chrono::steady_clock::now() - t_start > std::chrono::duration<double>(duration_s);
            };
            bool rates = false;
            View view;

            if (attach_given) {
              auto name = feed_to_attach(!attach.empty() ? attach : g.device);
              if (!name) {
                error(name.error().what());
                return cli::kRuntimeFailure;
              }
              auto reader = gimbal::LiveFeedReader::connect(*name);
              if (!reader) {
                error(reader.error().what());
                return cli::kRuntimeFailure;
              }
              gimbal::LiveHello hello;
              std::optional<gimbal::LiveStatus> status;
              std::uint64_t received = 0, gap_samples = 0, messages = 0;
              std::optional<std::uint64_t> first_seq, next_seq;
              std::string ended;
              int code = cli::kOk;
              {
                RawTerminal term;
                auto last_draw = std::chrono::steady_clock::now() - std::chrono::seconds(1);
                for (;;) {
                  const char k = term.wait(100, (*reader)->fd());
                  if (k == 'q' || k == 'Q' || cli::pending_signal() || expired()) break;
                  if (k == 'r' || k == 'R') rates = !rates;
                  bool stop = false;
                  for (;;) {
                    auto m = (*reader)->next(0);
                    if (!m) {
                      ended = m.error().message;
                      if (m.error().code != imucal::Errc::link_lost) code = cli::kRuntimeFailure;
                      stop = true;
                      break;
                    }
                    if (!*m) break;
                    ++messages;
                    if (auto* h = std::get_if<gimbal::LiveHello>(&**m)) hello = *h;
                    else if (auto* st = std::get_if<gimbal::LiveStatus>(&**m)) status = *st;
                    else {
                      auto& s = std::get<gimbal::LiveSamples>(**m);
                      if (!first_seq) first_seq = s.first_seq;
                      if (next_seq && s.first_seq > *next_seq) gap_samples += s.first_seq - *next_seq;
                      next_seq = s.first_seq + s.samples.size();
                      received += s.samples.size();
                      for (const auto& x : s.samples) view.add(x);
                    }
                  }
                  const auto now = std::chrono::steady_clock::now();
                  if (stop || now - last_draw >= std::chrono::milliseconds(100)) {
                    last_draw = now;
                    std::string link = "waiting for the feed's status...";
                    if (status)
                      link = fmt::format("link {}  {:.0f} frames/s  {} corrupt  {} dropped   job t {:.1f} s   feed: {} "
                                         "samples, {} not delivered to this view",
                                         status->link_up ? "up" : "DOWN", status->frames_per_s, status->corrupt,
                                         status->dropped, status->job_t_s, received, status->missed_samples);
                    std::cout << view.draw(fmt::format("attached to {} (pid {}): {}", hello.device, hello.pid, hello.job),
                                           link, rates, calp)
                              << std::flush;
                  }
                  if (stop) break;
                }
              }
              const std::uint64_t missed = status ? status->missed_samples : 0;
              const std::string seqs =
                  first_seq && next_seq ? fmt::format(" (feed seq {}..{})", *first_seq, *next_seq - 1) : std::string();
              std::cerr << fmt::format("monitor: {} samples{} from @{} in {} messages; {} missed (feed sequence gaps {}, "
                                       "not delivered {}){}\n",
                                       received, seqs, *name, messages, std::max(gap_samples, missed), gap_samples,
                                       missed, ended.empty() ? "" : "; " + ended);
              if (const int sig = cli::pending_signal()) return 128 + sig;
              return code;
            }

            int code = 0;
            auto conn = open_receiving(g, code);
            if (!conn) return code;
            auto& session = conn->session();
            std::vector<gimbal::TelemetrySample> batch;
            RawTerminal term;
            for (;;) {
              const char k = term.wait(100, -1);
              if (k == 'q' || k == 'Q' || cli::pending_signal() || expired()) break;
              if (k == 'r' || k == 'R') rates = !rates;
              batch.clear();
              session.take_samples(batch);
              for (const auto& b : batch) view.add(b);
              const auto h = session.health();
              const std::string link =
                  fmt::format("link {}  {:.0f} frames/s  {} corrupt  {} dropped  servo {:.1f}/s  IMU {:.1f}/s{}",
                              h.up ? "up" : "DOWN", h.frames_per_s, h.decoder.corrupt, h.decoder.dropped,
                              h.samples_per_s, h.imu_samples_per_s, h.up ? "" : "  (" + h.down_reason + ")");
              std::cout << view.draw(conn->description, link, rates, calp) << std::flush;
            }
            if (const int sig = cli::pending_signal()) return 128 + sig;
            return cli::kOk;
          }};
}

}  // namespace gimbal_ctl
