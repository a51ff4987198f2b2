// gimbal-ctl monitor: a live terminal view like the seed's RX tab. Plain ANSI
// escapes (no curses): a strip chart of the servo angles or rates, the IMU's
// numbers and the link statistics, redrawn at 10 Hz; `q` quits, `r` toggles the chart.

#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <iostream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

namespace {

// Raw, unechoed stdin while the view is up; restored on every way out.
class RawTerminal {
 public:
  RawTerminal() {
    if (isatty(STDIN_FILENO) && tcgetattr(STDIN_FILENO, &saved_) == 0) {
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

  // A key pressed within timeout_ms, or 0.
  static char key(int timeout_ms) {
    pollfd p{STDIN_FILENO, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN)) {
      char c = 0;
      if (read(STDIN_FILENO, &c, 1) == 1) return c;
    }
    return 0;
  }

 private:
  termios saved_{};
  bool active_ = false;
};

struct Point {
  double t, x_angle, y_angle, x_rate, y_rate;
};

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
  out += fmt::format("         -10 s{:>{}}\x1b[K\n", "now", width - 5);
  return out;
}

std::string vec(const gimbal::Vec3Lsb& v) { return fmt::format("{:>7} {:>7} {:>7}", v[0], v[1], v[2]); }

}  // namespace

Command add_monitor_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("monitor", "live view: servo strip chart, IMU numbers, link statistics; q quits");
  static double duration_s = 0;
  app->add_option("--duration-s", duration_s, "quit after this long (default: on q or Ctrl-C)")->check(CLI::NonNegativeNumber);
  app->footer("Keys: q quit, r switch the chart between angles and rates.\n\nExamples:\n  gimbal-ctl -d sim monitor\n");
  return {app, [&g]() -> int {
            int code = 0;
            auto conn = open_receiving(g, code);
            if (!conn) return code;
            auto& session = conn->session();
            std::deque<Point> hist;
            std::vector<gimbal::TelemetrySample> batch;
            bool rates = false;
            const auto t_start = std::chrono::steady_clock::now();
            double t0 = NAN, last_t = -1;
            RawTerminal term;
            for (;;) {
              const char k = RawTerminal::key(100);
              if (k == 'q' || k == 'Q' || cli::pending_signal()) break;
              if (k == 'r' || k == 'R') rates = !rates;
              if (duration_s > 0 &&
                  std::chrono::steady_clock::now() - t_start > std::chrono::duration<double>(duration_s))
                break;
              batch.clear();
              session.take_samples(batch);
              for (const auto& b : batch) {
                if (std::isnan(t0)) t0 = b.t_device_s;
                const double t = b.t_device_s - t0;
                if (t - last_t < 0.04) continue;  // 25 points per second are enough for the chart
                last_t = t;
                hist.push_back({t, b.x.angle_meas_rad * gimbal::kRadToDeg, b.y.angle_meas_rad * gimbal::kRadToDeg,
                                b.x.rate_meas_rad_s * gimbal::kRadToDeg, b.y.rate_meas_rad_s * gimbal::kRadToDeg});
              }
              while (!hist.empty() && hist.back().t - hist.front().t > 10.0) hist.pop_front();
              const auto h = session.health();
              const auto l = session.latest();
              std::string screen = "\x1b[H";
              screen += fmt::format("gimbal-ctl monitor  {}    [q] quit  [r] {}\x1b[K\n", conn->description,
                                    rates ? "show angles" : "show rates");
              screen += fmt::format("link {}  {:.0f} frames/s  {} corrupt  {} dropped  servo {:.1f}/s  IMU {:.1f}/s{}\x1b[K\n",
                                    h.up ? "up" : "DOWN", h.frames_per_s, h.decoder.corrupt, h.decoder.dropped,
                                    h.samples_per_s, h.imu_samples_per_s, h.up ? "" : "  (" + h.down_reason + ")");
              if (l) {
                for (auto [name, sv] : {std::pair{"servo X", &l->x}, std::pair{"servo Y", &l->y}})
                  screen += fmt::format("{}  {:>5}  angle {:8.2f} deg  rate {:8.2f} deg/s  I {:6.3f} A  pwm {:5.2f}\x1b[K\n",
                                        name, gimbal::to_string(sv->mode), sv->angle_meas_rad * gimbal::kRadToDeg,
                                        sv->rate_meas_rad_s * gimbal::kRadToDeg, sv->current_a, sv->pwm_duty);
              } else {
                screen += "waiting for telemetry...\x1b[K\n\x1b[K\n";
              }
              screen += fmt::format("{} [{}]   x: servo X   y: servo Y\x1b[K\n", rates ? "rates" : "angles",
                                    rates ? "deg/s" : "deg");
              screen += chart(hist, rates, 64, 11);
              if (l && l->imu.valid) {
                const auto& m = l->imu;
                screen += fmt::format("IMU sample {:>5}          x       y       z\x1b[K\n", m.data_index);
                screen += fmt::format("  acc1 MPU-6050   {}\x1b[K\n  acc2 LIS331DLH  {}\x1b[K\n", vec(m.acc1_lsb), vec(m.acc2_lsb));
                screen += fmt::format("  gyr1 L3G4200D   {}\x1b[K\n  gyr2 MPU-6050   {}\x1b[K\n", vec(m.gyr1_lsb), vec(m.gyr2_lsb));
                screen += fmt::format("  comp HMC5883L   {}\x1b[K\n", vec(m.comp_lsb));
                screen += fmt::format("  temp L3G {:.1f} C  MPU {:.2f} C   p {:.0f} Pa ({:.1f} C)  diff {:.1f} Pa\x1b[K\n",
                                      m.temp_l3g4200d_c, m.temp_mpu6050_c, m.abs_p_pa, m.abs_p_temp_c, m.diff_p_pa);
              }
              screen += "\x1b[J";
              std::cout << screen << std::flush;
            }
            if (const int sig = cli::pending_signal()) return 128 + sig;
            return cli::kOk;
          }};
}

}  // namespace gimbal_ctl
