// gimbal-ctl identify: the rate loop of each servo from a multisine at several
// amplitudes (gimbal/identification.hpp), recorded through the usual motion run.

#include <unistd.h>
#include <cmath>
#include <fstream>
#include <iostream>

#include <fmt/format.h>
#include <gimbal/device_uri.hpp>
#include <gimbal/identification.hpp>
#include <imucal/run_log.hpp>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "commands.hpp"
#include "ident_report.hpp"

namespace gimbal_ctl {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct IdentFlags {
  std::string servo = "both";
  std::string out;     // -o FILE (empty: stdout)
  std::string report;  // --report DIR
  std::string log;     // --log FILE: keep the recording
  bool force = false;
  std::vector<double> levels_deg_s2 = {1000.0, 1500.0, 4000.0};
  double offset_deg_s = 75.0;
  double period_s = 1.0;
  int periods = 6;
  double f_max_hz = 40.0;
  int lines = 20;
};

// What one axis's excitation is and where it sits in the job.
struct AxisPlan {
  char axis = 'x';
  std::int64_t start_tick = 0;
  std::vector<gimbal::Multisine> levels;
};

double sig(double v) { return std::isfinite(v) ? v : 0.0; }

json frf_json(const std::vector<gimbal::FrfPoint>& pts) {
  json a = json::array();
  for (const auto& p : pts)
    a.push_back({{"f_hz", p.f_hz},
                 {"gain", std::abs(p.h)},
                 {"phase_deg", std::arg(p.h) * gimbal::kRadToDeg},
                 {"re", p.h.real()},
                 {"im", p.h.imag()},
                 {"coherence", p.coherence},
                 {"sigma", p.sigma}});
  return a;
}

// The peak acceleration the servo would reach on multisine `m` without limits: the
// response of `ref` (the smallest level's FRF) to it, differentiated exactly.
double predicted_peak_accel(const gimbal::Multisine& m, const std::vector<gimbal::FrfPoint>& ref) {
  double peak = 0.0;
  const int grid = 4000;
  for (int g = 0; g < grid; ++g) {
    const double t = m.period_s * g / grid;
    double a = 0.0;
    for (std::size_t i = 0; i < m.lines_hz.size() && i < ref.size(); ++i) {
      const double w = 2.0 * std::numbers::pi * m.lines_hz[i];
      a -= m.amplitude_rad_s[i] * std::abs(ref[i].h) * w * std::sin(w * t + m.phase_rad[i] + std::arg(ref[i].h));
    }
    peak = std::max(peak, std::abs(a));
  }
  return peak;
}

}  // namespace

