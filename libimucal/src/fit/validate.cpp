// validate_calibration() and apply_calibration(): the fit's reference, evaluated
// with a finished calibration.

#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include <imucal/encoder_lut.hpp>

#include <imucal/kinematics.hpp>
#include <imucal/sensors.hpp>
#include <imucal/validation.hpp>

#include <imucal/sensor_terms.hpp>

#include "reference_eval.hpp"
#include "samples.hpp"
#include "terms.hpp"

namespace imucal {

std::string ValidationOptions::validate() const {
  if (!(trim_start_s >= 0) || !(trim_end_s >= 0)) return "trim times must be >= 0";
  if (!(settle_s >= 0)) return "settle_s must be >= 0";
  for (const auto& s : sensors)
    if (!find_sensor(s)) return "unknown sensor '" + s + "'";
  return reference.validate();
}

namespace {

struct Chosen {
  std::string name;
  const SensorCalibration* cal;
  SensorTerms terms;
};

Result<std::vector<Chosen>> choose(const Calibration& c, const RunLog& log, const ValidationOptions& o) {
  std::vector<Chosen> out;
  if (o.sensors.empty()) {
    for (const auto& info : known_sensors()) {
      const auto it = c.sensors.find(std::string(info.name));
      if (it == c.sensors.end() || !log.has_sensor(info.name) || info.kind == SensorKind::mag) continue;
      out.push_back({it->first, &it->second, {}});
    }
    if (out.empty()) return fail(Errc::invalid_data, "the log has none of the calibration's gyroscopes or accelerometers");
  } else {
    for (const auto& n : o.sensors) {
      const auto it = c.sensors.find(n);
      if (it == c.sensors.end()) return fail(Errc::invalid_data, "the calibration has no sensor '" + n + "'");
      if (!log.has_sensor(n)) return fail(Errc::invalid_data, "the log has no sensor '" + n + "'");
      if (it->second.kind == SensorKind::mag)
        return fail(Errc::unsupported, "validation of the magnetometer needs the local field; not supported here");
      out.push_back({n, &it->second, {}});
    }
  }
  // The reference is in SI: a calibration mapping into other units would be compared
  // against the wrong numbers without a word.
  for (const auto& ch : out)
    if (ch.cal->unit != si_unit(ch.cal->kind))
      return fail(Errc::invalid_data, "sensors." + ch.name + ".unit: \"" + ch.cal->unit + "\" cannot be checked against "
                                          "the gimbal's reference, which is in " + std::string(si_unit(ch.cal->kind)) +
                                          " (matrix and offset must map raw counts to SI)");
  for (auto& s : out) {
    auto t = sensor_terms(*s.cal, "sensors." + s.name);
    if (!t) return std::unexpected(t.error());
    s.terms = std::move(*t);
  }
  return out;
}

// The reference at motion row k and, for a gyro with a g-sensitivity, G·f there.
Eigen::Vector3d reference_value(const detail::LogSamples& ls, std::size_t k, const Chosen& c,
                                const Eigen::Vector3d& up, const Eigen::Matrix<double, 3, 2>& upJ, double g,
                                Eigen::Vector3d* g_term = nullptr) {
  const SensorCalibration& s = *c.cal;
  const Motion& m = ls.motion;
  const detail::ShiftedState ss = detail::state_at(m, k, m.t_s[k] + s.time_offset_s);
  detail::ReferenceAt ref;
  const bool accel = s.kind == SensorKind::accel;
  const bool gsens = !accel && c.terms.g_sensitivity;
  detail::evaluate_reference(ss, up, upJ, g, accel || gsens, ref);
  if (!accel) {
    if (gsens && g_term)
      *g_term = *c.terms.g_sensitivity * (ref.K * c.terms.g_sensitivity_position_m + ref.g_up);
    return ref.omega;
  }
  const Eigen::Vector3d r = s.lever_arm_m.value_or(Eigen::Vector3d::Zero());
  Eigen::Vector3d f = ref.K * r + ref.g_up;
  if (c.terms.size_effect_m)
    for (int i = 1; i < 3; ++i) f[i] += ref.K.row(i).dot(c.terms.size_effect_m->row(i));
  return f;
}

// Per sensor the temperature at each motion row (empty without a temperature model),
// and warnings for samples outside the model's fitted range.
Result<std::vector<std::vector<double>>> temperatures(const RunLog& log, const detail::LogSamples& ls,
                                                     const std::vector<Chosen>& chosen,
                                                     std::vector<std::string>& warnings) {
  std::vector<std::vector<double>> out(chosen.size());
  for (std::size_t s = 0; s < chosen.size(); ++s) {
    const auto& tm = chosen[s].terms.temperature;
    if (!tm) continue;
    auto t = detail::smoothed_temperature(log, ls.motion, tm->column, tm->smoothing_s);
    if (!t) return fail(Errc::invalid_data, chosen[s].name + ": " + t.error().message);
    std::size_t outside = 0;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t j = 0; j < ls.k.size(); ++j) {
      const double v = (*t)[ls.k[j]];
      if (!std::isfinite(ls.y[s][j][0]) || !std::isfinite(v) || tm->in_range(v)) continue;
      ++outside;
      lo = std::min(lo, v), hi = std::max(hi, v);
    }
    if (outside)
      warnings.push_back(fmt::format(
          "{}: {} samples at {:.1f} to {:.1f} degC, outside the temperature model's fitted range {:.1f} to {:.1f} "
          "degC: the model is extrapolated there",
          chosen[s].name, outside, lo, hi, tm->min_c, tm->max_c));
    out[s] = std::move(*t);
  }
  return out;
}

// The calibrated value of sample j (motion row k) of sensor s.
Eigen::Vector3d calibrated(const Chosen& c, const Eigen::Vector3d& y, const std::vector<double>& temp_c,
                           std::size_t k) {
  if (c.terms.temperature && std::isfinite(temp_c[k])) return c.terms.temperature->at(c.cal->map, temp_c[k]).apply(y);
  return c.cal->map.apply(y);
}

// The fit's encoder self-calibration ("encoder_harmonics", calibration-json.md) as the
// lookup tables the reference applies: e(φ) = Σ_k cos_deg·cos kφ + sin_deg·sin kφ in
// the reading φ, on top of the table the options give for that axis. A harmonic series
// fitted on top of a table the options lack cannot be applied as fitted: an error.
Result<ValidationOptions> with_encoder_correction(const Calibration& c, const ValidationOptions& o,
                                                  std::vector<std::string>& warnings) {
  ValidationOptions out = o;
  const auto it = c.extra.find("encoder_harmonics");
  if (it == c.extra.end() || !o.use_encoder_correction) return out;
  using Json = nlohmann::json;
  Json j;
  try {
    j = Json::parse(it->second);
  } catch (const Json::exception&) {
    return fail(Errc::invalid_data, "encoder_harmonics: not valid JSON");
  }
  if (!j.is_object()) return fail(Errc::invalid_data, "encoder_harmonics: expected an object with keys x and/or y");
  for (const auto& [key, a] : j.items()) {
    const std::string where = "encoder_harmonics." + key;
    if (key != "x" && key != "y") {
      warnings.push_back(where + ": unknown encoder (expected x or y); ignored");
      continue;
    }
    const auto numbers = [&](const char* name) -> Result<std::vector<double>> {
      if (!a.is_object() || !a.contains(name) || !a[name].is_array())
        return fail(Errc::invalid_data, where + "." + name + ": expected an array of numbers");
      std::vector<double> v;
      for (const auto& x : a[name]) {
        if (!x.is_number() || !std::isfinite(x.get<double>()))
          return fail(Errc::invalid_data, where + "." + name + ": expected an array of numbers");
        v.push_back(x.get<double>());
      }
      return v;
    };
    auto orders = numbers("orders"), cs = numbers("cos_deg"), sn = numbers("sin_deg");
    if (!orders) return std::unexpected(orders.error());
    if (!cs) return std::unexpected(cs.error());
    if (!sn) return std::unexpected(sn.error());
    if (cs->size() != orders->size() || sn->size() != orders->size())
      return fail(Errc::invalid_data, where + ": orders, cos_deg and sin_deg must have the same length");
    for (double k : *orders)
      if (k < 1 || k > 1024 || k != std::floor(k))
        return fail(Errc::invalid_data, where + ".orders: expected integers from 1");
    const bool on_table = a.contains("includes_given_table") && a["includes_given_table"].is_boolean() &&
                          a["includes_given_table"].get<bool>();
    auto& lut = key == "x" ? out.reference.encoder_lut_x : out.reference.encoder_lut_y;
    if (on_table && !lut)
      return fail(Errc::invalid_data,
                  where + ": the harmonics were fitted on top of an encoder lookup table this run is not given; "
                          "give that table (imucal-fit validate/apply --encoder-lut-" + key +
                          "), or turn the encoder correction off (--no-encoder-correction)");
    if (!on_table && lut)
      warnings.push_back(where + ": the harmonics were fitted without a lookup table, and one is given for "
                                 "this run; both are applied");
    const int n = lut ? lut->counts_per_rev() : 4 * kEncoderCountsPerRev;
    std::vector<double> e(static_cast<std::size_t>(n));
    const double counts_per_deg = n / 360.0;
    for (int i = 0; i < n; ++i) {
      const double phi = 2 * kPi * i / n;
      double v = lut ? lut->correction_counts()[static_cast<std::size_t>(i)] : 0.0;
      for (std::size_t h = 0; h < orders->size(); ++h)
        v += counts_per_deg * ((*cs)[h] * std::cos((*orders)[h] * phi) + (*sn)[h] * std::sin((*orders)[h] * phi));
      e[static_cast<std::size_t>(i)] = v;
    }
    EncoderLutProvenance prov;
    prov.axis = key;
    prov.estimator = "calibration's encoder self-calibration";
    try {
      lut = std::make_shared<const EncoderLut>(std::move(e), std::move(prov));
    } catch (const std::invalid_argument&) {
      return fail(Errc::invalid_data, where + ": the correction is beyond an encoder table (|e| above 32767 "
                                              "counts, or not finite)");
    }
  }
  return out;
}

Result<detail::LogSamples> samples_for(const RunLog& log, const ValidationOptions& o,
                                       const std::vector<Chosen>& chosen) {
  std::vector<std::string> names;
  double edge = 0;
  for (const auto& s : chosen) names.push_back(s.name), edge = std::max(edge, std::abs(s.cal->time_offset_s));
  // Validation compares the unfiltered samples with the reference.
  const auto sel = detail::selection_options(o, edge, false);
  detail::SelectionCounts counts;
  return detail::select_samples(log, names, o.reference, sel, counts);
}

}  // namespace

