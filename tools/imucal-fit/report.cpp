// The calibration report: decimated data files, one gnuplot script per figure, one
// gnuplot run for all of them (PNG + SVG), and index.html with the PNGs embedded.

#include "report.hpp"

#include "gnuplot.hpp"

#include <fmt/format.h>
#include <nettle/sha2.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <imucal/output_file.hpp>
#include <iterator>
#include <limits>
#include <sstream>

#include <imucal/kinematics.hpp>

namespace imucal_fit {

namespace {

namespace fs = std::filesystem;
using imucal::Errc;
using imucal::fail;

constexpr std::size_t kEnvelopeBuckets = 600;  // time series: min and max per bucket
constexpr std::size_t kScatterPoints = 1200;
constexpr double kZoomWindowS = 3.0;
constexpr int kRateBins = 24;
constexpr double kSparseBinShare = 0.02;

std::string& command_line_storage() {
  static std::string s;
  return s;
}

std::string html_escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// gnuplot string literal in double quotes (enhanced text off where it is used).
std::string gp_quote(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string unit_label(std::string_view unit) { return unit == "m/s^2" ? "m/s²" : std::string(unit); }

bool finite(double v) { return std::isfinite(v); }

// Rows of a table kept for plotting: per bucket of equal time, the row with each
// column's minimum and the row with its maximum (the envelope of a long signal).
std::string envelope_table(const std::vector<double>& t, const std::vector<const std::vector<double>*>& cols,
                           std::size_t buckets) {
  std::string out;
  const std::size_t n = t.size();
  if (n == 0) return out;
  const auto row = [&](double tv, const std::vector<double>& v) {
    out += fmt::format("{:.6g}", tv);
    for (double x : v) out += finite(x) ? fmt::format(" {:.6g}", x) : " NaN";
    out += '\n';
  };
  if (n <= 2 * buckets) {
    for (std::size_t i = 0; i < n; ++i) {
      std::vector<double> v;
      for (const auto* c : cols) v.push_back((*c)[i]);
      row(t[i], v);
    }
    return out;
  }
  for (std::size_t b = 0; b < buckets; ++b) {
    const std::size_t lo = b * n / buckets, hi = (b + 1) * n / buckets;
    std::vector<double> mn(cols.size(), std::numeric_limits<double>::quiet_NaN()), mx = mn;
    for (std::size_t i = lo; i < hi; ++i)
      for (std::size_t c = 0; c < cols.size(); ++c) {
        const double x = (*cols[c])[i];
        if (!finite(x)) continue;
        if (!finite(mn[c]) || x < mn[c]) mn[c] = x;
        if (!finite(mx[c]) || x > mx[c]) mx[c] = x;
      }
    row(t[lo], mn);
    row(t[(lo + hi) / 2], mx);
  }
  return out;
}

imucal::Result<void> write_text(const fs::path& p, const std::string& text) {
  return imucal::write_text_file(p, text);
}

std::string read_bytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// The head of every figure script: `fmt` picks PNG (default) or SVG. The PNG is libgd's
// palette PNG (≈ 40 kB a figure, embedded in index.html); the SVG is the paper version.
std::string script_head(const std::string& name, const std::string& title, int w, int h) {
  return fmt::format(
      "# {1}\n"
      "# Data: {0}*.dat in this folder. Render: gnuplot -e \"fmt='svg'\" {0}.gp  (fmt: png or svg)\n"
      "if (!exists(\"fmt\")) fmt = \"png\"\n"
      "if (fmt eq \"svg\") {{\n"
      "  set terminal svg size {2},{3} dynamic font \"Helvetica,12\" background rgb \"white\"\n"
      "  set output \"{0}.svg\"\n"
      "}} else {{\n"
      "  set terminal png size {2},{3} font \"DejaVuSans,9\" background rgb \"white\"\n"
      "  set output \"{0}.png\"\n"
      "}}\n"
      "set encoding utf8\n"
      "set grid lc rgb \"#dddddd\"\n"
      "set key top right box opaque noenhanced\n"
      "set datafile missing \"NaN\"\n",
      name, title, w, h);
}

const char* kAxisColour[3] = {"#1f77b4", "#2ca02c", "#d62728"};
const char* kAxisName[3] = {"x", "y", "z"};

struct Figure {
  std::string name, title, caption;
};

// Panels in a grid (gnuplot's LAYOUT "rows,columns") under one title.
std::string multiplot(std::string_view layout, const std::string& title, const std::string& panels) {
  return fmt::format("set multiplot layout {} title {}\n", layout, gp_quote(title)) + panels + "unset multiplot\n";
}

// Per-axis panels stacked x, y, z: only the bottom one labels the time axis.
std::string time_xlabel(int axis) { return axis == 2 ? "set xlabel \"t [s]\"\n" : "unset xlabel\n"; }

// The time axis from the run's first to its last sample (gnuplot would round it out to a tic).
std::string time_range(const std::vector<double>& t) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double v : t)
    if (finite(v)) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  return hi > lo ? fmt::format("set xrange [{:.6g}:{:.6g}]\n", lo, hi) : std::string("set autoscale x\n");
}

// A figure's gnuplot script: the common head, then the figure's own commands.
struct Script {
  std::string heading;  // the head's first comment line
  int width_px = 0, height_px = 0;
  std::string body;
};

struct Builder {
  fs::path dir;
  std::vector<Figure> figures;

