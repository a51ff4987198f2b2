// `--report DIR` of fit and validate: the run's calibrated signals, then write_report().

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/mag_fit.hpp>
#include <imucal/validation.hpp>
#include <limits>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "report.hpp"

namespace imucal_fit {

namespace {

int finish(const imucal::Result<ReportSummary>& r, bool quiet) {
  if (!r) {
    fmt::print(stderr, "imucal-fit: report: {}\n", r.error().what());
    return cli::kRuntimeFailure;
  }
  if (!quiet)
    fmt::print(stderr, "imucal-fit: report {} ({} figures, index.html {:.0f} kB, folder {:.0f} kB, gnuplot {:.1f} s)\n",
               r->index.string(), r->figures, r->html_bytes / 1e3, r->folder_bytes / 1e3, r->render_s);
  return cli::kOk;
}

// The sensor's white noise per sample: the calibration's `noise` block (imucal-fit noise)
// when it has one in the sensor's unit, else the datasheet figure of sensor-defaults.md.
std::pair<double, std::string> noise_figure(const imucal::Calibration& c, const std::string& name) {
  const auto found = c.sensors.find(name);
  if (found == c.sensors.end()) return {0, "unknown"};
  const auto& sc = found->second;
  const std::string& unit = sc.unit;
  if (const auto it = c.extra.find("noise"); it != c.extra.end()) {
    try {
      const auto block = nlohmann::json::parse(it->second);
      if (block.contains(name) && block.at(name).value("unit", std::string()) == unit) {
        const auto& n = block.at(name);
        const auto& d = n.at("noise_density").at("value");
        const double rate = n.value("rate_hz", 0.0);
        double density = 0;
        for (const auto& v : d) density = std::max(density, v.get<double>());
        if (rate > 0 && density > 0)
          return {density * std::sqrt(rate / 2), fmt::format("noise block ({:.0f} Hz)", rate)};
      }
    } catch (const nlohmann::json::exception&) {
    }
  }
  using imucal::kDegToRad, imucal::kStandardGravity;
  if (unit == "rad/s" && name == "gyr1") return {0.34 * kDegToRad, "datasheet (L3G4200D, 250 Hz)"};
  if (unit == "rad/s" && name == "gyr2") return {0.056 * kDegToRad, "datasheet (MPU-6050, 250 Hz)"};
  if (unit == "m/s^2" && name == "acc1") return {4.5e-3 * kStandardGravity, "datasheet (MPU-6050, 250 Hz)"};
  if (unit == "m/s^2" && name == "acc2") return {2.4e-3 * kStandardGravity, "datasheet (LIS331DLH, 250 Hz)"};
  // HMC5883L: ≈ 2 mG = 0.2 µT = 2.18 counts at 10.9 counts/µT; through the map when normalised.
  if (unit == "uT" && name == "comp") return {0.2, "datasheet (HMC5883L)"};
  if (unit == "normalised" && name == "comp")
    return {0.2 * 10.9 * sc.map.M.rowwise().norm().maxCoeff(), "datasheet (HMC5883L, 2.18 counts)"};
  return {0, "unknown"};
}

// Verdicts of a fit: residual RMS, noise figure, the largest 1σ per parameter group, and
// the warnings that name the sensor ("acc1: …") or its unidentified parameters.
void fit_verdicts(const imucal::FitResult& result, ReportInput& in) {
  const auto& sum = result.summary;
  std::vector<bool> used(sum.warnings.size(), false);
  for (const auto& [name, s] : result.calibration.sensors) {
    SensorVerdict v;
    v.sensor = name;
    v.unit = s.unit;
    v.rms = s.residual.rms;
    std::tie(v.noise_sigma, v.noise_source) = noise_figure(result.calibration, name);
    if (const auto it = sum.sensors.find(name); it != sum.sensors.end()) {
      const auto& r = it->second;
      v.scale_ppm = v.angle_deg = v.offset = 0;
      for (int i = 0; i < 3; ++i) {
        if (r.physical.scale[i] != 0)
          v.scale_ppm = std::max(v.scale_ppm, r.scale_stddev[i] / r.physical.scale[i] * 1e6);
        v.angle_deg = std::max({v.angle_deg, r.nonorthogonality_stddev_rad[i] * imucal::kRadToDeg,
                                r.mount_euler_stddev_rad[i] * imucal::kRadToDeg});
        v.offset = std::max(v.offset, r.offset_stddev[i]);
      }
      if (r.lever_arm_stddev_m) v.lever_mm = r.lever_arm_stddev_m->maxCoeff() * 1e3;
      if (!r.unidentified.empty()) {
        std::string u;
        for (const auto& p : r.unidentified) u += (u.empty() ? "" : ", ") + p;
        v.warnings.push_back("unidentified: " + u);
      }
    } else if (name == "comp" && sum.magnetometer) {
      for (const auto& w : sum.magnetometer->warnings) v.warnings.push_back(w);
    }
    for (std::size_t i = 0; i < sum.warnings.size(); ++i)
      if (sum.warnings[i].starts_with(name + ":") || sum.warnings[i].starts_with(name + " ")) {
        v.warnings.push_back(sum.warnings[i]);
        used[i] = true;
      }
    in.verdicts.push_back(std::move(v));
  }
  for (std::size_t i = 0; i < sum.warnings.size(); ++i)
    if (!used[i]) in.general_warnings.push_back(sum.warnings[i]);
}

// Verdicts of a validation: the 1σ, unidentified parameters and warnings the fit stored in
// the calibration file ("stddev", "unidentified", "warnings"), when it has them.
void stored_fit_quality(const imucal::SensorCalibration& s, SensorVerdict& v) {
  const auto json = [&](const char* key) -> nlohmann::json {
    const auto it = s.extra.find(key);
    if (it == s.extra.end()) return nullptr;
    return nlohmann::json::parse(it->second, nullptr, false);
  };
  const auto max_of = [](const nlohmann::json& a, double k) {
    double m = std::numeric_limits<double>::quiet_NaN();
    if (a.is_array())
      for (const auto& x : a)
        if (x.is_number()) m = std::isnan(m) ? x.get<double>() * k : std::max(m, x.get<double>() * k);
    return m;
  };
  const auto sd = json("stddev");
  const auto scale = json("scale");
  if (sd.is_object()) {
    if (sd.contains("scale") && scale.is_array() && scale.size() == 3 && sd["scale"].is_array() &&
        sd["scale"].size() == 3) {
      v.scale_ppm = 0;
      for (int i = 0; i < 3; ++i)
        if (scale[i].is_number() && sd["scale"][i].is_number() && scale[i].get<double>() != 0)
          v.scale_ppm = std::max(v.scale_ppm, sd["scale"][i].get<double>() / scale[i].get<double>() * 1e6);
    }
    const double a = std::max(max_of(sd.value("nonorthogonality_rad", nlohmann::json()), imucal::kRadToDeg),
                              max_of(sd.value("orientation_euler_rad", nlohmann::json()), imucal::kRadToDeg));
    if (!std::isnan(a)) v.angle_deg = a;
    v.offset = max_of(sd.value("offset", nlohmann::json()), 1.0);
    v.lever_mm = max_of(sd.value("lever_arm_m", nlohmann::json()), 1e3);
  }
  if (const auto u = json("unidentified"); u.is_array() && !u.empty()) {
    std::string t;
    for (const auto& p : u)
      if (p.is_string()) t += (t.empty() ? "" : ", ") + p.get<std::string>();
    v.warnings.push_back("unidentified (fit): " + t);
  }
  if (const auto w = json("warnings"); w.is_array())
    for (const auto& x : w)
      if (x.is_string()) v.warnings.push_back("fit: " + x.get<std::string>());
}

std::optional<MagFigureInput> mag_figure(const imucal::Calibration& c) {
  const auto it = c.sensors.find("comp");
  if (it == c.sensors.end()) return std::nullopt;
  const auto f = it->second.extra.find("field_base");
  if (f == it->second.extra.end()) return std::nullopt;
  try {
    const auto j = nlohmann::json::parse(f->second);
    MagFigureInput m;
    m.field_base = Eigen::Vector3d(j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>());
    return m;
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;
  }
}

}  // namespace

int report_for_fit(const std::string& dir, const std::vector<std::string>& log_paths,
                   const std::vector<imucal::RunLog>& logs, const imucal::FitResult& result,
                   const imucal::FitOptions& options, const std::vector<std::string>& other_inputs, bool quiet,
                   const imucal::Calibration* truth, const std::string& truth_path) {
  imucal::ValidationOptions v;
  v.reference = options.reference;
  v.trim_start_s = options.trim_start_s;
  v.trim_end_s = options.trim_end_s;
  v.settle_s = options.settle_s;
  auto applied = imucal::apply_calibration(result.calibration, logs.front(), v);
  if (!applied) {
    fmt::print(stderr, "imucal-fit: report: {}\n", applied.error().what());
    return cli::kRuntimeFailure;
  }
  ReportInput in;
  in.title = "Calibration fit";
  in.input_files = log_paths;
  in.input_files.insert(in.input_files.end(), other_inputs.begin(), other_inputs.end());
  in.calibration = &result.calibration;
  in.parameter_text = result.summary.full();
  in.warnings = result.summary.warnings;
  in.signals_label = fmt::format("{}", log_paths.front());
  in.log = &logs.front();
  in.applied = &*applied;
  RunErrors fit_errors{"fit residual", {}};
  for (const auto& [name, s] : result.calibration.sensors)
    fit_errors.sensors[name] = {s.unit, s.residual.mean_abs};
  in.errors.push_back(std::move(fit_errors));
  if (options.reference.encoder_lut_x) in.luts["x"] = options.reference.encoder_lut_x;
  if (options.reference.encoder_lut_y) in.luts["y"] = options.reference.encoder_lut_y;
  fit_verdicts(result, in);
  if (truth) {
    in.truth_label = truth_path;
    in.truth_text = imucal::truth_comparison_table(result.calibration, *truth);
    if (std::find(in.input_files.begin(), in.input_files.end(), truth_path) == in.input_files.end())
      in.input_files.push_back(truth_path);
  }
  for (const auto& e : result.summary.encoder) {
    EncoderCurve c;
    c.axis = e.axis;
    for (std::size_t k = 0; k < e.harmonics.size(); ++k) {
      c.order.push_back(e.harmonics[k].order);
      c.cos_deg.push_back(e.harmonics[k].cos_deg);
      c.sin_deg.push_back(e.harmonics[k].sin_deg);
      c.cos_sd_deg.push_back(k < e.cos_stddev_deg.size() ? e.cos_stddev_deg[k] : 0.0);
      c.sin_sd_deg.push_back(k < e.sin_stddev_deg.size() ? e.sin_stddev_deg[k] : 0.0);
    }
    if (!c.order.empty()) in.encoder_curves.push_back(std::move(c));
  }
  in.magnetometer = mag_figure(result.calibration);
  return finish(write_report(dir, in), quiet);
}

int report_for_validate(const std::string& dir, const std::string& calibration_path, const imucal::Calibration& cal,
                        const std::vector<ValidatedRun>& runs, double trim_start_s, double trim_end_s, bool quiet) {
  imucal::ValidationOptions v;
  v.trim_start_s = trim_start_s;
  v.trim_end_s = trim_end_s;
  auto applied = imucal::apply_calibration(cal, runs.front().log, v);
  if (!applied) {
    fmt::print(stderr, "imucal-fit: report: {}\n", applied.error().what());
    return cli::kRuntimeFailure;
  }
  ReportInput in;
  in.title = "Calibration validation";
  in.input_files.push_back(calibration_path);
  for (const auto& r : runs) in.input_files.push_back(r.path);
  in.calibration = &cal;
  std::string text;
  for (const auto& r : runs) text += r.label + ": calibrated minus reference\n" + r.summary->table() + "\n";
  in.parameter_text = imucal::calibration_table(cal) + "\n" + text;
  in.signals_label = runs.front().path;
  in.log = &runs.front().log;
  in.applied = &*applied;
  for (const auto& r : runs) {
    RunErrors e{r.label, {}};
    for (const auto& [name, s] : r.summary->sensors) e.sensors[name] = {s.unit, s.errors.mean_abs};
    in.errors.push_back(std::move(e));
  }
  // Verdicts on the first validation run: its error RMS against the noise figure.
  in.verdict_basis = "error RMS on " + runs.front().label;
  for (const auto& [name, s] : runs.front().summary->sensors) {
    SensorVerdict sv;
    sv.sensor = name;
    sv.unit = s.unit;
    sv.rms = s.errors.rms;
    std::tie(sv.noise_sigma, sv.noise_source) = noise_figure(cal, name);
    if (const auto c = cal.sensors.find(name); c != cal.sensors.end()) stored_fit_quality(c->second, sv);
    for (const auto& w : runs.front().summary->warnings)
      if (w.starts_with(name + ":") || w.starts_with(name + " ")) sv.warnings.push_back(w);
    in.verdicts.push_back(std::move(sv));
  }
  in.magnetometer = mag_figure(cal);
  return finish(write_report(dir, in), quiet);
}

}  // namespace imucal_fit