Result<ValidationSummary> validate_calibration(const Calibration& c, const RunLog& log, const ValidationOptions& vo) {
  if (const auto err = vo.validate(); !err.empty()) return fail(Errc::invalid_data, err);
  ValidationSummary out;
  auto eo = with_encoder_correction(c, vo, out.warnings);
  if (!eo) return std::unexpected(eo.error());
  const ValidationOptions& o = *eo;
  auto chosen = choose(c, log, o);
  if (!chosen) return std::unexpected(chosen.error());
  auto ls = samples_for(log, o, *chosen);
  if (!ls) return std::unexpected(ls.error());
  const Eigen::Vector3d up = up_base<double>(c.base_tilt_rad);
  const Eigen::Matrix<double, 3, 2> upJ = detail::up_jacobian(c.base_tilt_rad);
  out.rows = log.rows();
  auto temps = temperatures(log, *ls, *chosen, out.warnings);
  if (!temps) return std::unexpected(temps.error());
  if (o.log)
    for (const auto& w : out.warnings) o.log(w);
  for (std::size_t s = 0; s < chosen->size(); ++s) {
    const Chosen& ch = (*chosen)[s];
    const SensorCalibration& cal = *ch.cal;
    SensorErrors e;
    e.kind = cal.kind;
    e.unit = cal.unit;
    for (std::size_t j = 0; j < ls->k.size(); ++j) {
      const Eigen::Vector3d& y = ls->y[s][j];
      if (!std::isfinite(y[0])) continue;
      Eigen::Vector3d gf = Eigen::Vector3d::Zero();
      const Eigen::Vector3d r = reference_value(*ls, ls->k[j], ch, up, upJ, c.gravity_m_s2, &gf);
      const Eigen::Vector3d d = calibrated(ch, y, (*temps)[s], ls->k[j]) + gf - r;
      e.errors.mean_abs += d.cwiseAbs();
      e.errors.rms += d.cwiseAbs2();
      ++e.samples;
    }
    if (e.samples) {
      e.errors.mean_abs /= static_cast<double>(e.samples);
      e.errors.rms = (e.errors.rms / static_cast<double>(e.samples)).cwiseSqrt();
    }
    out.sensors[(*chosen)[s].name] = e;
  }
  return out;
}

