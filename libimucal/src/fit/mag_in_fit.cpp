// fit_calibration()'s magnetometer step (mag_in_fit.hpp).

#include "mag_in_fit.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <memory>

#include <imucal/mag_fit.hpp>

#include "reference_eval.hpp"
#include "samples.hpp"

namespace imucal::detail {

namespace {
constexpr const char* kMag = "comp";
}

bool wants_magnetometer(const RunLog& first, const FitOptions& o) {
  if (!o.fit_magnetometer) return false;
  if (o.sensors.empty()) return first.has_sensor(kMag);
  return std::find(o.sensors.begin(), o.sensors.end(), kMag) != o.sensors.end();
}

Result<void> fit_magnetometer_on_motion(std::span<const RunLog> logs, const Engine& engine, const FitOptions& o,
                                        FitResult& result) {
  FitSummary& sum = result.summary;
  const bool listed = !o.sensors.empty();
  // The matched filter is for gyros and accelerometers; comp is never filtered.
  const auto sel = selection_options(o, time_offset_edge_s(o), false);
  // One motion over every log: the magnetometer fit only sums over samples.
  Motion motion;
  std::vector<Eigen::Vector3d> raw;
  std::size_t saturated = 0, repeated = 0;
  for (std::size_t L = 0; L < logs.size(); ++L) {
    if (!logs[L].has_sensor(kMag)) {
      if (listed) return fail(Errc::invalid_data, fmt::format("log {}: the log has no sensor 'comp'", L + 1));
      sum.warnings.push_back(fmt::format("comp: log {} has no magnetometer columns; fitted without it", L + 1));
      continue;
    }
    SelectionCounts counts;
    auto s = select_samples(logs[L], {kMag}, o.reference, sel, counts);
    if (!s) return std::unexpected(s.error());
    saturated += counts.saturated;
    repeated += counts.repeated_rows;
    const Motion& m = engine.logs()[L].motion;
    const double tau = L < sum.time_offsets_s.size() ? sum.time_offsets_s[L] : o.time_offset_s;
    for (std::size_t j = 0; j < s->k.size(); ++j) {
      if (!std::isfinite(s->y[0][j][0])) continue;
      const std::size_t k = s->k[j];
      motion.t_s.push_back(m.t_s[k] + tau);
      motion.state.push_back(state_at(m, k, m.t_s[k] + tau).s);
      motion.row.push_back(m.row[k]);
      raw.push_back(s->y[0][j]);
    }
  }
  if (motion.size() == 0) {
    sum.warnings.push_back("comp: no usable magnetometer samples; not calibrated");
    return {};
  }
  MagFitOptions mo;
  mo.sensor = kMag;
  mo.field_uT = o.field_uT;
  mo.right_handed = o.mag_right_handed;
  mo.reference = o.reference;
  auto r = fit_magnetometer(motion, raw, mo);
  if (!r) {
    sum.warnings.push_back("comp: " + r.error().message + "; not calibrated");
    return {};
  }
  r->summary.saturated = saturated;
  r->summary.repeated = repeated;
  if (saturated > 0) r->summary.warnings.push_back(fmt::format("{} saturated magnetometer samples dropped", saturated));
  for (const auto& w : r->summary.warnings) sum.warnings.push_back("comp: " + w);
  if (!r->summary.usable()) {
    sum.warnings.push_back(fmt::format("comp: the magnetometer fit is not usable ({}); not calibrated",
                                       r->summary.message));
    return {};
  }
  SensorCalibration sc = r->calibration;
  sc.time_offset_s = sum.time_offsets_s.empty() ? o.time_offset_s : sum.time_offsets_s[0];
  result.calibration.sensors[kMag] = sc;
  sum.calibration.sensors[kMag] = sc;
  sum.magnetometer = std::make_shared<const MagFitSummary>(std::move(r->summary));
  return {};
}

}  // namespace imucal::detail
