#include <algorithm>
#include <fmt/format.h>
#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>

#include "terms.hpp"

namespace imucal {

std::string calibration_table(const Calibration& c) {
  std::string s = fmt::format("angles in deg; gravity {:.5f} m/s^2, base tilt x {:+.4f} deg, y {:+.4f} deg\n",
                              c.gravity_m_s2, c.base_tilt_rad[0] * kRadToDeg, c.base_tilt_rad[1] * kRadToDeg);
  s += fmt::format("{:<6} {:<4} {:>13} {:>17} {:>13} {:>13} {:>14} {:<6}\n", "sensor", "axis", "position[mm]",
                   "orientation[deg]", "offset", "scale[/count]", "mean_abs_err", "unit");
  static constexpr char kAxis[] = {'x', 'y', 'z'};
  for (const auto& [name, sc] : c.sensors) {
    const AffineDecomposition d = decompose(sc.map.M);
    for (int i = 0; i < 3; ++i) {
      const std::string pos = sc.lever_arm_m ? fmt::format("{:+.2f}", (*sc.lever_arm_m)[i] * 1e3) : "-";
      s += fmt::format("{:<6} {:<4} {:>13} {:>+17.4f} {:>+13.4e} {:>13.5e} {:>14.4e} {:<6}\n", i == 0 ? name : "",
                       kAxis[i], pos, d.mount_euler_xyz_rad[i] * kRadToDeg, sc.map.b[i], d.scale[i],
                       sc.residual.mean_abs[i], sc.unit);
    }
  }
  return s;
}

std::string fit_table(const FitSummary& sum) {
  const Calibration& c = sum.calibration;
  std::string s =
      fmt::format("angles in deg; gravity {:.5f} m/s^2, base tilt x {:+.4f}±{:.4f} deg, y {:+.4f}±{:.4f} deg\n",
                  c.gravity_m_s2, c.base_tilt_rad[0] * kRadToDeg, sum.base_tilt_stddev_rad[0] * kRadToDeg,
                  c.base_tilt_rad[1] * kRadToDeg, sum.base_tilt_stddev_rad[1] * kRadToDeg);
  for (std::size_t i = 0; i < sum.time_offsets_s.size(); ++i)
    s += fmt::format("time offset (log {}) {:+.3f}±{:.3f} ms\n", i + 1, sum.time_offsets_s[i] * 1e3,
                     i < sum.time_offset_stddev_s.size() ? sum.time_offset_stddev_s[i] * 1e3 : 0.0);
  s += fmt::format("{:<6} {:<6} {:<4} {:>12} {:>9} {:>9} {:>8} {:>9} {:>8} {:>12} {:>9} {:<6} {:>8} {:>6} {:>11}\n",
                   "sensor", "model", "axis", "scale[/cnt]", "±[ppm]", "nonort[deg]", "±", "mount[deg]", "±", "offset", "±",
                   "unit", "lever[mm]", "±", "mean_abs");
  static constexpr char kAx[] = {'x', 'y', 'z'};
  static constexpr const char* kPair[] = {"xy", "xz", "yz"};
  for (const auto& [name, sc] : c.sensors) {
    const auto it = sum.sensors.find(name);
    if (it == sum.sensors.end()) continue;
    const SensorReport& r = it->second;
    const auto unid = [&](const std::string& p) {
      return std::find(r.unidentified.begin(), r.unidentified.end(), p) != r.unidentified.end();
    };
    for (int i = 0; i < 3; ++i) {
      const bool bad_scale = unid(fmt::format("scale_{}", kAx[i])) || unid("scale_offset_combination");
      const bool bad_offset = unid(fmt::format("offset_{}", kAx[i])) || unid("scale_offset_combination");
      const bool bad_angle = unid("misalignment");
      const std::string scale =
          bad_scale ? "unidentified" : fmt::format("{:.5e}", r.physical.scale[i]);
      const std::string scale_sd =
          bad_scale ? "-" : fmt::format("{:.0f}", r.scale_stddev[i] / r.physical.scale[i] * 1e6);
      const std::string offset = bad_offset ? "unidentified" : fmt::format("{:+.4e}", sc.map.b[i]);
      const std::string offset_sd = bad_offset ? "-" : fmt::format("{:.1e}", r.offset_stddev[i]);
      std::string lever = "-", lever_sd = "-";
      if (sc.lever_arm_m) {
        const bool bad = unid(fmt::format("lever_arm_{}", kAx[i]));
        lever = bad ? "unident." : fmt::format("{:+.2f}", (*sc.lever_arm_m)[i] * 1e3);
        if (r.lever_arm_stddev_m && !bad) lever_sd = fmt::format("{:.2f}", (*r.lever_arm_stddev_m)[i] * 1e3);
      }
      const auto angle = [&](double v) { return bad_angle ? std::string("?") : fmt::format("{:+.4f}", v * kRadToDeg); };
      const auto angle_sd = [&](double v) { return bad_angle ? std::string("-") : fmt::format("{:.4f}", v * kRadToDeg); };
      s += fmt::format("{:<6} {:<6} {:<4} {:>12} {:>9} {:>9} {:>8} {:>9} {:>8} {:>12} {:>9} {:<6} {:>8} {:>6} {:>11.4e}\n",
                       i == 0 ? name : "", i == 0 ? sc.model : "", fmt::format("{}{}", kAx[i], i == 0 ? "" : ""),
                       scale, scale_sd, fmt::format("{}:{}", kPair[i], angle(r.physical.nonorthogonality_rad[i])),
                       angle_sd(r.nonorthogonality_stddev_rad[i]), angle(r.physical.mount_euler_xyz_rad[i]),
                       angle_sd(r.mount_euler_stddev_rad[i]), offset, offset_sd, sc.unit, lever, lever_sd,
                       sc.residual.mean_abs[i]);
    }
  }
  if (!sum.encoder_choice.empty()) s += sum.encoder_choice + "\n";
  if (!sum.encoder.empty()) s += "encoder harmonics (error of the reading, e = reading - true):\n" + encoder_harmonics_table(sum);
  return s + detail::terms_table(sum);
}

std::string model_comparison_table(const FitSummary& sum) {
  std::string s = fmt::format("{:<6} {:<7} {:>6} {:>14} {:>12} {:>12} {:>12} {:>16} {}\n", "sensor", "model", "params",
                              "cost[unit^2]", "rms_x", "rms_y", "rms_z", "BIC", "");
  for (const auto& m : sum.comparison)
    s += fmt::format("{:<6} {:<7} {:>6} {:>14.6e} {:>12.4e} {:>12.4e} {:>12.4e} {:>16.1f} {}\n", m.sensor,
                     to_string(m.model), m.parameters, m.cost, m.rms[0], m.rms[1], m.rms[2], m.bic,
                     m.chosen ? "<- chosen" : "");
  return s;
}

std::string truth_comparison_table(const Calibration& est, const Calibration& truth) {
  // One angle unit, mrad: the errors are small. The fitted tilt is a result, not an error.
  std::string s = "errors against truth (angles in mrad)\n";
  s += fmt::format(
      "base tilt [mrad]: fitted x {:+.3f}, y {:+.3f}; truth x {:+.3f}, y {:+.3f}; error x {:+.3f}, y {:+.3f}\n",
      est.base_tilt_rad[0] * 1e3, est.base_tilt_rad[1] * 1e3, truth.base_tilt_rad[0] * 1e3,
      truth.base_tilt_rad[1] * 1e3, (est.base_tilt_rad[0] - truth.base_tilt_rad[0]) * 1e3,
      (est.base_tilt_rad[1] - truth.base_tilt_rad[1]) * 1e3);
  s += fmt::format("{:<6} {:>16} {:>18} {:>14} {:<6} {:>16}\n", "sensor", "max|scale|[ppm]", "max|misalign|[mrad]",
                   "max|offset|", "unit", "max|lever|[mm]");
  std::string skipped;
  for (const auto& [name, e] : est.sensors) {
    const auto it = truth.sensors.find(name);
    if (it == truth.sensors.end()) continue;
    // A magnetometer fitted without the field strength is in units of |m_W| = 1: every
    // scale would differ by the field itself (~1e6 ppm), which says nothing of the fit.
    if (e.unit != it->second.unit) {
      skipped += fmt::format("{}: not compared: the estimate is in {}, the truth in {}{}\n", name, e.unit,
                             it->second.unit,
                             e.unit == "normalised" ? " (fit with --field-ut, the truth's field strength)" : "");
      continue;
    }
    const AffineError err = compare(e.map, it->second.map);
    std::string lever = "-";
    if (e.lever_arm_m && it->second.lever_arm_m)
      lever = fmt::format("{:.3f}", (*e.lever_arm_m - *it->second.lever_arm_m).cwiseAbs().maxCoeff() * 1e3);
    s += fmt::format("{:<6} {:>16.1f} {:>18.4f} {:>14.3e} {:<6} {:>16}\n", name, err.max_scale_ppm(),
                     err.max_misalign_rad() * 1e3, err.max_offset(), e.unit, lever);
  }
  return s + skipped;
}

}  // namespace imucal