  // Writes NAME.gp and lists the figure for index.html.
  imucal::Result<void> add(const Figure& f, const Script& s) {
    const std::string script = script_head(f.name, s.heading, s.width_px, s.height_px) + s.body + "unset output\n";
    if (auto r = write_text(dir / (f.name + ".gp"), script); !r) return r;
    figures.push_back(f);
    return {};
  }
  // A figure whose data is one file, NAME.dat, written first.
  imucal::Result<void> add(const Figure& f, const std::string& data, const Script& s) {
    if (auto r = write_text(dir / (f.name + ".dat"), data); !r) return r;
    return add(f, s);
  }
};

// Angle rate norm |ω_S| = √(θ̇_out² + θ̇_in²) (ω's two parts are perpendicular), deg/s,
// by central differences over ±5 rows of the encoder angles.
std::vector<double> rate_norm_deg_s(const imucal::RunLog& applied) {
  const auto& t = applied.at("t");
  const auto& ax = applied.at("x_angle_meas");
  const auto& ay = applied.at("y_angle_meas");
  const std::size_t n = t.size();
  std::vector<double> r(n, std::numeric_limits<double>::quiet_NaN());
  constexpr std::size_t h = 5;
  for (std::size_t i = h; i + h < n; ++i) {
    const double dt = t[i + h] - t[i - h];
    if (!(dt > 0)) continue;
    r[i] = std::hypot((ax[i + h] - ax[i - h]) / dt, (ay[i + h] - ay[i - h]) / dt);
  }
  return r;
}

imucal::Result<void> sensor_figures(Builder& b, const ReportInput& in, const std::string& s,
                                    const imucal::SensorCalibration& cal) {
  const auto& applied = *in.applied;
  const std::string u = cal.kind == imucal::SensorKind::gyro ? "rad_s" : "m_s2";
  std::vector<const std::vector<double>*> ref, calc;
  for (const char* ax : kAxisName) {
    const auto* r = applied.find(fmt::format("{}_ref_{}_{}", s, ax, u));
    const auto* c = applied.find(fmt::format("{}_{}_{}", s, ax, u));
    if (!r || !c) return {};  // not in the applied run (e.g. a magnetometer)
    ref.push_back(r);
    calc.push_back(c);
  }
  const auto& t = applied.at("t");
  std::vector<std::vector<double>> res(3, std::vector<double>(t.size()));
  for (int a = 0; a < 3; ++a)
    for (std::size_t i = 0; i < t.size(); ++i) res[a][i] = (*calc[a])[i] - (*ref[a])[i];
  const std::string unit = unit_label(cal.unit);
  const std::string what = cal.kind == imucal::SensorKind::gyro ? "angular rate" : "specific force";

  // Signals: t, ref xyz, cal xyz, residual xyz (envelope-decimated).
  std::vector<const std::vector<double>*> cols = ref;
  cols.insert(cols.end(), calc.begin(), calc.end());
  for (auto& r : res) cols.push_back(&r);
  if (auto w = write_text(b.dir / (s + "_signals.dat"),
                          "# t_s ref_x ref_y ref_z cal_x cal_y cal_z res_x res_y res_z (" + cal.unit +
                              "); min/max per time bucket\n" + envelope_table(t, cols, kEnvelopeBuckets));
      !w)
    return w;
  // Raw counts from the log.
  const auto& log = *in.log;
  std::vector<const std::vector<double>*> raw;
  for (const char* ax : kAxisName) raw.push_back(&log.at(fmt::format("{}_{}", s, ax)));
  if (auto w = write_text(b.dir / (s + "_raw.dat"), "# t_s raw_x raw_y raw_z (counts)\n" +
                                                      envelope_table(log.at("t"), raw, kEnvelopeBuckets));
      !w)
    return w;
  // Zoom: the full-rate window of kZoomWindowS where the reference changes fastest.
  std::size_t best = 0;
  double best_var = -1;
  const double t0 = t.empty() ? 0 : t.front(), t1 = t.empty() ? 0 : t.back();
  for (double start = t0; start + kZoomWindowS <= t1; start += kZoomWindowS / 2) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    std::size_t first = std::lower_bound(t.begin(), t.end(), start) - t.begin();
    for (std::size_t i = first; i < t.size() && t[i] < start + kZoomWindowS; ++i)
      if (finite((*ref[0])[i])) {
        lo = std::min(lo, (*ref[0])[i]);
        hi = std::max(hi, (*ref[0])[i]);
      }
    if (hi - lo > best_var) {
      best_var = hi - lo;
      best = first;
    }
  }
  std::string zoom = "# t_s ref_x ref_y ref_z cal_x cal_y cal_z, every row of the window\n";
  double zoom_from = t.empty() ? 0 : t[best], zoom_to = zoom_from + kZoomWindowS;
  for (std::size_t i = best; i < t.size() && t[i] < zoom_to; ++i) {
    zoom += fmt::format("{:.6g}", t[i]);
    for (const auto* c : ref) zoom += finite((*c)[i]) ? fmt::format(" {:.6g}", (*c)[i]) : " NaN";
    for (const auto* c : calc) zoom += finite((*c)[i]) ? fmt::format(" {:.6g}", (*c)[i]) : " NaN";
    zoom += '\n';
  }
  if (auto w = write_text(b.dir / (s + "_zoom.dat"), zoom); !w) return w;
  // Residual against the rate: a scatter (every k-th sample) and the mean |e| per rate bin
  // with its sample count. One unit per figure: a gyro's residual in °/s like the rate.
  const bool gyro = cal.kind == imucal::SensorKind::gyro;
  const double rk = gyro ? imucal::kRadToDeg : 1.0;
  const std::string rate_unit = gyro ? "°/s" : unit;
  const auto rate = rate_norm_deg_s(applied);
  double rmax = 0;
  for (double r : rate)
    if (finite(r)) rmax = std::max(rmax, r);
  const std::size_t stride = std::max<std::size_t>(1, t.size() / kScatterPoints);
  std::string scatter = fmt::format("# rate_deg_s res_x res_y res_z ({})\n", gyro ? "deg/s" : cal.unit);
  std::vector<Eigen::Vector3d> sum(kRateBins, Eigen::Vector3d::Zero());
  std::vector<int> count(kRateBins, 0);
  int total = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!finite(rate[i]) || !finite(res[0][i]) || !finite(res[1][i]) || !finite(res[2][i])) continue;
    if (i % stride == 0)
      scatter += fmt::format("{:.5g} {:.5g} {:.5g} {:.5g}\n", rate[i], res[0][i] * rk, res[1][i] * rk, res[2][i] * rk);
    const int bin = rmax > 0 ? std::min(kRateBins - 1, static_cast<int>(rate[i] / rmax * kRateBins)) : 0;
    sum[bin] += Eigen::Vector3d(std::abs(res[0][i]), std::abs(res[1][i]), std::abs(res[2][i])) * rk;
    ++count[bin];
    ++total;
  }
  // A bin with under kSparseBinShare of the samples holds only the passes through that
  // rate (the ramps between plateaus): drawn open, apart from the well-filled bins.
  std::string bins = fmt::format("# rate_deg_s mean_abs_x mean_abs_y mean_abs_z ({}) samples share_of_samples\n",
                                 gyro ? "deg/s" : cal.unit);
  for (int k = 0; k < kRateBins; ++k)
    if (count[k] >= 10) {
      const Eigen::Vector3d m = sum[k] / count[k];
      bins += fmt::format("{:.5g} {:.5g} {:.5g} {:.5g} {} {:.5g}\n", (k + 0.5) * rmax / kRateBins, m.x(), m.y(), m.z(),
                          count[k], static_cast<double>(count[k]) / std::max(total, 1));
    }
  if (auto w = write_text(b.dir / (s + "_rate.dat"), scatter); !w) return w;
  if (auto w = write_text(b.dir / (s + "_rate_bins.dat"), bins); !w) return w;
  const std::string trange = time_range(t);

  std::vector<std::pair<Figure, Script>> figures;
  // Figure 1 (seed 4.2/4.4): reference (left) and raw counts (right).
  std::string panels =
      trange + fmt::format("set xlabel \"t [s]\"\nset ylabel {}\nplot ", gp_quote("reference [" + unit + "]"));
  for (int a = 0; a < 3; ++a)
    panels += fmt::format("{}\"{}_signals.dat\" using 1:{} with lines lw 1 lc rgb \"{}\" title \"{}\"", a ? ", " : "",
                          s, 2 + a, kAxisColour[a], kAxisName[a]);
  panels += "\n" + time_range(log.at("t")) + "set ylabel \"raw [counts]\"\nplot ";
  for (int a = 0; a < 3; ++a)
    panels += fmt::format("{}\"{}_raw.dat\" using 1:{} with lines lw 1 lc rgb \"{}\" title \"{}\"", a ? ", " : "", s,
                          2 + a, kAxisColour[a], kAxisName[a]);
  figures.push_back(
      {{s + "_reference_raw", s + ": reference and raw",
        "Reference from the encoders (left) against the raw counts (right): same shape, "
        "the scale is what the calibration finds (seed figs. 4.2, 4.4)."},
       {s + ": reference and raw signals", 1100, 420,
        multiplot("1,2", s + ": reference " + what + " (left) and raw readings (right), " + in.signals_label,
                  panels + "\n")}});
  // Figure 2 (seed 4.3/4.5): reference (blue) with calibrated (red) per axis, and a zoom.
  panels.clear();
  for (int a = 0; a < 3; ++a) {
    panels += fmt::format("set ylabel {}\n", gp_quote(std::string(kAxisName[a]) + " [" + unit + "]")) + time_xlabel(a);
    panels +=
        trange + fmt::format(
                     "plot \"{0}_signals.dat\" using 1:{1} with lines lw 1.2 lc rgb \"#1f4fbf\" title \"reference\", "
                     "\"\" using 1:{2} with lines lw 0.8 lc rgb \"#d62728\" title \"calibrated\"\n",
                     s, 2 + a, 5 + a);
    panels += fmt::format("set xrange [{:.6g}:{:.6g}]\n", zoom_from, zoom_to) +
              fmt::format(
                  "plot \"{0}_zoom.dat\" using 1:{1} with lines lw 1.5 lc rgb \"#1f4fbf\" title \"reference\", "
                  "\"\" using 1:{2} with lines lw 1 lc rgb \"#d62728\" title \"calibrated\"\n",
                  s, 2 + a, 5 + a);
  }
  figures.push_back(
      {{s + "_calibrated", s + ": reference and calibrated",
        "Calibrated signal (red) on the reference (blue), per axis; the right column zooms into "
        "the window where the reference changes most (seed figs. 4.3, 4.5)."},
       {s + ": reference and calibrated signals", 1100, 760,
        multiplot("3,2",
                  fmt::format("{}: reference (blue) and calibrated (red); right: {:.1f}-{:.1f} s at full rate", s,
                              zoom_from, zoom_to),
                  panels)}});
  // Figure 3: residual against time.
  panels.clear();
  for (int a = 0; a < 3; ++a)
    panels += time_xlabel(a) + trange + fmt::format("set ylabel {}\n", gp_quote(std::string("e_") + kAxisName[a])) +
              fmt::format("plot \"{}_signals.dat\" using 1:{} with lines lw 1 lc rgb \"{}\" title \"{}\"\n", s, 8 + a,
                          kAxisColour[a], kAxisName[a]);
  figures.push_back({{s + "_residual_time", s + ": residual against time",
                      "Residual per axis over the run (seed fig. 4.8); a periodic part points at the encoder "
                      "or the servo control."},
                     {s + ": residual against time", 1100, 620,
                      multiplot("3,1", s + ": calibrated minus reference [" + unit + "], min/max envelope", panels)}});
  // Figure 4: residual against rate; the grey bars (right axis) count the samples per bin.
  std::string plot = fmt::format(
      "set title {}\nset xlabel \"|ω| [°/s]\"\nset ylabel {}\nset y2label \"samples per bin\"\n"
      "set y2tics\nset ytics nomirror\nset y2range [0:*]\nset style fill solid 0.25 noborder\nplot "
      "\"{}_rate_bins.dat\" using 1:5:({:.6g}) axes x1y2 with boxes lc rgb \"#999999\" title \"samples per bin\", ",
      gp_quote(s + ": residual against the gimbal's angular rate"),
      gp_quote("calibrated − reference [" + rate_unit + "]"), s, rmax > 0 ? 0.9 * rmax / kRateBins : 1.0);
  for (int a = 0; a < 3; ++a)
    plot += fmt::format(
        "\"{0}_rate.dat\" using 1:{1} with points pt 7 ps 0.2 lc rgb \"{2}\" notitle, "
        "\"{0}_rate_bins.dat\" using 1:($6 >= {5} ? ${1} : NaN) with linespoints lw 2 pt 5 ps 0.7 lc rgb \"{2}\" "
        "title \"mean |e_{3}|\", "
        "\"\" using 1:($6 < {5} ? ${1} : NaN) with points pt 6 ps 1.2 lw 1.5 lc rgb \"{2}\" notitle{4}",
        s, 2 + a, kAxisColour[a], kAxisName[a], a < 2 ? ", " : "\n", kSparseBinShare);
  figures.push_back(
      {{s + "_residual_rate", s + ": residual against rate",
        fmt::format("Residual samples (dots) and their mean absolute value per rate bin (lines, in {}), with the "
                    "number of samples in each bin (grey bars, right axis). Open circles are bins with under {:.0f} % "
                    "of the samples: rates passed through on the ramps between plateaus, where the reference is "
                    "least certain, not rate-dependent error. Errors growing with speed across the filled bins "
                    "are what matters.",
                    rate_unit, kSparseBinShare * 100)},
       {s + ": residual against rate", 1100, 460, plot}});

  for (const auto& [figure, script] : figures)
    if (auto r = b.add(figure, script); !r) return r;
  return {};
}

