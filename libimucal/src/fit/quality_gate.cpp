#include <imucal/quality_gate.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace imucal {

std::string GateLimits::validate() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(residual_to_noise_max) || residual_to_noise_max < 1)
    return "residual_to_noise_max must be at least 1 (a white residual gives 1)";
  if (!positive(scale_stddev_ppm_max)) return "scale_stddev_ppm_max must be positive";
  if (!positive(misalignment_stddev_rad_max)) return "misalignment_stddev_rad_max must be positive";
  if (!positive(time_offset_stddev_s_max)) return "time_offset_stddev_s_max must be positive";
  if (min_samples < 10) return "min_samples must be at least 10";
  return {};
}

std::string GateVerdict::reasons() const {
  std::string out;
  for (const GateCheck& c : checks)
    if (!c.pass) out += fmt::format("{} {}: {}\n", c.sensor, c.what, c.reason);
  return out;
}

std::string GateVerdict::table() const {
  std::string out = fmt::format("{:<6} {:<20} {:>12} {:>12} {:<8} {}\n", "sensor", "check", "value", "limit", "unit",
                                "verdict");
  for (const GateCheck& c : checks)
    out += fmt::format("{:<6} {:<20} {:>12.4g} {:>12.4g} {:<8} {}\n", c.sensor, c.what, c.value, c.limit,
                       c.unit.empty() ? "-" : c.unit, c.pass ? "pass" : "FAIL");
  const auto failed = std::count_if(checks.begin(), checks.end(), [](const GateCheck& c) { return !c.pass; });
  out += pass ? fmt::format("quality gate: passed ({} checks)\n", checks.size())
              : fmt::format("quality gate: FAILED ({} of {} checks)\n", failed, checks.size());
  return out;
}

namespace {

struct AxisNoise {
  double rms = 0, noise = 0;  // residual RMS, noise figure σ_w
  std::size_t n = 0;
};

// The residual's RMS and its white-noise figure from differences at `lag` rows (past
// the sensor's own low-pass filter, short against the slow model errors): a pair
// whose rows are both finite contributes (r[k] − r[k−lag])² / 2.
AxisNoise axis_noise(const RunLog::Column& cal, const RunLog::Column& ref, std::size_t lag) {
  AxisNoise a;
  double ss = 0, dd = 0;
  std::size_t nd = 0;
  for (std::size_t k = 0; k < cal.size(); ++k) {
    const double r = cal[k] - ref[k];
    if (!std::isfinite(r)) continue;
    ss += r * r, ++a.n;
    if (k < lag) continue;
    const double r0 = cal[k - lag] - ref[k - lag];
    if (!std::isfinite(r0)) continue;
    dd += (r - r0) * (r - r0), ++nd;
  }
  a.rms = a.n ? std::sqrt(ss / static_cast<double>(a.n)) : 0.0;
  a.noise = nd ? std::sqrt(dd / (2.0 * static_cast<double>(nd))) : 0.0;
  return a;
}

// Rows per 10 ms (≥ 1): the lag of the noise figure.
std::size_t noise_lag(const RunLog& log) {
  const RunLog::Column* t = log.find("t");
  if (!t || t->size() < 3) return 1;
  std::vector<double> dt;
  for (std::size_t k = 1; k < t->size(); ++k)
    if (const double d = (*t)[k] - (*t)[k - 1]; std::isfinite(d) && d > 0) dt.push_back(d);
  if (dt.empty()) return 1;
  std::nth_element(dt.begin(), dt.begin() + static_cast<long>(dt.size() / 2), dt.end());
  return std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(0.01 / dt[dt.size() / 2])));
}

}  // namespace