std::string ValidationSummary::table() const {
  std::string s = fmt::format("{:<6} {:<4} {:>13} {:>13} {:<6} {:>8}\n", "sensor", "axis", "mean_abs", "rms", "unit",
                              "samples");
  static constexpr char kAxis[] = {'x', 'y', 'z'};
  for (const auto& [name, e] : sensors)
    for (int i = 0; i < 3; ++i)
      s += fmt::format("{:<6} {:<4} {:>13.5e} {:>13.5e} {:<6} {:>8}\n", i == 0 ? name : "", kAxis[i],
                       e.errors.mean_abs[i], e.errors.rms[i], e.unit, e.samples);
  return s;
}

Result<RunLog> apply_calibration(const Calibration& c, const RunLog& log, const ValidationOptions& vo) {
  if (const auto err = vo.validate(); !err.empty()) return fail(Errc::invalid_data, err);
  std::vector<std::string> warnings;
  auto eo = with_encoder_correction(c, vo, warnings);
  if (!eo) return std::unexpected(eo.error());
  const ValidationOptions& o = *eo;
  auto chosen = choose(c, log, o);
  if (!chosen) return std::unexpected(chosen.error());
  auto ls = samples_for(log, o, *chosen);
  if (!ls) return std::unexpected(ls.error());
  const Motion& m = ls->motion;
  const std::size_t n = m.size();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  RunLog out;
  out.metadata = log.metadata;
  out.set_meta("calibration",
               "applied by imucal; calibrated = matrix*raw + offset in frame S, SI units (at the sample's temperature "
               "with a temperature model; gyro g-sensitivity with the reference specific force)");
  RunLog::Column t(n), ax(n), ay(n);
  for (std::size_t k = 0; k < n; ++k) {
    t[k] = m.t_s[k];
    ax[k] = log.at("x_angle_meas")[m.row[k]];
    ay[k] = log.at("y_angle_meas")[m.row[k]];
  }
  out.set("t", std::move(t));
  out.set("x_angle_meas", std::move(ax));
  out.set("y_angle_meas", std::move(ay));
  const Eigen::Vector3d up = up_base<double>(c.base_tilt_rad);
  const Eigen::Matrix<double, 3, 2> upJ = detail::up_jacobian(c.base_tilt_rad);
  auto temps = temperatures(log, *ls, *chosen, warnings);
  if (!temps) return std::unexpected(temps.error());
  if (o.log)
    for (const auto& w : warnings) o.log(w);
  static constexpr char kAxis[] = {'x', 'y', 'z'};
  for (std::size_t s = 0; s < chosen->size(); ++s) {
    const Chosen& ch = (*chosen)[s];
    const std::string& name = ch.name;
    const SensorCalibration* cal = ch.cal;
    const std::string unit = cal->kind == SensorKind::gyro ? "rad_s" : "m_s2";
    std::vector<RunLog::Column> value(3, RunLog::Column(n, nan)), ref(3, RunLog::Column(n, nan));
    std::vector<Eigen::Vector3d> gf(ch.terms.g_sensitivity ? n : 0, Eigen::Vector3d::Zero());
    for (std::size_t k = 0; k < n; ++k) {
      const Eigen::Vector3d r = reference_value(*ls, k, ch, up, upJ, c.gravity_m_s2, gf.empty() ? nullptr : &gf[k]);
      for (int i = 0; i < 3; ++i) ref[i][k] = r[i];
    }
    for (std::size_t j = 0; j < ls->k.size(); ++j) {
      const Eigen::Vector3d& y = ls->y[s][j];
      if (!std::isfinite(y[0])) continue;
      Eigen::Vector3d v = calibrated(ch, y, (*temps)[s], ls->k[j]);
      if (!gf.empty()) v += gf[ls->k[j]];
      for (int i = 0; i < 3; ++i) value[i][ls->k[j]] = v[i];
    }
    for (int i = 0; i < 3; ++i) {
      out.set(fmt::format("{}_{}_{}", name, kAxis[i], unit), std::move(value[i]));
      out.set(fmt::format("{}_ref_{}_{}", name, kAxis[i], unit), std::move(ref[i]));
    }
  }
  return out;
}

}  // namespace imucal