imucal::Result<void> error_figures(Builder& b, const ReportInput& in) {
  std::map<std::string, std::string> units;
  for (const auto& run : in.errors)
    for (const auto& [s, e] : run.sensors) units[s] = e.first;
  for (const auto& [s, unit] : units) {
    std::string dat = "axis";
    std::vector<const RunErrors*> runs;
    for (const auto& run : in.errors)
      if (run.sensors.contains(s)) {
        std::string label = run.label;
        std::replace(label.begin(), label.end(), '"', '\'');
        dat += " \"" + label + "\"";
        runs.push_back(&run);
      }
    dat += "\n";
    for (int a = 0; a < 3; ++a) {
      dat += kAxisName[a];
      for (const auto* run : runs) dat += fmt::format(" {:.6g}", run->sensors.at(s).second[a]);
      dat += "\n";
    }
    const std::string name = "errors_" + s;
    const std::string body = fmt::format(
        "set title {}\nset style data histograms\nset style histogram clustered gap 1\n"
        "set style fill solid 0.85 border -1\nset boxwidth 0.9\nset yrange [0:*]\nset ylabel {}\n"
        "set key top left box opaque noenhanced autotitle columnheader\n"
        "plot for [i=2:{}] \"{}.dat\" using i:xtic(1)\n",
        gp_quote(s + ": mean absolute error against the reference"), gp_quote("mean |e| [" + unit_label(unit) + "]"),
        runs.size() + 1, name);
    if (auto r =
            b.add({name, s + ": mean absolute error per run",
                   "Mean absolute error of the calibrated signal per axis, one bar per run (seed figs. 4.6, 4.7)."},
                  dat, {s + ": mean absolute error per axis and run", 800, 420, body});
        !r)
      return r;
  }
  return {};
}

