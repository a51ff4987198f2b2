#include "samples.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

#include <imucal/differentiator.hpp>

namespace imucal::detail {

std::pair<double, double> raw_limits(SensorKind kind) {
  if (kind == SensorKind::mag) return {-2048.0, 2047.0};  // HMC5883L 12-bit
  return {-32768.0, 32767.0};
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
  for (std::size_t k = 0; k < m.size(); ++k) {
    const std::size_t r = m.row[k];
    for (std::size_t s = 0; s < ns; ++s) {
      Eigen::Vector3d y((*cols[3 * s])[r], (*cols[3 * s + 1])[r], (*cols[3 * s + 2])[r]);
      if (!y.allFinite()) {
        y.setConstant(nan);
      } else if (o.exclude_saturated &&
                 ((y.array() <= limits[s].first).any() || (y.array() >= limits[s].second).any())) {
        if (fresh[k] && m.t_s[k] >= t_lo && m.t_s[k] <= t_hi) ++counts.saturated;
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
    const double dt = ek.dt_s;
    out.accel_kernel = ek.accel;
    for (std::size_t s = 0; s < ns; ++s) {
      const SensorKind kind = find_sensor(sensors[s])->kind;
      if (kind == SensorKind::accel) kernel[s] = ek.accel;
      else if (kind == SensorKind::gyro && reference.rate_source == RateSource::encoder) kernel[s] = ek.rate;
    }
    // A window is usable when its rows sit on the uniform grid (5 % of a step).
    const auto on_grid = [&](std::size_t k, int half) {
      if (k < static_cast<std::size_t>(half) || k + half >= m.size()) return false;
      for (int j = -half; j <= half; ++j)
        if (std::abs(m.t_s[k + j] - m.t_s[k] - j * dt) > 0.05 * dt) return false;
      return true;
    };
    unfiltered = raw;
    for (std::size_t s = 0; s < ns; ++s) {
      if (kernel[s].empty()) continue;
      const int half = static_cast<int>(kernel[s].size() / 2);
      std::vector<Eigen::Vector3d> f(m.size(), Eigen::Vector3d::Constant(nan));
      for (std::size_t k = 0; k < m.size(); ++k) {
        if (!raw[s][k].allFinite() || !on_grid(k, half)) continue;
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
