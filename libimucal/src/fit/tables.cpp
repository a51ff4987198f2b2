#include <fmt/format.h>
#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>

namespace imucal {

std::string calibration_table(const Calibration& c) {
  std::string s = fmt::format("gravity {:.5f} m/s^2, base tilt x {:+.3f} mrad, y {:+.3f} mrad\n", c.gravity_m_s2,
                              c.base_tilt_rad[0] * 1e3, c.base_tilt_rad[1] * 1e3);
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

std::string truth_comparison_table(const Calibration& est, const Calibration& truth) {
  std::string s = fmt::format("errors against truth (base tilt: x {:+.3f} mrad, y {:+.3f} mrad)\n",
                              (est.base_tilt_rad[0] - truth.base_tilt_rad[0]) * 1e3,
                              (est.base_tilt_rad[1] - truth.base_tilt_rad[1]) * 1e3);
  s += fmt::format("{:<6} {:>16} {:>18} {:>14} {:<6} {:>16}\n", "sensor", "max|scale|[ppm]", "max|misalign|[mrad]",
                   "max|offset|", "unit", "max|lever|[mm]");
  for (const auto& [name, e] : est.sensors) {
    const auto it = truth.sensors.find(name);
    if (it == truth.sensors.end()) continue;
    const AffineError err = compare(e.map, it->second.map);
    std::string lever = "-";
    if (e.lever_arm_m && it->second.lever_arm_m)
      lever = fmt::format("{:.3f}", (*e.lever_arm_m - *it->second.lever_arm_m).cwiseAbs().maxCoeff() * 1e3);
    s += fmt::format("{:<6} {:>16.1f} {:>18.4f} {:>14.3e} {:<6} {:>16}\n", name, err.max_scale_ppm(),
                     err.max_misalign_rad() * 1e3, err.max_offset(), e.unit, lever);
  }
  return s;
}

}  // namespace imucal