imucal::Result<void> encoder_figures(Builder& b, const ReportInput& in) {
  for (const auto& [axis, lut] : in.luts) {
    if (!lut) continue;
    const std::string name = "encoder_" + axis;
    const double dpc = lut->deg_per_count();
    const auto e = lut->correction_counts();
    const auto q = lut->quantised_counts();
    std::string dat = "# reading_deg error_before_deg error_after_deg (after: the int16 firmware table)\n";
    for (std::size_t c = 0; c < e.size(); ++c)
      dat += fmt::format("{:.6g} {:.6g} {:.6g}\n", c * dpc, e[c] * dpc, (e[c] - q[c]) * dpc);
    const std::string body = fmt::format(
        "set title {}\nset xlabel \"encoder reading [°]\"\nset ylabel \"error [°]\"\nset xrange [0:360]\n"
        "set xtics 45\nplot \"{}.dat\" using 1:2 with lines lw 1.5 lc rgb \"#d62728\" title \"before: reading − true "
        "(the table)\", \"\" using 1:3 with lines lw 1.5 lc rgb \"#1f4fbf\" title \"after: corrected by the int16 "
        "table\"\n",
        gp_quote(fmt::format("servo {}: encoder error, peak-to-peak {:.3f}° before", axis, lut->peak_to_peak_deg())),
        name);
    if (auto r = b.add({name, "servo " + axis + ": encoder table",
                        "The encoder's periodic error as the table models it (before) and what the servo's "
                        "integer table leaves of it (after): the quantisation to whole counts."},
                       dat, {"servo " + axis + ": encoder error before and after the table", 1000, 420, body});
        !r)
      return r;
  }
  return {};
}

