#include "samples.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

#include <imucal/differentiator.hpp>
#include <imucal/time_base.hpp>

namespace imucal::detail {

std::pair<double, double> raw_limits(SensorKind kind) {
  if (kind == SensorKind::mag) return {-2048.0, 2047.0};  // HMC5883L 12-bit
  return {-32768.0, 32767.0};
}

SensorTally& SensorTally::operator+=(const SensorTally& o) {
  rows += o.rows, repeated += o.repeated, saturated += o.saturated;
  settling += o.settling, ends += o.ends, filter += o.filter;
  return *this;
}

std::string too_few_samples(std::string_view sensor, std::size_t usable, std::size_t needed,
                            const SensorTally& t) {
  std::string s = std::string(sensor) + ": " + std::to_string(usable) + " of " + std::to_string(t.rows) +
                  " samples usable (need at least " + std::to_string(needed) + ")";
  const std::pair<std::size_t, const char*> rules[] = {
      {t.filter,
       "the matched filter's window needs its rows on the time base's grid, without repeated IMU samples and gaps "
       "(--no-matched-filter relaxes it)"},
      {t.ends, "the run's ends (--trim and the time offset's search range --tau-bound-ms) removed them"},
      {t.settling, "the settling time after reference changes (--settle-ms) removed them"},
      {t.saturated, "their axes sit at the sensor's integer limit (saturated)"},
      {t.repeated, "imu_data_index repeats on them (no new IMU sample)"},
  };
  const auto* worst = &rules[0];
  for (const auto& r : rules)
    if (r.first > worst->first) worst = &r;
  if (worst->first == 0) return s;
  return s + ": " + std::to_string(worst->first) + " dropped because " + worst->second;
}

Result<LogSamples> select_samples(const RunLog& log, const std::vector<std::string>& sensors,
                                  const ReferenceOptions& reference, const SelectionOptions& o,
                                  SelectionCounts& counts) {
  auto motion = reference_motion(log, reference);
  if (!motion) return std::unexpected(motion.error());
  LogSamples out;
  out.motion = std::move(*motion);
  const Motion& m = out.motion;

  std::vector<bool> fresh(m.size(), true), repeated(m.size(), false);
  if (const auto* index = log.find("imu_data_index"); index && o.drop_repeated_imu_samples) {
    // A recorder that logs every n-th IMU sample says so (`imu_index_step`): that step is no loss.
    const double step = std::max(1.0, std::atof(log.meta("imu_index_step").c_str()));
    double prev = std::numeric_limits<double>::quiet_NaN();
    for (std::size_t k = 0; k < m.size(); ++k) {
      const double v = (*index)[m.row[k]];
      if (std::isfinite(v) && std::isfinite(prev)) {
        if (v == prev) fresh[k] = false, repeated[k] = true, ++counts.repeated_rows;
        else if (v > prev + step + 0.5) ++counts.index_jumps;
      }
      if (std::isfinite(v)) prev = v;
    }
  }
  // Settling: rows within settle_s after a change of any commanded reference or mode.
  if (o.settle_s > 0) {
    double last_change = -std::numeric_limits<double>::infinity();
    const char* names[] = {"x_w_ref", "y_w_ref", "x_angle_ref", "y_angle_ref", "x_control_mode", "y_control_mode"};
    std::vector<const RunLog::Column*> cols;
    for (const char* n : names)
      if (const auto* c = log.find(n)) cols.push_back(c);
    for (std::size_t k = 0; k < m.size(); ++k) {
      if (k > 0)
        for (const auto* c : cols) {
          const double a = (*c)[m.row[k - 1]], b = (*c)[m.row[k]];
          if (std::isfinite(a) != std::isfinite(b) || (std::isfinite(a) && a != b)) last_change = m.t_s[k];
        }
      if (m.t_s[k] - last_change < o.settle_s && fresh[k]) fresh[k] = false, ++counts.settling;
    }
  }
  const double t_lo = m.t_s.front() + std::max(o.trim_start_s, o.edge_s);
  const double t_hi = m.t_s.back() - std::max(o.trim_end_s, o.edge_s);

  const std::size_t ns = sensors.size();
  std::vector<const RunLog::Column*> cols(3 * ns);
  std::vector<std::pair<double, double>> limits(ns);
  for (std::size_t s = 0; s < ns; ++s) {
    const SensorInfo* info = find_sensor(sensors[s]);
    for (int i = 0; i < 3; ++i) cols[3 * s + i] = &log.at(info->columns[i]);
    limits[s] = raw_limits(info->kind);
  }
  // Every row's raw value per sensor, NaN where it is missing or saturated.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::vector<Eigen::Vector3d>> raw(ns, std::vector<Eigen::Vector3d>(m.size()));
  std::vector<std::vector<char>> present(ns, std::vector<char>(m.size(), 0)), clipped = present;
  for (std::size_t k = 0; k < m.size(); ++k) {
    const std::size_t r = m.row[k];
    for (std::size_t s = 0; s < ns; ++s) {
      Eigen::Vector3d y((*cols[3 * s])[r], (*cols[3 * s + 1])[r], (*cols[3 * s + 2])[r]);
      present[s][k] = y.allFinite();
      if (!y.allFinite()) {
        y.setConstant(nan);
      } else if (o.exclude_saturated &&
                 ((y.array() <= limits[s].first).any() || (y.array() >= limits[s].second).any())) {
        if (fresh[k] && m.t_s[k] >= t_lo && m.t_s[k] <= t_hi) ++counts.saturated;
        clipped[s][k] = 1;
        y.setConstant(nan);
      }
      raw[s][k] = y;
    }
  }
  // Settling rows stay valid neighbours of a filter window, only not centres.
  std::vector<std::vector<double>> kernel(ns);  // per sensor, empty: unfiltered
  std::vector<std::vector<Eigen::Vector3d>> unfiltered;
  if (o.matched_filter && m.size() > 2) {
    const EffectiveKernels ek = effective_kernels(m.t_s, reference.differentiator);
    out.accel_kernel = ek.accel;
    for (std::size_t s = 0; s < ns; ++s) {
      const SensorKind kind = find_sensor(sensors[s])->kind;
      if (kind == SensorKind::accel) kernel[s] = ek.accel;
      else if (kind == SensorKind::gyro && reference.rate_source == RateSource::encoder) kernel[s] = ek.rate;
    }
    // The taps run over consecutive rows, as the engine filters the reference
    // (filter_accel_reference), so both sides hold the same smoothing. A window may
    // span up to kMaxMissing grid points without a row (lost rows: the window is
    // that much wider on both sides), else it is not used; the time base's grid says
    // where rows are missing. Rows repeating the previous IMU sample end it.
    std::vector<std::int64_t> g(m.size());
    const auto tb = time_base(log);  // as reference_motion() found it
    if (!tb) return std::unexpected(tb.error());
    for (std::size_t k = 0; k < m.size(); ++k) g[k] = tb->grid[m.row[k]];
    constexpr std::int64_t kMaxMissing = 2;
    unfiltered = raw;
    for (std::size_t s = 0; s < ns; ++s) {
      if (kernel[s].empty()) continue;
      const int half = static_cast<int>(kernel[s].size() / 2);
      std::vector<Eigen::Vector3d> f(m.size(), Eigen::Vector3d::Constant(nan));
      for (std::size_t k = 0; k < m.size(); ++k) {
        if (!raw[s][k].allFinite()) continue;
        if (k < static_cast<std::size_t>(half) || k + half >= m.size()) continue;
        if (g[k + half] - g[k - half] - 2 * half > kMaxMissing) {
          ++counts.filter_gaps;
          continue;
        }
        Eigen::Vector3d acc = Eigen::Vector3d::Zero();
        bool ok = true;
        for (int j = -half; j <= half && ok; ++j) {
          const Eigen::Vector3d& v = raw[s][k + j];
          ok = v.allFinite() && !repeated[k + j];
          acc += kernel[s][j + half] * v;
        }
        if (ok) f[k] = acc;
        else ++counts.filter_gaps;
      }
      raw[s] = std::move(f);
    }
  }

  counts.per_sensor.assign(ns, {});
  for (std::size_t s = 0; s < ns; ++s) {
    SensorTally& c = counts.per_sensor[s];
    for (std::size_t k = 0; k < m.size(); ++k) {
      if (!present[s][k]) continue;
      ++c.rows;
      if (repeated[k]) ++c.repeated;
      else if (clipped[s][k]) ++c.saturated;
      else if (!fresh[k]) ++c.settling;
      else if (m.t_s[k] < t_lo || m.t_s[k] > t_hi) ++c.ends;
      else if (!raw[s][k].allFinite()) ++c.filter;
    }
  }

  out.y.assign(ns, {});
  if (!unfiltered.empty()) out.y_raw.assign(ns, {});
  out.count.assign(ns, 0);
  for (auto& v : out.y) v.reserve(m.size());
  out.k.reserve(m.size());
  for (std::size_t k = 0; k < m.size(); ++k) {
    if (!fresh[k] || m.t_s[k] < t_lo || m.t_s[k] > t_hi) continue;
    bool any = false;
    for (std::size_t s = 0; s < ns; ++s) {
      out.y[s].push_back(raw[s][k]);
      any = any || raw[s][k].allFinite();
    }
    if (!any) {
      for (auto& v : out.y) v.pop_back();
      continue;
    }
    if (!unfiltered.empty())
      for (std::size_t s = 0; s < ns; ++s) out.y_raw[s].push_back(unfiltered[s][k]);
    out.k.push_back(static_cast<std::uint32_t>(k));
    for (std::size_t s = 0; s < ns; ++s)
      if (std::isfinite(out.y[s].back()[0])) ++out.count[s];
  }
  return out;
}

}  // namespace imucal::detail
