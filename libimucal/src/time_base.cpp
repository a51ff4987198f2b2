// The time base (time_base.hpp): grid coordinates per row, segments, and a one-sided
// line fit per segment.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <imucal/time_base.hpp>

namespace imucal {

std::string_view to_string(TimeSource s) noexcept {
  switch (s) {
    case TimeSource::sample_clock: return "sample_clock";
    case TimeSource::index_fit: return "imu_data_index";
    case TimeSource::row_fit: return "row_order";
  }
  return "?";
}

std::string TimeBaseOptions::validate() const {
  if (!(nominal_rate_hz >= 0) || !std::isfinite(nominal_rate_hz)) return "nominal_rate_hz must be >= 0";
  if (!(segment_break_s > 0) || !std::isfinite(segment_break_s)) return "segment_break_s must be > 0";
  return {};
}

namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
// Segments' grids lie this far apart, so no filter window reaches across.
constexpr std::int64_t kSegmentSeparation = std::int64_t{1} << 24;
// t within this share of a step of the line everywhere: a sample clock, kept as it is.
constexpr double kSampleClockTolerance = 0.02;
// imu_data_index is the gateway's 16-bit counter (protocol.hpp).
constexpr double kIndexModulus = 65536.0;

double median(std::vector<double> v) {
  if (v.empty()) return kNan;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// 1.4826·MAD: the standard deviation for Gaussian data, robust to lumps and outliers.
double robust_spread(const std::vector<double>& r) {
  if (r.size() < 2) return 0.0;
  const double m = median(r);
  std::vector<double> d(r.size());
  for (std::size_t i = 0; i < r.size(); ++i) d[i] = std::abs(r[i] - m);
  return 1.4826 * median(std::move(d));
}

// Two rows are copies when every column but t holds the same value (NaN equal to NaN).
bool same_row(const RunLog& log, std::size_t t_col, std::size_t a, std::size_t b) {
  for (std::size_t c = 0; c < log.columns(); ++c) {
    if (c == t_col) continue;
    const auto& col = *log.find(log.column_names()[c]);
    const double x = col[a], y = col[b];
    if (!(x == y) && !(std::isnan(x) && std::isnan(y))) return false;
  }
  return true;
}

// The median over blocks of rows of Δt/Δn: the sample period, robust to lumps
// (a block spans many lumps) and to a gap or step inside one block.
double period_estimate(const std::vector<double>& t, const std::vector<std::int64_t>& n) {
  const std::size_t m = t.size();
  if (m < 2) return kNan;
  const std::size_t block = std::clamp<std::size_t>(m / 4, 1, 1000);
  std::vector<double> q;
  for (std::size_t i = 0; i + block < m; i += block) {
    const double dn = static_cast<double>(n[i + block] - n[i]);
    const double dt = t[i + block] - t[i];
    if (dn > 0 && dt > 0) q.push_back(dt / dn);
  }
  if (q.empty()) {
    const double dn = static_cast<double>(n.back() - n.front());
    return dn > 0 && t.back() > t.front() ? (t.back() - t.front()) / dn : kNan;
  }
  return median(std::move(q));
}

struct Line {
  double a = 0, b = 0;  // t ≈ a + b·(n − n0)
};

// The lower convex hull of (n, t) (n strictly increasing) and its edge under the
// mean n: among lines below every point, the one with the least Σ(t − line).
Line lower_hull_fit(const std::vector<double>& t, const std::vector<std::int64_t>& n, std::size_t lo,
                    std::size_t hi, double fallback_step) {
  const std::int64_t n0 = n[lo];
  const auto x = [&](std::size_t i) { return static_cast<double>(n[i] - n0); };
  std::vector<std::size_t> hull;
  hull.reserve(64);
  for (std::size_t i = lo; i < hi; ++i) {
    while (hull.size() >= 2) {
      const std::size_t p = hull[hull.size() - 2], q = hull.back();
      // Drop q when it lies on or above the segment p → i.
      const double cross = (x(q) - x(p)) * (t[i] - t[p]) - (t[q] - t[p]) * (x(i) - x(p));
      if (cross <= 0) hull.pop_back();
      else break;
    }
    hull.push_back(i);
  }
  if (hull.size() < 2) return {t[lo], fallback_step};
  double mean_x = 0;
  for (std::size_t i = lo; i < hi; ++i) mean_x += x(i);
  mean_x /= static_cast<double>(hi - lo);
  std::size_t e = 0;
  while (e + 2 < hull.size() && x(hull[e + 1]) < mean_x) ++e;
  const std::size_t p = hull[e], q = hull[e + 1];
  const double b = (t[q] - t[p]) / (x(q) - x(p));
  if (!(b > 0)) return {t[lo], fallback_step};
  return {t[p] - b * x(p), b};
}

std::string grid_rate_text(double hz) {
  return std::abs(hz - std::round(hz)) < 0.05 * std::max(1.0, hz * 1e-3) ? fmt::format("{:.0f}", hz)
                                                                           : fmt::format("{:.4g}", hz);
}

}  // namespace

Result<TimeBase> time_base(const RunLog& log, const TimeBaseOptions& o) {
  if (const auto err = o.validate(); !err.empty()) return fail(Errc::invalid_data, err);
  const RunLog::Column* tc = log.find("t");
  if (!tc) return fail(Errc::invalid_data, "the log has no column 't'");
  const auto& t = *tc;
  const std::size_t rows = log.rows();
  std::size_t t_col = 0;
  while (log.column_names()[t_col] != "t") ++t_col;

  TimeBase tb;
  tb.instant_s.assign(rows, kNan);
  tb.grid.assign(rows, TimeBase::kNoGrid);

  // Rows with a time, and their index (NaN where absent).
  std::vector<std::size_t> cand;
  cand.reserve(rows);
  for (std::size_t i = 0; i < rows; ++i)
    if (std::isfinite(t[i])) cand.push_back(i);
  if (cand.empty()) return fail(Errc::invalid_data, "no row has a time (column 't' is empty)");
  const RunLog::Column* index = log.find("imu_data_index");

  // The index's usual step (1, or 2 in reduced telemetry) and whether it advances with
  // the rows: then it is the grid; else the row order is (an IMU slower than the rows).
  double index_step = 1;
  bool use_index = false;
  if (index) {
    std::vector<double> steps;
    std::size_t finite = 0, repeats = 0;
    double prev = kNan;
    for (std::size_t i : cand) {
      const double v = (*index)[i];
      if (!std::isfinite(v) || v != std::floor(v)) continue;
      ++finite;
      if (std::isfinite(prev)) {
        double d = v - prev;
        if (d < 0 && d + kIndexModulus > 0 && d + kIndexModulus < kIndexModulus / 2) d += kIndexModulus;
        if (d == 0) ++repeats;
        else if (d > 0 && d <= 16) steps.push_back(d);
      }
      prev = v;
    }
    if (!steps.empty()) {
      std::sort(steps.begin(), steps.end());
      double best = steps.front();
      std::size_t best_count = 0;
      for (std::size_t i = 0; i < steps.size();) {
        std::size_t j = i;
        while (j < steps.size() && steps[j] == steps[i]) ++j;
        if (j - i > best_count) best_count = j - i, best = steps[i];
        i = j;
      }
      index_step = best;
      use_index = finite >= cand.size() / 2 && repeats <= finite / 10;
    }
  }

  // Grid coordinates of the kept rows; segment starts where the index restarts.
  std::vector<std::size_t> kept;          // log rows
  std::vector<std::int64_t> n;            // their grid coordinate
  std::vector<std::size_t> seg_start{0};  // into kept
  kept.reserve(cand.size());
  n.reserve(cand.size());
  {
    double prev_index = kNan;
    std::size_t prev_row = rows;
    std::int64_t skipped = 0;  // duplicates since the last kept row
    std::int64_t debt = 0;  // rows placed on grid points their index did not claim (stale IMU rows)
    for (std::size_t i : cand) {
      const double v = index ? (*index)[i] : kNan;
      const bool has_v = std::isfinite(v);
      if (index && has_v && prev_row < rows && v == prev_index && same_row(log, t_col, prev_row, i)) {
        tb.duplicate_rows.push_back(i);
        ++skipped;
        continue;
      }
      std::int64_t advance = 1;
      bool restart = false;
      if (kept.empty()) {
        advance = 0;
      } else if (use_index && has_v && std::isfinite(prev_index)) {
        double d = v - prev_index;
        if (d < 0 && d + kIndexModulus > 0 && d + kIndexModulus < kIndexModulus / 2) d += kIndexModulus;
        const double j = std::round(d / index_step);
        if (j < 0 || j > 1e6) {
          restart = true;
        } else if (j == 0) {
          ++debt;  // no new IMU sample; the row is still the next servo sample
        } else {
          const auto jj = static_cast<std::int64_t>(j);
          advance = std::max<std::int64_t>(1, jj - debt);
          debt -= jj - advance;
        }
      } else if (use_index && !has_v) {
        ++debt;  // a row without IMU data, as a repeat
      } else if (!use_index) {
        // Rows without t still hold a grid point; duplicates do not.
        advance = static_cast<std::int64_t>(i - prev_row) - skipped;
      }
      if (restart) {
        seg_start.push_back(kept.size());
        debt = 0;
        advance = kSegmentSeparation;
      }
      n.push_back(kept.empty() ? 0 : n.back() + advance);
      kept.push_back(i);
      if (has_v) prev_index = v;
      prev_row = i;
      skipped = 0;
    }
  }
  std::vector<double> tk(kept.size());
  for (std::size_t k = 0; k < kept.size(); ++k) tk[k] = t[kept[k]];

  // The period, then steps in t the grid does not explain: new segments.
  double period = period_estimate(tk, n);
  if (!std::isfinite(period) || !(period > 0)) {
    if (kept.size() == 1) period = o.nominal_rate_hz > 0 ? 1.0 / o.nominal_rate_hz : 1.0;
    else return fail(Errc::invalid_data, "column 't' does not advance (every row has the same time)");
  }
  // Row order with regular stamps (most steps one period): a step of k periods is a
  // gap of k − 1 rows. With lumps of equal stamps a step says nothing about lost rows.
  if (!use_index && kept.size() > 2) {
    std::size_t regular = 0;
    for (std::size_t k = 1; k < kept.size(); ++k) {
      const double q = (tk[k] - tk[k - 1]) / (period * static_cast<double>(n[k] - n[k - 1]));
      if (q > 0.5 && q < 1.5) ++regular;
    }
    if (regular >= 9 * (kept.size() - 1) / 10) {
      std::int64_t shift = 0;
      for (std::size_t k = 1; k < kept.size(); ++k) {
        const double dn = static_cast<double>(n[k] + shift - n[k - 1]);
        const double q = (tk[k] - tk[k - 1]) / period;
        if (q > dn + 0.5) shift += static_cast<std::int64_t>(std::round(q - dn));
        n[k] += shift;
      }
      if (shift > 0) period = period_estimate(tk, n);
    }
  }
  {
    std::vector<std::size_t> starts;
    std::size_t s = 0;
    for (std::size_t k = 0; k < kept.size(); ++k) {
      if (s < seg_start.size() && seg_start[s] == k) {
        starts.push_back(k);
        ++s;
        continue;
      }
      const double expected = period * static_cast<double>(n[k] - n[k - 1]);
      if (std::abs(tk[k] - tk[k - 1] - expected) > o.segment_break_s) {
        starts.push_back(k);
        for (std::size_t j = k; j < kept.size(); ++j) n[j] += kSegmentSeparation;
      }
    }
    seg_start = std::move(starts);
  }

  // Nominal rate: given, else the metadata's when the rows agree with it.
  double nominal = o.nominal_rate_hz;
  if (nominal <= 0) {
    const std::string meta = log.meta("rate_hz");
    double v = 0;
    const auto r = std::from_chars(meta.data(), meta.data() + meta.size(), v);
    if (r.ec == std::errc() && v > 0 && std::isfinite(v)) {
      if (std::abs(v * period - 1) < 0.02) nominal = v;
      else
        tb.warnings.push_back(fmt::format("rate_hz {:g} in the metadata does not match the rows' {:.4g} Hz; "
                                          "the rows' rate is used",
                                          v, 1.0 / period));
    }
  }

  // One line per segment.
  std::size_t most = 0;
  double weighted_rate = 0;
  std::size_t total = 0;
  for (std::size_t s = 0; s < seg_start.size(); ++s) {
    const std::size_t lo = seg_start[s], hi = s + 1 < seg_start.size() ? seg_start[s + 1] : kept.size();
    TimeSegment seg;
    seg.first_row = kept[lo];
    seg.last_row = kept[hi - 1];
    seg.samples = hi - lo;
    for (std::size_t k = lo + 1; k < hi; ++k)
      if (n[k] - n[k - 1] > 1) ++seg.gaps, seg.missing += static_cast<std::size_t>(n[k] - n[k - 1] - 1);
    const Line line = lower_hull_fit(tk, n, lo, hi, period);
    seg.step_s = line.b;
    seg.t0_s = line.a;
    std::vector<double> resid(hi - lo);
    double worst = 0;
    bool increasing = true;
    for (std::size_t k = lo; k < hi; ++k) {
      resid[k - lo] = tk[k] - (line.a + line.b * static_cast<double>(n[k] - n[lo]));
      worst = std::max(worst, std::abs(resid[k - lo]));
      if (k > lo && !(tk[k] > tk[k - 1])) increasing = false;
    }
    seg.jitter_s = robust_spread(resid);
    const bool clock = increasing && worst <= kSampleClockTolerance * line.b &&
                       (lo == 0 || tk[lo] > tb.instant_s[kept[lo - 1]]);
    seg.source = clock ? TimeSource::sample_clock : use_index ? TimeSource::index_fit : TimeSource::row_fit;
    double shift = 0;  // keep the instants increasing across segments
    if (!clock && !tb.segments.empty() && lo > 0) {
      const double prev = tb.instant_s[kept[lo - 1]];
      if (line.a <= prev) shift = prev + line.b - line.a;
    }
    for (std::size_t k = lo; k < hi; ++k) {
      tb.instant_s[kept[k]] = clock ? tk[k] : line.a + shift + line.b * static_cast<double>(n[k] - n[lo]);
      tb.grid[kept[k]] = n[k];
    }
    if (tb.segments.empty() || seg.samples > tb.segments[most].samples) most = tb.segments.size();
    weighted_rate += static_cast<double>(seg.samples) / line.b;
    total += seg.samples;
    tb.gaps += seg.gaps;
    tb.missing += seg.missing;
    tb.segments.push_back(seg);
  }
  const TimeSegment& largest = tb.segments[most];
  tb.source = largest.source;
  tb.jitter_s = largest.jitter_s;
  tb.rate_hz = weighted_rate / static_cast<double>(total);
  tb.nominal_rate_hz = nominal;
  if (nominal > 0) {
    tb.drift_ppm = (tb.rate_hz / nominal - 1.0) * 1e6;
    if (std::abs(tb.drift_ppm) > 1000 && tb.source == TimeSource::row_fit)
      tb.warnings.push_back(fmt::format(
          "the rows span {:+.0f} ppm more time than rate_hz {:g} gives: rows may be missing, and without "
          "imu_data_index their place cannot be found",
          -tb.drift_ppm, nominal));
  }
  return tb;
}

std::string TimeBase::describe() const {
  std::string s = "time base: ";
  const std::string grid_hz = grid_rate_text(nominal_rate_hz > 0 ? nominal_rate_hz : rate_hz);
  if (source == TimeSource::sample_clock) {
    s += fmt::format("sample clock (t on a {} Hz grid)", grid_hz);
  } else {
    const double j = jitter_s;
    const std::string jitter = j >= 1e-3 ? fmt::format("{:.3g} ms", j * 1e3) : fmt::format("{:.2g} ms", j * 1e3);
    s += fmt::format("receive stamps, {} jitter -> {} Hz grid from {}", jitter, grid_hz,
                     source == TimeSource::index_fit ? "imu_data_index" : "the row order");
  }
  if (nominal_rate_hz > 0 && std::abs(drift_ppm) >= 0.5) s += fmt::format(", drift {:+.0f} ppm", drift_ppm);
  if (gaps) s += fmt::format(", {} gap{} ({} samples)", gaps, gaps == 1 ? "" : "s", missing);
  if (segments.size() > 1) s += fmt::format(", {} segments", segments.size());
  if (!duplicate_rows.empty())
    s += fmt::format(", {} duplicated row{} dropped", duplicate_rows.size(), duplicate_rows.size() == 1 ? "" : "s");
  return s;
}

std::string TimeBase::json() const {
  nlohmann::ordered_json j;
  j["source"] = std::string(to_string(source));
  j["rate_hz"] = rate_hz;
  if (nominal_rate_hz > 0) j["nominal_rate_hz"] = nominal_rate_hz;
  j["drift_ppm"] = drift_ppm;
  j["jitter_s"] = jitter_s;
  j["gaps"] = gaps;
  j["missing_samples"] = missing;
  j["duplicates"] = duplicate_rows.size();
  j["segments"] = segments.size();
  return j.dump();
}

void record_time_bases(Calibration& calibration, std::span<const TimeBase> per_log) {
  if (per_log.empty()) return;
  calibration.extra["time_base"] = per_log.front().json();
  if (per_log.size() < 2) return;
  nlohmann::ordered_json all = nlohmann::ordered_json::array();
  for (const auto& tb : per_log) all.push_back(nlohmann::ordered_json::parse(tb.json()));
  calibration.extra["time_base_per_log"] = all.dump();
}

}  // namespace imucal