// Encoder self-calibration: the fitted error e(φ) of each axis with its ±1σ band. The
// band is √Σ_k (σ_ck cos kφ)² + (σ_sk sin kφ)²: the coefficients' own σ, their
// correlations left out (the fit reports the marginal σ only).
imucal::Result<void> encoder_curve_figures(Builder& b, const ReportInput& in) {
  for (const auto& c : in.encoder_curves) {
    const std::string axis(1, c.axis);
    const std::string name = "encoder_selfcal_" + axis;
    std::string dat = "# reading_deg e_deg sigma_deg e_minus_sigma_deg e_plus_sigma_deg (e = reading - true)\n";
    double peak = 0;
    for (int d = 0; d <= 360; ++d) {
      const double phi = d * imucal::kDegToRad;
      double e = 0, var = 0;
      for (std::size_t k = 0; k < c.order.size(); ++k) {
        const double co = std::cos(c.order[k] * phi), si = std::sin(c.order[k] * phi);
        e += c.cos_deg[k] * co + c.sin_deg[k] * si;
        var += std::pow(c.cos_sd_deg[k] * co, 2) + std::pow(c.sin_sd_deg[k] * si, 2);
      }
      const double sd = std::sqrt(var);
      peak = std::max(peak, std::abs(e));
      dat += fmt::format("{} {:.6g} {:.6g} {:.6g} {:.6g}\n", d, e, sd, e - sd, e + sd);
    }
    std::string orders;
    for (int k : c.order) orders += (orders.empty() ? "" : ", ") + std::to_string(k);
    const std::string body = fmt::format(
        "set title {}\nset xlabel \"encoder reading φ [°]\"\nset ylabel \"e(φ) [°]\"\nset xrange [0:360]\n"
        "set xtics 45\nset style fill transparent solid 0.3 noborder\n"
        "plot \"{}.dat\" using 1:4:5 with filledcurves lc rgb \"#d62728\" title \"±1σ\", "
        "\"\" using 1:2 with lines lw 2 lc rgb \"#d62728\" title \"fitted e(φ) = reading − true\"\n",
        gp_quote(fmt::format("servo {}: encoder error fitted by self-calibration (orders {}), peak {:.4f}°", axis,
                             orders, peak)),
        name);
    if (auto r = b.add({name, "servo " + axis + ": fitted encoder error e(φ)",
                        "The encoder's periodic error as the fit estimated it (encoder self-calibration; the harmonics "
                        "table in the parameters), reading − true, with its ±1σ band from the coefficients' own σ "
                        "(their correlations left out). The correction applied is reading − e(φ)."},
                       dat, {"servo " + axis + ": fitted encoder error with ±1 sigma", 1000, 420, body});
        !r)
      return r;
  }
  return {};
}

