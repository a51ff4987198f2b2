#include "ident_report.hpp"

#include "gnuplot.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string_view>

#include <fmt/format.h>

namespace gimbal_ctl {

namespace {

namespace fs = std::filesystem;

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else
      o += c;
  }
  return o;
}

// Unwrapped phase [deg] of successive points (continuous from the first).
double unwrap(double prev, double deg) {
  while (deg - prev > 180.0) deg -= 360.0;
  while (deg - prev < -180.0) deg += 360.0;
  return deg;
}

void write_model(std::ostream& o, const gimbal::RateLoopModel& m, double f0, double f1) {
  double prev = 0.0;
  for (int i = 0; i <= 200; ++i) {
    const double f = f0 * std::pow(f1 / f0, i / 200.0);
    const auto h = m.response(f);
    prev = unwrap(prev, std::arg(h) * 180.0 / M_PI);
    o << fmt::format("{:.6g} {:.6g} {:.6g}\n", f, 20.0 * std::log10(std::abs(h)), prev);
  }
}

}  // namespace

std::string write_ident_report(const std::string& dir_text, const std::vector<IdentAxisReport>& axes,
                               const std::string& json_text) {
  const fs::path dir(dir_text);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return ec.message();
  std::string render = "# Renders every figure of this report as PNG and SVG: gnuplot render.gp\n";
  std::string figures;
  for (const auto& a : axes) {
    const std::string name = fmt::format("bode_{}", a.axis);
    if (a.levels.empty()) continue;
    const double f0 = a.levels.front().frf.front().f_hz, f1 = a.levels.front().frf.back().f_hz;
    std::string plot_gain, plot_phase;
    for (std::size_t li = 0; li < a.levels.size(); ++li) {
      std::ofstream d(dir / fmt::format("{}_level{}.dat", name, li + 1));
      d << "# f_hz gain_db phase_deg coherence gain_sigma_db\n";
      double prev = 0.0;
      for (const auto& p : a.levels[li].frf) {
        prev = unwrap(prev, std::arg(p.h) * 180.0 / M_PI);
        const double mag = std::abs(p.h);
        d << fmt::format("{:.6g} {:.6g} {:.6g} {:.6g} {:.6g}\n", p.f_hz, 20.0 * std::log10(mag), prev, p.coherence,
                         20.0 / std::log(10.0) * p.sigma / mag);
      }
      if (!d) return fmt::format("cannot write {}_level{}.dat", name, li + 1);
      const std::string title =
          fmt::format("level {} ({:.0f} deg/s^2){}{}", li + 1, a.levels[li].peak_accel_cmd_rad_s2 * 180.0 / M_PI,
                      a.levels[li].saturated ? ", saturated" : "", li < a.fit_levels ? ", fitted" : "");
      plot_gain += fmt::format("{}\"{}_level{}.dat\" u 1:2:5 w yerrorlines pt 7 ps 0.6 t \"{}\"",
                               plot_gain.empty() ? "" : ", ", name, li + 1, title);
      plot_phase += fmt::format("{}\"{}_level{}.dat\" u 1:3 w linespoints pt 7 ps 0.6 t \"{}\"",
                                plot_phase.empty() ? "" : ", ", name, li + 1, title);
    }
    if (a.model) {
      std::ofstream d(dir / (name + "_model.dat"));
      d << "# f_hz gain_db phase_deg (fitted model)\n";
      write_model(d, *a.model, f0, f1);
      plot_gain += fmt::format(", \"{}_model.dat\" u 1:2 w l lw 2 lc rgb \"black\" t \"model\"", name);
      plot_phase += fmt::format(", \"{}_model.dat\" u 1:3 w l lw 2 lc rgb \"black\" t \"model\"", name);
    }
    if (a.truth) {
      std::ofstream d(dir / (name + "_truth.dat"));
      d << "# f_hz gain_db phase_deg (the sim's truth, same model)\n";
      write_model(d, *a.truth, f0, f1);
      plot_gain += fmt::format(", \"{}_truth.dat\" u 1:2 w l dt 2 lc rgb \"red\" t \"sim truth\"", name);
      plot_phase += fmt::format(", \"{}_truth.dat\" u 1:3 w l dt 2 lc rgb \"red\" t \"sim truth\"", name);
    }
    std::ofstream gp(dir / (name + ".gp"));
    gp << fmt::format(
        "# Data: {0}*.dat in this folder. Render: gnuplot -e \"fmt='svg'\" {0}.gp  (fmt: png or svg)\n"
        "if (!exists(\"fmt\")) fmt = \"png\"\n"
        "if (fmt eq \"svg\") {{\n"
        "  set terminal svg size 900,700 dynamic font \"Helvetica,12\" background rgb \"white\"\n"
        "  set output \"{0}.svg\"\n"
        "}} else {{\n"
        "  set terminal png size 900,700 font \"DejaVuSans,9\" background rgb \"white\"\n"
        "  set output \"{0}.png\"\n"
        "}}\n"
        "set multiplot layout 2,1 title \"servo {1}: rate loop, commanded to measured rate\"\n"
        "set logscale x\nset grid\nset key bottom left\n"
        "set ylabel \"gain [dB]\"\nplot {2}\n"
        "set ylabel \"phase [deg]\"\nset xlabel \"f [Hz]\"\nplot {3}\n"
        "unset multiplot\n",
        name, a.axis, plot_gain, plot_phase);
    if (!gp) return "cannot write " + name + ".gp";
    render += fmt::format("fmt = \"png\"; load \"{0}.gp\"; reset\nfmt = \"svg\"; load \"{0}.gp\"; reset\n", name);
    std::string caption;
    if (a.model)
      caption = fmt::format(
          "Bandwidth {:.2f} &plusmn; {:.2f} Hz, {}, delay {:.2f} &plusmn; {:.2f} ms, gain "
          "{:.3f} (levels 1 to {} fitted together).",
          a.model->bandwidth_hz, a.model->bandwidth_sigma_hz,
          a.model->order == 2 ? fmt::format("damping {:.2f}", a.model->zeta) : "first order", a.model->delay_s * 1e3,
          a.model->sigma[3] * 1e3, a.model->gain, a.fit_levels);
    figures += fmt::format(
        "<figure><img src=\"{0}.svg\" alt=\"Bode plot of servo {1}\" width=\"900\">\n<figcaption>Servo {1}. {2} "
        "Files: <code>{0}.svg</code>, <code>{0}.png</code>, <code>{0}.gp</code>.</figcaption></figure>\n",
        name, a.axis, caption);
  }
  {
    std::ofstream r(dir / "render.gp");
    r << render;
    if (!r) return "cannot write render.gp";
  }
  std::string note;
  if (const std::string exe = cli::find_gnuplot(); !exe.empty()) {
    if (auto r = cli::run_gnuplot(exe, dir); !r) return r.error().message;
  } else {
    note =
        "<p>gnuplot is not installed (Debian: apt-get install gnuplot-nox): render the figures with "
        "<code>gnuplot render.gp</code> in this folder.</p>\n";
  }
  std::ofstream h(dir / "index.html");
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>Servo identification</title>\n"
       "<style>body{font-family:sans-serif;max-width:960px;margin:2em auto}pre{background:#f4f4f4;padding:1em;"
       "overflow:auto}</style></head><body>\n<h1>Servo identification</h1>\n"
    << note << figures << "<h2>Result (JSON)</h2>\n<pre>" << html_escape(json_text) << "</pre>\n</body></html>\n";
  if (!h) return "cannot write index.html";
  return {};
}

}  // namespace gimbal_ctl