Command add_identify_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand(
      "identify", "identify each servo's rate loop (bandwidth, damping, delay, acceleration limit) from a multisine");
  static IdentFlags f;
  app->add_option("--servo", f.servo, "x (outer), y (inner) or both (one after the other)")
      ->check(CLI::IsMember({"x", "y", "both"}));
  app->add_option("-o,--output", f.out, "the result as JSON (default: stdout)")->type_name("FILE");
  app->add_option("--report", f.report, "write a Bode figure (gnuplot script + data) and index.html into DIR")
      ->type_name("DIR");
  app->add_option("--log", f.log, "keep the recording here (default: a temporary file, removed)")
      ->type_name("FILE.csv");
  app->add_flag("--force", f.force, "replace existing output files");
  app->add_option("--levels-deg-s2", f.levels_deg_s2,
                  "peak commanded accelerations of the amplitudes, smallest first; the largest should pass the "
                  "acceleration limit so it is measured")
      ->delimiter(',')
      ->check(CLI::Range(1.0, 100000.0));
  app->add_option("--offset-deg-s", f.offset_deg_s, "mean rate under the multisine (keeps dry friction one way)")
      ->check(CLI::Range(0.0, 300.0));
  app->add_option("--period-s", f.period_s, "multisine period (frequency resolution 1/period)")
      ->check(CLI::Range(0.2, 20.0));
  app->add_option("--periods", f.periods, "periods analysed per amplitude (an even number; one more settles)")
      ->check(CLI::Range(2, 100));
  app->add_option("--f-max-hz", f.f_max_hz, "highest excited line")->check(CLI::Range(1.0, 120.0));
  app->add_option("--lines", f.lines, "about how many lines, log-spaced")->check(CLI::Range(3, 200));
  app->footer(
      "Drives each servo in rate mode: offset + multisine at each level of --levels-deg-s2 for (1 + --periods) "
      "periods, the other servo held at rate 0. The frequency response from the echoed rate reference to the "
      "measured rate is fitted with K*wn^2/(s^2+2*zeta*wn*s+wn^2)*exp(-s*T), or K*wn/(s+wn)*exp(-s*T) when the "
      "second pole is not determined, on the levels below the first that saturates; that one gives the "
      "acceleration limit. With --device sim the JSON also holds "
      "the virtual gimbal's truth. Every exit path stops the servos (the `run` machinery).\n"
      "Exit codes as for `run`, and 3 when a servo's model cannot be fitted (the JSON is still written).\n"
      "\nExamples:\n  gimbal-ctl -d sim identify --servo y -o ident.json --report ident/\n"
      "  gimbal-ctl run --check my_profile.txt --ident ident.json\n");
  return {
      app, [&g]() -> int {
        int code = 0;
        auto s = resolve_settings(g, true, code);
        if (!s) return code;
        if (f.periods % 2 != 0) {
          error("identify: --periods must be even (a disturbance at half-integer lines then cancels)");
          return cli::kUsage;
        }
        if (std::abs(f.period_s * gimbal::kControlRateHz - std::round(f.period_s * gimbal::kControlRateHz)) > 1e-9) {
          error(fmt::format("identify: --period-s {:g} is not a whole number of {:g} Hz ticks", f.period_s,
                            gimbal::kControlRateHz));
          return cli::kUsage;
        }
        if (!std::is_sorted(f.levels_deg_s2.begin(), f.levels_deg_s2.end()) || f.levels_deg_s2.empty()) {
          error("identify: --levels-deg-s2 must be given smallest first");
          return cli::kUsage;
        }
        if (!f.force)
          for (const auto& p : {f.out, f.log})
            if (!p.empty() && p != "-" && fs::exists(p)) {
              error(fmt::format("identify: {}: exists (--force replaces it)", p));
              return cli::kRuntimeFailure;
            }
        const double fs_hz = gimbal::kControlRateHz;
        const auto N = static_cast<std::size_t>(std::lround(f.period_s * fs_hz));
        gimbal::MultisineOptions mo;
        mo.period_s = f.period_s;
        mo.lines_hz =
            gimbal::multisine_lines(f.period_s, std::min(f.f_max_hz, 0.45 * fs_hz), static_cast<std::size_t>(f.lines));
        mo.offset_rad_s = f.offset_deg_s * gimbal::kDegToRad;
        mo.sample_rate_hz = fs_hz;
        std::vector<AxisPlan> plans;
        const auto level_ticks = static_cast<std::int64_t>((1 + f.periods) * N);
        std::int64_t tick = 0;
        for (char a : {'x', 'y'}) {
          if (f.servo != "both" && f.servo[0] != a) continue;
          AxisPlan p;
          p.axis = a;
          p.start_tick = tick;
          for (double l : f.levels_deg_s2) {
            mo.peak_accel_rad_s2 = l * gimbal::kDegToRad;
            if (auto e = mo.validate()) {
              error("identify: " + *e);
              return cli::kUsage;
            }
            p.levels.push_back(gimbal::make_multisine(mo));
            if (p.levels.back().peak_rate_rad_s > s->limits.rate_limit_rad_s()) {
              error(
                  fmt::format("identify: level {:g} deg/s^2 with offset {:g} deg/s peaks at {:.0f} deg/s, above "
                              "the rate limit of {:.0f} deg/s (lower the level or the offset)",
                              l, f.offset_deg_s, p.levels.back().peak_rate_rad_s * gimbal::kRadToDeg,
                              s->limits.rate_limit_rad_s() * gimbal::kRadToDeg));
              return cli::kUsage;
            }
          }
          tick += level_ticks * static_cast<std::int64_t>(p.levels.size());
          plans.push_back(std::move(p));
        }
        const std::int64_t total_ticks = tick;

        RecordFlags rec;
        rec.force = f.force;
        rec.log_given = true;
        const bool temp_log = f.log.empty();
        rec.log = temp_log ? (fs::temp_directory_path() / fmt::format("gimbal-ctl-identify-{}.csv", getpid())).string()
                           : f.log;
        if (temp_log) rec.force = true;
        rec.note = "identify";
        MotionJob job;
        job.what = fmt::format("identify: servo {}, {} levels, {} lines {:g}..{:g} Hz", f.servo, f.levels_deg_s2.size(),
                               mo.lines_hz.size(), mo.lines_hz.front(), mo.lines_hz.back());
        job.profile_meta = "identify";
        job.total_s = static_cast<double>(total_ticks) / fs_hz;
        job.source = [plans, level_ticks, total_ticks,
                      fs_hz](const gimbal::TickInfo& t) -> std::optional<gimbal::GimbalCommand> {
          if (t.tick >= total_ticks) return std::nullopt;
          gimbal::GimbalCommand c{gimbal::ServoCommand::rate(0.0), gimbal::ServoCommand::rate(0.0)};
          for (const auto& p : plans) {
            const std::int64_t k = t.tick - p.start_tick;
            if (k < 0 || k >= level_ticks * static_cast<std::int64_t>(p.levels.size())) continue;
            const auto& m = p.levels[static_cast<std::size_t>(k / level_ticks)];
            const double v = m.rate(static_cast<double>(k % level_ticks) / fs_hz);
            (p.axis == 'x' ? c.x : c.y) = gimbal::ServoCommand::rate(v);
          }
          return c;
        };
        job.row_text = [plans, level_ticks](std::int64_t tk) {
          for (const auto& p : plans) {
            const std::int64_t k = tk - p.start_tick;
            if (k >= 0 && k < level_ticks * static_cast<std::int64_t>(p.levels.size()))
              return fmt::format("servo {} level {}/{}", p.axis, k / level_ticks + 1, p.levels.size());
          }
          return std::string();
        };
        std::ostringstream run_out;
        auto* cout_buf = std::cout.rdbuf(run_out.rdbuf());  // run_motion prints the log path
        const int rc = run_motion(g, *s, rec, job);
        std::cout.rdbuf(cout_buf);
        const auto drop_temp = [&] {
          if (temp_log) {
            std::error_code ec;
            fs::remove(rec.log, ec);
          }
        };
        if (rc != cli::kOk) {
          drop_temp();
          return rc;
        }
        imucal::ReadLogOptions ro;
        ro.required_columns = {"t", "x_w_ref", "x_w_meas", "y_w_ref", "y_w_meas"};
        auto log = imucal::read_run_log(rec.log, ro);
        drop_temp();
        if (!log) {
          error(log.error().what());
          return cli::kRuntimeFailure;
        }

        // The truth of the in-process virtual gimbal.
        std::optional<gimbal::VirtualGimbalOptions> sim;
        if (auto uri = gimbal::parse_device_uri(s->device); uri && uri->kind == gimbal::DeviceKind::sim) {
          sim.emplace();
          if (!g.sim_config.empty())
            if (auto l = gimbal::VirtualGimbalOptions::from_file(g.sim_config)) sim = *l;
        }

        json out = {{"format", "gimbal-ident/1"},
                    {"device", s->device},
                    {"sample_rate_hz", fs_hz},
                    {"period_s", f.period_s},
                    {"periods", f.periods},
                    {"offset_rad_s", mo.offset_rad_s},
                    {"lines_hz", mo.lines_hz},
                    {"model",
                     "order 2: K*wn^2/(s^2+2*zeta*wn*s+wn^2)*exp(-s*T), order 1: K*wn/(s+wn)*exp(-s*T); echoed rate "
                     "reference to measured rate"},
                    {"axes", json::object()}};
        std::vector<IdentAxisReport> reports;
        bool fit_failed = false;
        for (const auto& p : plans) {
          const std::string ax(1, p.axis);
          const auto& ref = log->at(ax + "_w_ref");
          const auto& meas = log->at(ax + "_w_meas");
          const imucal::RunLog::Column* cur = log->find(ax + "_current");
          // The block starts at the first row whose echoed reference left 0 (it is held at 0 before).
          std::size_t start = 0;
          while (start < ref.size() && !(std::abs(ref[start]) > 0.0)) ++start;
          const auto& t = log->at("t");
          IdentAxisReport rep;
          rep.axis = p.axis;
          std::vector<gimbal::LevelReport> levels;
          for (std::size_t li = 0; li < p.levels.size(); ++li) {
            const std::size_t a = start + li * static_cast<std::size_t>(level_ticks) + N;
            const std::size_t n = static_cast<std::size_t>(f.periods) * N;
            if (a + n > ref.size()) {
              error(fmt::format("identify: servo {}: the log ends before level {} does ({} rows)", ax, li + 1,
                                ref.size()));
              return cli::kRuntimeFailure;
            }
            // Whole periods need every sample: a lost row would shift the rest by one.
            for (std::size_t k = a + 1; k < a + n; ++k)
              if (!(t[k] - t[k - 1] < 1.5 / fs_hz) || !std::isfinite(ref[k]) || !std::isfinite(meas[k])) {
                error(
                    fmt::format("identify: servo {} level {}: the recording misses samples at t = {:.3f} s (a lost "
                                "or empty row); run again",
                                ax, li + 1, t[k]));
                return cli::kRuntimeFailure;
              }
            std::vector<double> u(n), y(n);
            gimbal::LevelReport lv;
            for (std::size_t k = 0; k < n; ++k) {
              u[k] = ref[a + k] * gimbal::kDegToRad;
              y[k] = meas[a + k] * gimbal::kDegToRad;
              lv.peak_rate_rad_s = std::max(lv.peak_rate_rad_s, std::abs(y[k]));
              if (cur) lv.peak_current_a = std::max(lv.peak_current_a, std::abs((*cur)[a + k]));
            }
            auto frf = gimbal::estimate_frf(u, y, fs_hz, N, p.levels[li].lines_hz);
            if (!frf) {
              error(fmt::format("identify: servo {} level {}: {}", ax, li + 1, frf.error().message));
              return cli::kRuntimeFailure;
            }
            lv.frf = *frf;
            lv.peak_accel_cmd_rad_s2 = p.levels[li].peak_accel_rad_s2;
            lv.peak_rate_cmd_rad_s = p.levels[li].peak_rate_rad_s;
            // The periodic part up to 3x the top line: distortion from a limit shows, noise not.
            lv.peak_accel_rad_s2 =
                gimbal::periodic_peak_accel(y, fs_hz, N, std::min(3.0 * mo.lines_hz.back(), 0.45 * fs_hz));
            levels.push_back(std::move(lv));
          }
          // Saturation against the smallest level: the gain drops by more than 5 % (and 3σ)
          // on a coherent line, or the achieved acceleration stays below 90 % of what the
          // linear loop would reach.
          std::vector<double> predicted(levels.size(), 0.0);
          for (std::size_t li = 0; li < levels.size(); ++li) {
            auto& lv = levels[li];
            predicted[li] = predicted_peak_accel(p.levels[li], levels[0].frf);
            bool drop = false;
            for (std::size_t i = 0; i < lv.frf.size(); ++i) {
              const auto& a0 = levels[0].frf[i];
              const auto& al = lv.frf[i];
              if (al.coherence < 0.9 || a0.coherence < 0.9) continue;
              const double g0 = std::abs(a0.h), gl = std::abs(al.h);
              lv.gain_ratio_min = std::min(lv.gain_ratio_min, gl / g0);
              if (g0 - gl > std::max(0.05 * g0, 3.0 * std::hypot(a0.sigma, al.sigma))) drop = true;
            }
            lv.saturated = li > 0 && (drop || lv.peak_accel_rad_s2 < 0.9 * predicted[li]);
          }
          // Every level below the first saturated one, fitted together (at least the first).
          std::size_t fit_levels = 0;
          while (fit_levels < levels.size() && !levels[fit_levels].saturated) ++fit_levels;
          fit_levels = std::max<std::size_t>(fit_levels, 1);
          std::vector<gimbal::FrfPoint> fit_points;
          for (std::size_t li = 0; li < fit_levels; ++li)
            fit_points.insert(fit_points.end(), levels[li].frf.begin(), levels[li].frf.end());
          auto model = gimbal::fit_rate_loop(fit_points);
          json axj;
          if (!model) {
            error(fmt::format("identify: servo {}: {}", ax, model.error().message));
            fit_failed = true;
          } else {
            const auto& m = *model;
            const bool second = m.order == 2;
            axj = {{"order", m.order},
                   {"bandwidth_hz", m.bandwidth_hz},
                   {"bandwidth_sigma_hz", sig(m.bandwidth_sigma_hz)},
                   {"damping", second ? json(m.zeta) : json(nullptr)},
                   {"damping_sigma", second ? json(sig(m.sigma[2])) : json(nullptr)},
                   {"delay_s", m.delay_s},
                   {"delay_sigma_s", sig(m.sigma[3])},
                   {"gain", m.gain},
                   {"gain_sigma", sig(m.sigma[0])},
                   {"wn_rad_s", m.wn_rad_s},
                   {"wn_sigma_rad_s", sig(m.sigma[1])},
                   {"chi2_reduced", m.chi2_reduced},
                   {"fit_levels", fit_levels}};
            rep.model = m;
          }
          const auto sat = std::find_if(levels.begin(), levels.end(), [](const auto& l) { return l.saturated; });
          double seen = 0.0;
          for (const auto& l : levels) seen = std::max(seen, l.peak_accel_rad_s2);
          if (sat != levels.end())
            axj["accel_limit_rad_s2"] = sat->peak_accel_rad_s2;
          else
            axj["accel_limit_rad_s2"] = nullptr;
          axj["accel_limit_at_least_rad_s2"] = seen;
          axj["saturation"] =
              sat != levels.end()
                  ? fmt::format(
                        "level {} ({:.0f} deg/s^2 commanded): the acceleration stays at "
                        "{:.0f} deg/s^2 (predicted {:.0f}){}",
                        sat - levels.begin() + 1, sat->peak_accel_cmd_rad_s2 * gimbal::kRadToDeg,
                        sat->peak_accel_rad_s2 * gimbal::kRadToDeg,
                        predicted[static_cast<std::size_t>(sat - levels.begin())] * gimbal::kRadToDeg,
                        sat->peak_current_a > 0
                            ? fmt::format(", the current at {:.2f} A (the current limit)", sat->peak_current_a)
                            : std::string())
                  : "none seen: accel_limit_rad_s2 unknown, at least accel_limit_at_least_rad_s2";
          // Not measured: the firmware's rate clamp is above what identify commands.
          axj["rate_limit_rad_s"] = s->limits.rate_limit_rad_s();
          axj["rate_limit_source"] = "configured limit (not measured)";
          json lj = json::array();
          for (std::size_t li = 0; li < levels.size(); ++li) {
            const auto& l = levels[li];
            lj.push_back({{"peak_accel_cmd_rad_s2", l.peak_accel_cmd_rad_s2},
                          {"peak_rate_cmd_rad_s", l.peak_rate_cmd_rad_s},
                          {"peak_accel_rad_s2", l.peak_accel_rad_s2},
                          {"predicted_peak_accel_rad_s2", predicted[li]},
                          {"peak_rate_rad_s", l.peak_rate_rad_s},
                          {"peak_current_a", l.peak_current_a},
                          {"gain_ratio_min", l.gain_ratio_min},
                          {"saturated", l.saturated},
                          {"frf", frf_json(l.frf)}});
          }
          axj["levels"] = lj;
          if (sim && model) {
            const gimbal::ServoModelOptions& so = p.axis == 'x' ? sim->servo_x : sim->servo_y;
            // The same model fitted to the sim's exact response, with the measured weights.
            std::vector<gimbal::FrfPoint> exact = fit_points;
            for (auto& e : exact) {
              e.h = gimbal::sim_rate_loop_response(so, e.f_hz, fs_hz);
              e.coherence = 1.0;
            }
            auto tm = gimbal::fit_rate_loop(exact, 0.5, model->order);
            double f3 = 0.0;
            for (double fq = 0.01; fq < 0.5 * fs_hz; fq += 0.01)
              if (std::abs(gimbal::sim_rate_loop_response(so, fq, fs_hz)) <
                  std::abs(gimbal::sim_rate_loop_response(so, 0.0, fs_hz)) / std::sqrt(2.0)) {
                f3 = fq;
                break;
              }
            axj["sim_truth"] = {{"bandwidth_hz", tm ? tm->bandwidth_hz : 0.0},
                                {"bandwidth_exact_hz", f3},
                                {"delay_s", tm ? tm->delay_s : 0.0},
                                {"damping", tm && tm->order == 2 ? json(tm->zeta) : json(nullptr)},
                                {"accel_limit_rad_s2", so.max_accel_deg_s2 * gimbal::kDegToRad},
                                {"rate_limit_rad_s", so.max_rate_deg_s * gimbal::kDegToRad},
                                {"how",
                                 "the model fitted to the linearised sim servo's exact response "
                                 "(gimbal::sim_rate_loop_response) with the measured weights"}};
            if (tm) rep.truth = *tm;
          }
          rep.levels = levels;
          rep.fit_levels = fit_levels;
          reports.push_back(std::move(rep));
          if (model)
            info(g, fmt::format("servo {}: bandwidth {:.2f} +- {:.2f} Hz, {}, delay {:.2f} +- {:.2f} ms, "
                                "gain {:.3f}; {}",
                                ax, model->bandwidth_hz, model->bandwidth_sigma_hz,
                                model->order == 2 ? fmt::format("damping {:.2f}", model->zeta) : "first order",
                                model->delay_s * 1e3, model->sigma[3] * 1e3, model->gain,
                                axj["saturation"].get<std::string>()));
          out["axes"][ax] = axj;
        }
        const std::string text = out.dump(2) + "\n";
        if (f.out.empty() || f.out == "-") {
          std::cout << text;
        } else {
          std::ofstream o(f.out);
          o << text;
          if (!o) {
            error(fmt::format("identify: {}: cannot write", f.out));
            return cli::kRuntimeFailure;
          }
        }
        if (!f.report.empty())
          if (auto e = write_ident_report(f.report, reports, out.dump(2)); !e.empty()) {
            error("identify: --report " + f.report + ": " + e);
            return cli::kRuntimeFailure;
          }
        return fit_failed ? cli::kFitNotUsable : cli::kOk;
      }};
}

}  // namespace gimbal_ctl