// The magnetometer: its calibrated field (M·raw + b) against the field the fit found,
// C_SW(θ)·m_W, over the run, and their difference. The angles are the encoder readings as
// logged (no encoder table, no τ), so the residual is a little above the fit's own.
imucal::Result<void> mag_figures(Builder& b, const ReportInput& in) {
  if (!in.magnetometer || !in.calibration || !in.log) return {};
  const auto& m = *in.magnetometer;
  const auto it = in.calibration->sensors.find(m.sensor);
  if (it == in.calibration->sensors.end() || !in.log->has_sensor(m.sensor)) return {};
  const auto& cal = it->second;
  const auto& log = *in.log;
  const auto& t = log.at("t");
  const auto& ax = log.at("x_angle_meas");
  const auto& ay = log.at("y_angle_meas");
  std::vector<const std::vector<double>*> raw;
  for (const char* a : kAxisName) raw.push_back(&log.at(fmt::format("{}_{}", m.sensor, a)));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::vector<double>> cols(9, std::vector<double>(t.size(), nan));
  for (std::size_t i = 0; i < t.size(); ++i) {
    const Eigen::Vector3d y((*raw[0])[i], (*raw[1])[i], (*raw[2])[i]);
    if (!y.allFinite() || !finite(ax[i]) || !finite(ay[i])) continue;
    const Eigen::Vector3d c = cal.map.M * y + cal.map.b;
    const Eigen::Vector3d p = imucal::C_inner_base(ax[i] * imucal::kDegToRad, ay[i] * imucal::kDegToRad) * m.field_base;
    for (int a = 0; a < 3; ++a) {
      cols[a][i] = p[a];
      cols[3 + a][i] = c[a];
      cols[6 + a][i] = c[a] - p[a];
    }
  }
  std::vector<const std::vector<double>*> ptrs;
  for (const auto& c : cols) ptrs.push_back(&c);
  const std::string name = m.sensor + "_field";
  const std::string unit = unit_label(cal.unit);
  const std::string dat = "# t_s model_x model_y model_z cal_x cal_y cal_z res_x res_y res_z (" + cal.unit +
                          "); min/max per time bucket\n" + envelope_table(t, ptrs, kEnvelopeBuckets);
  const std::string trange = time_range(t);
  std::string panels;
  for (int a = 0; a < 3; ++a) {
    panels += time_xlabel(a) + trange +
              fmt::format("set ylabel {}\n", gp_quote(std::string(kAxisName[a]) + " [" + unit + "]"));
    panels += fmt::format(
        "plot \"{0}.dat\" using 1:{1} with lines lw 1.2 lc rgb \"#1f4fbf\" title \"C_SW·m_W\", "
        "\"\" using 1:{2} with lines lw 0.8 lc rgb \"#d62728\" title \"calibrated\"\n",
        name, 2 + a, 5 + a);
    panels += fmt::format("set ylabel {}\n", gp_quote(std::string("e_") + kAxisName[a] + " [" + unit + "]"));
    panels += fmt::format("plot \"{0}.dat\" using 1:{1} with lines lw 1 lc rgb \"{2}\" title \"calibrated − model\"\n",
                          name, 8 + a, kAxisColour[a]);
  }
  return b.add(
      {name, m.sensor + ": calibrated field against the fitted field",
       "The magnetometer's calibrated field (red) on the field the fit found, m_W turned into S by the "
       "gimbal's angles (blue), per axis, and their difference (right). The angles are the encoder "
       "readings as logged (no encoder table, no time offset), so the difference is a little larger than "
       "the fit's own residual."},
      dat,
      {m.sensor + ": calibrated field and model", 1100, 760,
       multiplot(
           "3,2",
           fmt::format("{}: calibrated field (red) and the fitted field turned into S (blue) [{}]; right: difference",
                       m.sensor, unit),
           panels)});
}

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return buf;
}

std::string calibration_html(const imucal::Calibration& c) {
  std::string h =
      "<table class=\"num\"><tr><th>sensor</th><th>unit</th><th>model</th><th>matrix M (SI per count)</th>"
      "<th>offset b</th><th>lever arm [mm]</th><th>τ [ms]</th><th>mean |e| x, y, z</th></tr>\n";
  for (const auto& [name, s] : c.sensors) {
    std::string m;
    for (int r = 0; r < 3; ++r)
      m += fmt::format("{:+.6e} {:+.6e} {:+.6e}{}", s.map.M(r, 0), s.map.M(r, 1), s.map.M(r, 2), r < 2 ? "<br>" : "");
    h += fmt::format(
        "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"mono\">{}</td><td class=\"mono\">{:+.5f}<br>{:+.5f}<br>{:+.5f}</td>"
        "<td class=\"mono\">{}</td><td>{:.3f}</td><td class=\"mono\">{:.4g}<br>{:.4g}<br>{:.4g}</td></tr>\n",
        html_escape(name), html_escape(s.unit), html_escape(s.model), m, s.map.b.x(), s.map.b.y(), s.map.b.z(),
        s.lever_arm_m ? fmt::format("{:.1f}<br>{:.1f}<br>{:.1f}", s.lever_arm_m->x() * 1e3, s.lever_arm_m->y() * 1e3,
                                    s.lever_arm_m->z() * 1e3)
                      : "—",
        s.time_offset_s * 1e3, s.residual.mean_abs.x(), s.residual.mean_abs.y(), s.residual.mean_abs.z());
  }
  h += fmt::format("</table>\n<p>Gravity {} m/s², base tilt [{:.4f}, {:.4f}]°.</p>\n", c.gravity_m_s2,
                   c.base_tilt_rad.x() * imucal::kRadToDeg, c.base_tilt_rad.y() * imucal::kRadToDeg);
  return h;
}

// "1.23e-04" or "—" for a value not known.
std::string num_or_dash(double v, std::string_view spec) {
  return std::isfinite(v) ? fmt::format(fmt::runtime(spec), v) : std::string("—");
}

