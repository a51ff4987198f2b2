#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>

#include "normal_equations.hpp"

namespace imucal {

std::string_view to_string(Termination t) noexcept {
  switch (t) {
    case Termination::converged: return "converged";
    case Termination::max_iterations: return "max_iterations";
    case Termination::numerical_failure: return "numerical_failure";
    case Termination::invalid_input: return "invalid_input";
  }
  return "?";
}

std::string FitOptions::validate() const {
  if (!(gravity_m_s2 > 0) || !std::isfinite(gravity_m_s2)) return "gravity must be a positive number (m/s^2)";
  if (!(trim_start_s >= 0) || !(trim_end_s >= 0)) return "trim times must be >= 0";
  for (const auto& s : sensors)
    if (!find_sensor(s)) return "unknown sensor '" + s + "' (expected acc1, acc2, gyr1, gyr2 or comp)";
  return reference.validate();
}

namespace {

// Smallest rcond we still call well-conditioned; below it a parameter is not excited.
constexpr double kMinRcond = 1e-10;

struct SensorSamples {
  std::string name;
  SensorKind kind;
  std::vector<std::size_t> k;      // index into Motion
  std::vector<Eigen::Vector3d> y;  // raw counts
  std::size_t saturated = 0;
};

// The raw value range a sensor's integers can take, for saturation checks.
std::pair<double, double> raw_limits(SensorKind kind) {
  if (kind == SensorKind::mag) return {-2048.0, 2047.0};  // HMC5883L 12-bit
  return {-32768.0, 32767.0};
}

Residual residual_stats(const std::vector<Eigen::Vector3d>& e) {
  Residual r;
  if (e.empty()) return r;
  for (const auto& v : e) {
    r.mean_abs += v.cwiseAbs();
    r.rms += v.cwiseAbs2();
  }
  r.mean_abs /= static_cast<double>(e.size());
  r.rms = (r.rms / static_cast<double>(e.size())).cwiseSqrt();
  return r;
}

// Gyro: three independent rows share the regressor [y, 1].
std::optional<SensorCalibration> fit_gyro(const SensorSamples& s, const Motion& m, FitSummary& summary) {
  detail::NormalEquations ne(12);
  int idx[4];
  double v[4];
  for (std::size_t j = 0; j < s.k.size(); ++j) {
    const Eigen::Vector3d w = omega_inner(m.state[s.k[j]]);
    v[0] = s.y[j].x(), v[1] = s.y[j].y(), v[2] = s.y[j].z(), v[3] = 1.0;
    for (int i = 0; i < 3; ++i) {
      idx[0] = 3 * i, idx[1] = 3 * i + 1, idx[2] = 3 * i + 2, idx[3] = 9 + i;
      ne.add_row(idx, v, 4, w[i]);
    }
  }
  const auto sol = ne.solve();
  if (!sol.ok || sol.rcond < kMinRcond) {
    summary.warnings.push_back(fmt::format(
        "{}: the motion does not determine all 12 gyro parameters (rcond {:.1e}); "
        "use a profile whose rates reverse and change level on both axes",
        s.name, sol.rcond));
    if (!sol.ok) return std::nullopt;
  }
  SensorCalibration c;
  c.kind = SensorKind::gyro;
  c.unit = "rad/s";
  c.model = "affine";
  for (int i = 0; i < 3; ++i) {
    c.map.M.row(i) = sol.x.segment<3>(3 * i).transpose();
    c.map.b[i] = sol.x[9 + i];
  }
  std::vector<Eigen::Vector3d> e(s.k.size());
  for (std::size_t j = 0; j < s.k.size(); ++j) e[j] = c.map.apply(s.y[j]) - omega_inner(m.state[s.k[j]]);
  c.residual = residual_stats(e);
  c.samples = s.k.size();
  return c;
}

// Derivative of up_base with respect to the two tilt angles (3×2).
Eigen::Matrix<double, 3, 2> up_jacobian(const Eigen::Vector2d& tilt) {
  const double tx = tilt[0], ty = tilt[1];
  Eigen::Matrix<double, 3, 2> J;
  J << std::sin(ty) * std::sin(tx), -std::cos(ty) * std::cos(tx),  //
      std::cos(tx), 0.0,                                           //
      -std::cos(ty) * std::sin(tx), -std::sin(ty) * std::cos(tx);
  return J;
}

// Accelerometers jointly: per sensor M (9), b (3), r (3); shared tilt (2).
bool fit_accels(const std::vector<const SensorSamples*>& accels, const Motion& m, const FitOptions& o,
                Calibration& out, FitSummary& summary) {
  const int na = static_cast<int>(accels.size());
  const int n_tilt = o.fit_base_tilt ? 2 : 0;
  const int P = 15 * na + n_tilt;
  const double g = o.gravity_m_s2;
  Eigen::Vector2d tilt = Eigen::Vector2d::Zero();
  Eigen::VectorXd x;
  constexpr int kMaxIterations = 10;
  bool converged = false;
  int it = 0;
  for (; it < kMaxIterations && !converged; ++it) {
    const Eigen::Vector3d up0 = up_base<double>(tilt);
    const Eigen::Matrix<double, 3, 2> J = up_jacobian(tilt);
    detail::NormalEquations ne(P);
    int idx[9];
    double v[9];
    for (int a = 0; a < na; ++a) {
      const SensorSamples& s = *accels[a];
      for (std::size_t j = 0; j < s.k.size(); ++j) {
        const auto& st = m.state[s.k[j]];
        const Eigen::Matrix3d C = C_inner_base(st.outer_rad, st.inner_rad);
        const Eigen::Matrix3d K = lever_arm_matrix(st);
        const Eigen::Vector3d gravity = g * (C * up0);
        const Eigen::Matrix<double, 3, 2> CJ = g * (C * J);
        for (int i = 0; i < 3; ++i) {
          int n = 0;
          for (int c = 0; c < 3; ++c) idx[n] = 15 * a + 3 * i + c, v[n++] = s.y[j][c];
          idx[n] = 15 * a + 9 + i, v[n++] = 1.0;
          for (int c = 0; c < 3; ++c) idx[n] = 15 * a + 12 + c, v[n++] = -K(i, c);
          for (int c = 0; c < n_tilt; ++c) idx[n] = 15 * na + c, v[n++] = -CJ(i, c);
          ne.add_row(idx, v, n, gravity[i]);
        }
      }
    }
    const auto sol = ne.solve();
    if (!sol.ok) {
      summary.warnings.push_back("accelerometers: the normal equations are singular; the motion does not excite "
                                 "every accelerometer parameter");
      return false;
    }
    if (sol.rcond < kMinRcond)
      summary.warnings.push_back(
          fmt::format("accelerometers: poorly conditioned (rcond {:.1e}); some parameters are barely excited",
                      sol.rcond));
    x = sol.x;
    if (n_tilt) {
      const Eigen::Vector2d step = x.tail<2>();
      tilt += step;
      converged = step.norm() < 1e-10;
    } else {
      converged = true;
    }
  }
  summary.tilt_iterations = it;
  if (!converged) summary.warnings.push_back("base tilt did not converge in 10 iterations");
  out.base_tilt_rad = tilt;
  const Eigen::Vector3d up = up_base<double>(tilt);
  for (int a = 0; a < na; ++a) {
    const SensorSamples& s = *accels[a];
    SensorCalibration c;
    c.kind = SensorKind::accel;
    c.unit = "m/s^2";
    c.model = "affine";
    for (int i = 0; i < 3; ++i) {
      c.map.M.row(i) = x.segment<3>(15 * a + 3 * i).transpose();
      c.map.b[i] = x[15 * a + 9 + i];
    }
    const Eigen::Vector3d r = x.segment<3>(15 * a + 12);
    c.lever_arm_m = r;
    std::vector<Eigen::Vector3d> e(s.k.size());
    for (std::size_t j = 0; j < s.k.size(); ++j)
      e[j] = c.map.apply(s.y[j]) - specific_force_inner<double>(m.state[s.k[j]], r, up, g);
    c.residual = residual_stats(e);
    c.samples = s.k.size();
    out.sensors[s.name] = c;
  }
  return converged;
}

}  // namespace

Result<FitResult> fit_calibration(const RunLog& log, const FitOptions& o) {
  if (const auto err = o.validate(); !err.empty()) return fail(Errc::invalid_data, err);
  auto motion = reference_motion(log, o.reference);
  if (!motion) return std::unexpected(motion.error());
  const Motion& m = *motion;

  FitResult result;
  FitSummary& summary = result.summary;
  summary.rows = log.rows();
  result.calibration.gravity_m_s2 = o.gravity_m_s2;

  std::vector<std::string> names = o.sensors.empty() ? log.sensors() : o.sensors;
  for (const auto& n : names)
    if (!log.has_sensor(n)) return fail(Errc::invalid_data, "the log has no sensor '" + n + "' (columns " + n + "_x/_y/_z)");
  if (o.sensors.empty()) {
    const auto mag = std::find(names.begin(), names.end(), "comp");
    if (mag != names.end()) {
      summary.warnings.push_back("comp: magnetometer calibration is not part of this fit yet; skipped");
      names.erase(mag);
    }
  } else if (std::find(names.begin(), names.end(), "comp") != names.end()) {
    return fail(Errc::unsupported, "magnetometer (comp) calibration is not implemented yet");
  }
  if (names.empty()) return fail(Errc::invalid_data, "the log has no gyroscope or accelerometer columns to fit");

  // Which motion entries carry a new IMU sample.
  std::vector<bool> fresh(m.size(), true);
  if (const auto* index = log.find("imu_data_index"); index && o.drop_repeated_imu_samples) {
    double prev = std::numeric_limits<double>::quiet_NaN();
    for (std::size_t k = 0; k < m.size(); ++k) {
      const double v = (*index)[m.row[k]];
      if (std::isfinite(v) && std::isfinite(prev)) {
        if (v == prev) fresh[k] = false, ++summary.repeated_rows;
        else if (v > prev + 1.5) ++summary.index_jumps;
      }
      if (std::isfinite(v)) prev = v;
    }
  }
  const double t_lo = m.t_s.front() + o.trim_start_s, t_hi = m.t_s.back() - o.trim_end_s;

  std::vector<SensorSamples> samples;
  for (const auto& name : names) {
    const SensorInfo* info = find_sensor(name);
    SensorSamples s{name, info->kind, {}, {}, 0};
    const auto& cx = log.at(info->columns[0]);
    const auto& cy = log.at(info->columns[1]);
    const auto& cz = log.at(info->columns[2]);
    const auto [lo, hi] = raw_limits(info->kind);
    s.k.reserve(m.size());
    s.y.reserve(m.size());
    for (std::size_t k = 0; k < m.size(); ++k) {
      if (!fresh[k] || m.t_s[k] < t_lo || m.t_s[k] > t_hi) continue;
      const std::size_t r = m.row[k];
      const Eigen::Vector3d y(cx[r], cy[r], cz[r]);
      if (!y.allFinite()) continue;
      if (o.exclude_saturated && ((y.array() <= lo).any() || (y.array() >= hi).any())) {
        ++s.saturated;
        continue;
      }
      s.k.push_back(k);
      s.y.push_back(y);
    }
    summary.saturated += s.saturated;
    if (s.k.size() < 100)
      return fail(Errc::invalid_data, fmt::format("{}: only {} usable samples (need at least 100)", name, s.k.size()));
    samples.push_back(std::move(s));
  }

  bool ok = true;
  std::vector<const SensorSamples*> accels;
  for (const auto& s : samples) {
    if (s.kind == SensorKind::gyro) {
      auto c = fit_gyro(s, m, summary);
      if (c) result.calibration.sensors[s.name] = *c;
      else ok = false;
    } else if (s.kind == SensorKind::accel) {
      accels.push_back(&s);
    }
  }
  if (!accels.empty()) {
    Calibration acc;
    const bool acc_ok = fit_accels(accels, m, o, acc, summary);
    for (auto& [n, c] : acc.sensors) result.calibration.sensors[n] = c;
    result.calibration.base_tilt_rad = acc.base_tilt_rad;
    ok = ok && acc_ok && !acc.sensors.empty();
  }
  if (summary.index_jumps)
    summary.warnings.push_back(fmt::format("imu_data_index jumped {} times: IMU samples were lost", summary.index_jumps));
  summary.termination = ok ? Termination::converged : Termination::numerical_failure;
  summary.message = ok ? "closed-form least squares solved" : "a linear system was singular";
  summary.calibration = result.calibration;
  if (o.log)
    for (const auto& w : summary.warnings) o.log(w);
  return result;
}

std::string FitSummary::brief() const {
  std::string s = fmt::format("fit {}: {} rows, {} sensors", to_string(termination), rows, calibration.sensors.size());
  if (repeated_rows) s += fmt::format(", {} repeated IMU rows dropped", repeated_rows);
  if (saturated) s += fmt::format(", {} saturated samples dropped", saturated);
  if (!message.empty()) s += " (" + message + ")";
  return s;
}

std::string FitSummary::full() const {
  std::string s = brief() + "\n";
  for (const auto& w : warnings) s += "warning: " + w + "\n";
  return s + calibration_table(calibration);
}

}  // namespace imucal