Result<GateVerdict> quality_gate(const FitSummary& fit, const RunLog& held_out, const GateLimits& limits) {
  if (const std::string e = limits.validate(); !e.empty()) return fail(Errc::invalid_data, "quality gate: " + e);
  GateVerdict v;
  const auto add = [&](GateCheck c) { v.checks.push_back(std::move(c)); };
  add({"run", "converged", fit.usable() ? 1.0 : 0.0, 1.0, "", fit.usable(),
       fit.usable() ? "" : "the fit did not converge: " + fit.message});
  for (std::size_t L = 0; L < fit.time_offset_stddev_s.size(); ++L) {
    const double s = fit.time_offset_stddev_s[L];
    const bool ok = std::isfinite(s) && s <= limits.time_offset_stddev_s_max;
    add({"run", fit.time_offset_stddev_s.size() > 1 ? fmt::format("time offset {}", L + 1) : "time offset",
         s * 1e3, limits.time_offset_stddev_s_max * 1e3, "ms", ok,
         ok ? "" : fmt::format("time offset σ {:.3g} ms: the motion does not pin the IMU's clock", s * 1e3)});
  }
  const std::size_t lag = noise_lag(held_out);
  for (const auto& [name, s] : fit.sensors) {
    if (s.kind != SensorKind::gyro && s.kind != SensorKind::accel) continue;
    // Identifiability.
    const bool identified = s.unidentified.empty();
    std::string names;
    for (const auto& u : s.unidentified) names += (names.empty() ? "" : ", ") + u;
    add({name, "identified", static_cast<double>(s.unidentified.size()), 0.0, "", identified,
         identified ? "" : "not determined by the motion: " + names});
    // Parameter σ.
    for (int i = 0; i < 3; ++i) {
      const double sc = std::abs(s.physical.scale[i]);
      const double ppm = sc > 0 ? s.scale_stddev[i] / sc * 1e6 : std::numeric_limits<double>::infinity();
      const bool ok = std::isfinite(ppm) && ppm <= limits.scale_stddev_ppm_max;
      add({name, fmt::format("scale {} σ", "xyz"[i]), ppm, limits.scale_stddev_ppm_max, "ppm", ok,
           ok ? "" : fmt::format("scale {} σ {:.3g} ppm", "xyz"[i], ppm)});
    }
    const double mis = std::max(s.nonorthogonality_stddev_rad.maxCoeff(), s.mount_euler_stddev_rad.maxCoeff());
    const bool mis_ok = std::isfinite(mis) && mis <= limits.misalignment_stddev_rad_max;
    add({name, "misalignment σ", mis * 1e3, limits.misalignment_stddev_rad_max * 1e3, "mrad", mis_ok,
         mis_ok ? "" : fmt::format("misalignment σ {:.3g} mrad", mis * 1e3)});
    // Held-out residual against the noise figure.
    const std::string unit = s.kind == SensorKind::gyro ? "rad_s" : "m_s2";
    for (int i = 0; i < 3; ++i) {
      const std::string cal = fmt::format("{}_{}_{}", name, "xyz"[i], unit);
      const std::string ref = fmt::format("{}_ref_{}_{}", name, "xyz"[i], unit);
      const RunLog::Column* c = held_out.find(cal);
      const RunLog::Column* r = held_out.find(ref);
      if (!c || !r)
        return fail(Errc::invalid_data,
                    fmt::format("quality gate: the held-out data has no {} and {} columns (apply_calibration's)", cal,
                                ref));
      const AxisNoise a = axis_noise(*c, *r, lag);
      const double ratio = a.noise > 0 ? a.rms / a.noise : (a.rms > 0 ? std::numeric_limits<double>::infinity() : 1.0);
      const bool enough = a.n >= limits.min_samples;
      const bool ok = enough && ratio <= limits.residual_to_noise_max;
      const std::string u = s.kind == SensorKind::gyro ? "rad/s" : "m/s^2";
      add({name, fmt::format("residual {} / noise", "xyz"[i]), ratio, limits.residual_to_noise_max, "", ok,
           !enough ? fmt::format("only {} held-out samples (need {})", a.n, limits.min_samples)
           : ok    ? ""
                   : fmt::format("residual {:.3g} {} is {:.3g} × the axis's noise {:.3g} {}: a model error (a stuck "
                                 "or broken axis, a wrong encoder, a missing term)",
                                 a.rms, u, ratio, a.noise, u)});
    }
  }
  v.pass = std::all_of(v.checks.begin(), v.checks.end(), [](const GateCheck& c) { return c.pass; });
  return v;
}

}  // namespace imucal