// The verdict panel: per sensor, the residual RMS against the sensor's noise figure, the
// largest 1σ of each parameter group, and the warnings. Each row carries its numbers as
// data-* attributes (what tests/cli/report.sh reads back).
std::string verdict_html(const ReportInput& in) {
  if (in.verdicts.empty() && in.general_warnings.empty()) return {};
  std::string h = "<section id=\"verdict\"><h2>Verdict</h2>\n";
  h += fmt::format(
      "<p>Per sensor: the {} per axis against the sensor's white noise per sample (σ). A ratio near 1 means the "
      "calibrated signal is as good as the sensor; above it, the rest is the reference's own noise (the "
      "differentiated encoder angles) or error the model lacks — the residual figures below tell which. "
      "The largest 1σ of each parameter group (of the fit, as the calibration file stores it) says how well the "
      "fit's run determined the parameters.</p>\n",
      html_escape(in.verdict_basis));
  h += "<table class=\"num\"><tr><th>sensor</th><th>RMS x, y, z</th><th>noise σ</th><th>RMS / σ (worst axis)</th>"
       "<th>worst 1σ: scale [ppm]</th><th>angle [°]</th><th>offset</th><th>lever arm [mm]</th><th>warnings</th></tr>\n";
  for (const auto& v : in.verdicts) {
    const double worst = v.rms.maxCoeff();
    const double ratio = v.noise_sigma > 0 ? worst / v.noise_sigma : std::numeric_limits<double>::quiet_NaN();
    const std::string u = html_escape(unit_label(v.unit));
    std::string warn;
    for (const auto& w : v.warnings) warn += (warn.empty() ? "" : "<br>") + html_escape(w);
    h += fmt::format(
        "<tr class=\"verdict\" data-sensor=\"{0}\" data-rms-max=\"{1:.6g}\" data-noise=\"{2:.6g}\" data-ratio=\"{3}\" "
        "data-scale-ppm=\"{4}\" data-angle-deg=\"{5}\" data-offset=\"{6}\" data-lever-mm=\"{7}\" data-warnings=\"{8}\">"
        "<td>{0}</td><td class=\"mono\">{9:.4g}, {10:.4g}, {11:.4g} {12}</td><td "
        "class=\"mono\">{13}<br><small>{14}</small></td>"
        "<td class=\"mono\"><b>{15}</b></td><td class=\"mono\">{16}</td><td class=\"mono\">{17}</td>"
        "<td class=\"mono\">{18}</td><td class=\"mono\">{19}</td><td class=\"{20}\">{21}</td></tr>\n",
        html_escape(v.sensor), worst, v.noise_sigma, num_or_dash(ratio, "{:.6g}"), num_or_dash(v.scale_ppm, "{:.4g}"),
        num_or_dash(v.angle_deg, "{:.4g}"), num_or_dash(v.offset, "{:.4g}"), num_or_dash(v.lever_mm, "{:.4g}"),
        v.warnings.size(), v.rms.x(), v.rms.y(), v.rms.z(), u,
        v.noise_sigma > 0 ? fmt::format("{:.4g} {}", v.noise_sigma, u) : std::string("—"), html_escape(v.noise_source),
        std::isfinite(ratio) ? fmt::format("{:.2f}", ratio) : std::string("—"), num_or_dash(v.scale_ppm, "{:.0f}"),
        num_or_dash(v.angle_deg, "{:.4f}"), std::isfinite(v.offset) ? fmt::format("{:.2g} {}", v.offset, u) : "—",
        num_or_dash(v.lever_mm, "{:.2f}"), v.warnings.empty() ? "" : "warn", v.warnings.empty() ? "none" : warn);
  }
  h += "</table>\n";
  if (!in.general_warnings.empty()) {
    h += "<ul class=\"warn\">\n";
    for (const auto& w : in.general_warnings) h += "<li>warning: " + html_escape(w) + "</li>\n";
    h += "</ul>\n";
  }
  return h + "</section>\n";
}

}  // namespace

void set_command_line(int argc, char** argv) {
  std::string s;
  for (int i = 0; i < argc; ++i) {
    std::string a = argv[i];
    const bool plain = !a.empty() && a.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=,:+@%") ==
                                         std::string::npos;
    if (!plain) {
      std::string q = "'";
      for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
      a = q + "'";
    }
    s += (i ? " " : "") + a;
  }
  command_line_storage() = s;
}

const std::string& command_line() { return command_line_storage(); }

std::string sha256_hex_of_file(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return {};
  sha256_ctx ctx;
  sha256_init(&ctx);
  std::vector<char> buf(1 << 16);
  while (f) {
    f.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto n = f.gcount();
    if (n > 0) sha256_update(&ctx, static_cast<std::size_t>(n), reinterpret_cast<const std::uint8_t*>(buf.data()));
  }
  if (f.bad()) return {};
  std::uint8_t digest[SHA256_DIGEST_SIZE];
  sha256_digest(&ctx, SHA256_DIGEST_SIZE, digest);
  std::string hex;
  for (auto d : digest) hex += fmt::format("{:02x}", d);
  return hex;
}

std::string base64(std::string_view bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    for (int k = 3; k >= 0; --k) out += kAlphabet[(v >> (6 * k)) & 63];
  }
  if (const std::size_t rest = bytes.size() - i; rest > 0) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (rest == 2) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += rest == 2 ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

imucal::Result<ReportSummary> write_report(const std::filesystem::path& dir, const ReportInput& in) {
  std::error_code ec;
  // One level, as check_output_folder() promised: a typo in a parent is refused, not created.
  fs::create_directory(dir, ec);
  if (ec) return fail(Errc::io_error, fmt::format("cannot create {}: {}", dir.string(), ec.message()));
  Builder b{dir, {}};
  if (in.calibration && in.log && in.applied)
    for (const auto& [name, s] : in.calibration->sensors)
      if (in.log->has_sensor(name))
        if (auto r = sensor_figures(b, in, name, s); !r) return std::unexpected(r.error());
  if (auto r = mag_figures(b, in); !r) return std::unexpected(r.error());
  if (auto r = encoder_curve_figures(b, in); !r) return std::unexpected(r.error());
  if (auto r = encoder_figures(b, in); !r) return std::unexpected(r.error());
  if (auto r = error_figures(b, in); !r) return std::unexpected(r.error());

  std::string render = "# Renders every figure of this report as PNG and SVG: gnuplot render.gp\n";
  for (const auto& f : b.figures)
    render += fmt::format("fmt = \"png\"; load \"{0}.gp\"; reset\nfmt = \"svg\"; load \"{0}.gp\"; reset\n", f.name);
  if (auto w = write_text(dir / "render.gp", render); !w) return std::unexpected(w.error());

  const std::string exe = cli::find_gnuplot();
  if (exe.empty())
    return fail(Errc::unavailable,
                fmt::format("gnuplot is not installed (Debian: apt-get install gnuplot-nox); the data and scripts "
                            "are in {}, render them with `gnuplot render.gp` there",
                            dir.string()));
  const auto start = std::chrono::steady_clock::now();
  if (auto r = cli::run_gnuplot(exe, dir); !r) return std::unexpected(r.error());
  ReportSummary sum;
  sum.render_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  // index.html
  std::string h = fmt::format(
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>{0}</title>\n<style>\n"
      "body{{font-family:sans-serif;max-width:1150px;margin:1em auto;padding:0 1em;color:#222}}\n"
      "table{{border-collapse:collapse;margin:.5em 0}}td,th{{border:1px solid #ccc;padding:3px 6px;text-align:left;"
      "vertical-align:top}}\n.mono,pre,code{{font-family:monospace;font-size:12px}}pre{{background:#f6f6f6;padding:."
      "6em;"
      "overflow-x:auto}}\nfigure{{margin:1.2em 0}}figure img{{width:100%;height:auto;border:1px solid #ddd}}\n"
      "figcaption{{font-size:13px;color:#444}}.warn{{color:#a40}}\n"
      "nav ol.figs{{columns:2;font-size:14px}}#verdict small{{color:#666}}\n</style></head><body>\n<h1>{0}</h1>\n",
      html_escape(in.title));
  h += verdict_html(in);
  h += "<nav id=\"figure-index\"><h2>Contents</h2>\n<ol>\n";
  if (!in.truth_text.empty()) h += "<li><a href=\"#truth\">Comparison with the truth</a></li>\n";
  h += "<li><a href=\"#provenance\">Provenance</a></li>\n<li><a href=\"#parameters\">Parameters</a></li>\n"
       "<li>Figures<ol class=\"figs\">\n";
  for (const auto& f : b.figures)
    h += fmt::format("<li><a class=\"fig\" href=\"#{}\">{}</a></li>\n", f.name, html_escape(f.title));
  h += "</ol></li>\n</ol></nav>\n";
  if (!in.truth_text.empty())
    h += fmt::format(
        "<section id=\"truth\"><h2>Comparison with the truth</h2>\n<p>Against <code>{}</code>.</p>\n"
        "<pre>{}</pre></section>\n",
        html_escape(in.truth_label), html_escape(in.truth_text));
  h += "<h2 id=\"provenance\">Provenance</h2>\n<table>\n";
  h += fmt::format("<tr><th>software</th><td>gimbal-imucal {} (imucal-fit)</td></tr>\n", GIMBALCAL_VERSION);
  h += fmt::format("<tr><th>written</th><td>{}</td></tr>\n", now_utc());
  h += fmt::format("<tr><th>command line</th><td><code>{}</code></td></tr>\n</table>\n", html_escape(command_line()));
  h += "<table><tr><th>input file</th><th>bytes</th><th>SHA-256</th></tr>\n";
  for (const auto& f : in.input_files) {
    const auto size = fs::file_size(f, ec);
    h += fmt::format("<tr><td>{}</td><td>{}</td><td class=\"mono\">{}</td></tr>\n", html_escape(f),
                     ec ? std::string("?") : std::to_string(size), sha256_hex_of_file(f));
  }
  h += "</table>\n<h2 id=\"parameters\">Parameters</h2>\n";
  if (in.calibration) h += calibration_html(*in.calibration);
  if (!in.parameter_text.empty()) h += "<pre>" + html_escape(in.parameter_text) + "</pre>\n";
  if (!in.warnings.empty()) {
    h += "<ul class=\"warn\">\n";
    for (const auto& w : in.warnings) h += "<li>warning: " + html_escape(w) + "</li>\n";
    h += "</ul>\n";
  }
  h += "<h2>Figures</h2>\n<p>Each figure is also in this folder as PNG and SVG, with its data (<code>.dat</code>) and "
       "gnuplot script (<code>.gp</code>): edit a script and run <code>gnuplot NAME.gp</code> (or "
       "<code>gnuplot -e \"fmt='svg'\" NAME.gp</code>), or <code>gnuplot render.gp</code> for all.</p>\n";
  for (const auto& f : b.figures) {
    const std::string png = read_bytes(dir / (f.name + ".png"));
    if (png.empty()) return fail(Errc::invalid_data, "gnuplot wrote no " + f.name + ".png");
    h += fmt::format(
        "<figure id=\"{0}\"><h3>{1}</h3><img alt=\"{1}\" src=\"data:image/png;base64,{2}\">\n"
        "<figcaption>{3} Files: <code>{0}.svg</code>, <code>{0}.png</code>, <code>{0}.gp</code>.</figcaption></figure>\n",
        f.name, html_escape(f.title), base64(png), html_escape(f.caption));
    ++sum.figures;
  }
  h += "</body></html>\n";
  sum.index = dir / "index.html";
  if (auto w = write_text(sum.index, h); !w) return std::unexpected(w.error());
  sum.html_bytes = h.size();
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file()) sum.folder_bytes += e.file_size();
  return sum;
}

}  // namespace imucal_fit
