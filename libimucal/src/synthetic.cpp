#include <algorithm>
#include <cmath>
#include <imucal/kinematics.hpp>
#include <imucal/synthetic.hpp>
#include <limits>
#include <stdexcept>

namespace imucal {

Eigen::Vector3d simulate_raw(const SensorTruth& s, const Eigen::Vector3d& true_value, std::mt19937_64& rng) {
  return simulate_raw(s, true_value, rng, s.temperature.reference_c);
}

Eigen::Vector3d simulate_raw(const SensorTruth& s, const Eigen::Vector3d& true_value, std::mt19937_64& rng,
                             double temperature_c) {
  Eigen::Vector3d noisy = true_value;
  if (s.noise_sigma > 0) {
    std::normal_distribution<double> n(0.0, s.noise_sigma);
    for (int i = 0; i < 3; ++i) noisy[i] += n(rng);
  }
  const AffineModel map = s.temperature.offset.empty() ? s.map : s.temperature.at(s.map, temperature_c);
  Eigen::Vector3d raw = map.invert(noisy);
  for (int i = 0; i < 3; ++i)
    raw[i] = std::clamp(std::nearbyint(raw[i]), static_cast<double>(s.raw_min), static_cast<double>(s.raw_max));
  return raw;
}

Eigen::Vector3d sensed_value(const SensorTruth& s, const GimbalState<double>& st, const Eigen::Vector3d& up_W,
                             double g, const Eigen::Vector3d& field_W) {
  switch (s.kind) {
    case SensorKind::gyro: {
      Eigen::Vector3d w = omega_inner(st);
      if (!s.g_sensitivity.isZero()) w -= s.g_sensitivity * specific_force_inner<double>(st, s.lever_arm_m, up_W, g);
      return w;
    }
    case SensorKind::accel: {
      Eigen::Vector3d f = specific_force_inner<double>(st, s.lever_arm_m, up_W, g);
      if (!s.size_effect_m.isZero())
        for (int i = 1; i < 3; ++i)
          f[i] = specific_force_inner<double>(st, s.lever_arm_m + s.size_effect_m.row(i).transpose(), up_W, g)[i];
      return f;
    }
    case SensorKind::mag: return C_inner_base(st.outer_rad, st.inner_rad) * field_W;
  }
  return Eigen::Vector3d::Zero();
}

SensorCalibration truth_calibration(const SensorTruth& s, std::string_view sensor) {
  SensorCalibration c;
  c.kind = s.kind;
  c.unit = std::string(si_unit(s.kind));
  c.model = "truth";
  c.map = s.map;
  if (s.kind == SensorKind::accel) c.lever_arm_m = s.lever_arm_m;
  c.time_offset_s = s.time_offset_s;
  SensorTerms t;
  if (s.kind == SensorKind::gyro && !s.g_sensitivity.isZero()) {
    t.g_sensitivity = s.g_sensitivity;
    t.g_sensitivity_position_m = s.lever_arm_m;
  }
  if (s.kind == SensorKind::accel && !s.size_effect_m.isZero()) t.size_effect_m = s.size_effect_m;
  if (!s.temperature.offset.empty()) {
    t.temperature = s.temperature;
    if (t.temperature->column.empty()) t.temperature->column = std::string(default_temperature_column(sensor));
  }
  if (!t.empty()) set_sensor_terms(c, t);
  return c;
}

std::map<std::string, SensorTruth> default_imu_truth(std::uint64_t seed) {
  std::mt19937_64 rng(seed * 7919 + 17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  constexpr double kMount = 2.0 * kDegToRad;  // how square the board is bolted on
  constexpr double kCross = 0.02;             // ±2 % cross-axis sensitivity
  std::map<std::string, SensorTruth> s;
  const auto gyro = [&](double scale, double offset, double sigma) {
    SensorTruth t;
    t.kind = SensorKind::gyro;
    t.map = AffineModel::random(rng, scale, 0.03, kCross, kMount, offset);
    t.noise_sigma = sigma;
    return t;
  };
  const auto accel = [&](double scale, double offset, double sigma, Eigen::Vector3d arm) {
    SensorTruth t;
    t.kind = SensorKind::accel;
    t.map = AffineModel::random(rng, scale, 0.03, kCross, kMount, offset);
    t.noise_sigma = sigma;
    t.lever_arm_m = arm + 0.005 * Eigen::Vector3d(u(rng), u(rng), u(rng));
    return t;
  };
  // sensor-defaults.md: L3G4200D 8.75 mdps/LSB, ±10 dps bias, σ 0.34 dps;
  // MPU-6050 gyro 131 LSB/(°/s), ±20 dps, σ 0.056 dps.
  s["gyr1"] = gyro(8.75e-3 * kDegToRad, 10.0 * kDegToRad, 0.34 * kDegToRad);
  s["gyr2"] = gyro(kDegToRad / 131.0, 20.0 * kDegToRad, 0.056 * kDegToRad);
  // MPU-6050 accel at ±4 g (8192 LSB/g), ±50 mg, σ 4.5 mg; LIS331DLH at ±4 g
  // (1.95 mg/digit, 12 bits left-justified in 16), ±20 mg, σ 2.4 mg. Positions from the seed's Table 4.1.
  s["acc1"] = accel(kStandardGravity / 8192.0, 0.050 * kStandardGravity, 4.5e-3 * kStandardGravity,
                    Eigen::Vector3d(0.043, 0.035, -0.027));
  s["acc2"] = accel(1.95e-3 * kStandardGravity / 16.0, 0.020 * kStandardGravity, 2.4e-3 * kStandardGravity,
                    Eigen::Vector3d(0.052, 0.046, -0.027));
  // HMC5883L at ±1.3 Ga: 1090 LSB/Ga = 10.9 LSB/µT, 12-bit range, σ ≈ 2 mG; hard iron ±20 µT.
  SensorTruth comp;
  comp.kind = SensorKind::mag;
  comp.map = AffineModel::random(rng, 1.0 / 10.9, 0.05, kCross, kMount, 20.0);
  comp.noise_sigma = 0.2;
  comp.raw_min = -2048;
  comp.raw_max = 2047;
  s["comp"] = comp;
  return s;
}

void add_example_terms(std::map<std::string, SensorTruth>& sensors, const ExampleTerms& terms, std::uint64_t seed) {
  std::mt19937_64 rng(seed * 104729 + 3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto sign = [&] { return u(rng) < 0 ? -1.0 : 1.0; };
  for (auto& [name, s] : sensors) {
    if (s.kind == SensorKind::gyro && terms.gsens_deg_s_g > 0)
      for (int i = 0; i < 9; ++i)
        s.g_sensitivity(i / 3, i % 3) = terms.gsens_deg_s_g * kDegToRad / kStandardGravity * u(rng);
    if (s.kind == SensorKind::accel && terms.size_effect_m > 0) {
      s.size_effect_m.setZero();
      for (int i = 1; i < 3; ++i)
        for (int j = 0; j < 3; ++j) s.size_effect_m(i, j) = terms.size_effect_m * u(rng);
    }
    if (terms.temperature && s.kind != SensorKind::mag) {
      const bool gyro = s.kind == SensorKind::gyro;
      const double off = gyro ? 0.03 * kDegToRad : 0.5e-3 * kStandardGravity;  // per °C
      const double scale = gyro ? 200e-6 : 150e-6;                               // per °C
      TemperatureModel t;
      t.reference_c = terms.reference_c;
      Eigen::Vector3d o, k;
      for (int i = 0; i < 3; ++i) o[i] = off * sign(), k[i] = scale * sign();
      t.offset.push_back(o);
      t.matrix.push_back(Eigen::Matrix3d(k.cwiseProduct(s.map.M.diagonal()).asDiagonal()));
      s.temperature = t;
    }
  }
}

std::vector<RateSegment> multi_rate_schedule(double duration_s) {
  // Levels around the seed's 80/100 °/s, with its 40/60 and 120/140 tests; each
  // axis reverses and changes level, and each also holds still while the other
  // turns, so scale, offset, misalignment, lever arm and tilt all separate.
  static constexpr double kPattern[][2] = {
      {100, 80}, {-100, -80}, {60, -40},  {-140, 120}, {40, -140}, {0, 60},
      {-60, 0},  {120, -100}, {-40, 40},  {140, 140},  {0, -120}, {-120, 0},
  };
  constexpr int kN = sizeof(kPattern) / sizeof(kPattern[0]);
  std::vector<RateSegment> out;
  const double seg = duration_s / kN;
  for (const auto& p : kPattern) out.push_back({seg, p[0], p[1]});
  return out;
}

EncoderModel realistic_encoder(double peak_deg, double phase_rad) {
  EncoderModel e;
  if (peak_deg > 0) e.harmonics.push_back({1, peak_deg * kDegToRad, phase_rad});
  e.noise_rms_rad = 0.06 * kDegToRad;
  return e;
}

std::string SyntheticOptions::validate() const {
  if (!(rate_hz > 0 && rate_hz <= 10000)) return "rate_hz must be in (0, 10000]";
  if (schedule.empty()) return "the rate schedule is empty";
  for (const auto& s : schedule)
    if (!(s.duration_s > 0) || !std::isfinite(s.outer_rate_deg_s) || !std::isfinite(s.inner_rate_deg_s))
      return "every schedule segment needs duration_s > 0 and finite rates";
  if (!(max_accel_deg_s2 > 0)) return "max_accel_deg_s2 must be > 0";
  // Beyond 1 rad the shaft would turn backwards in every revolution (dθ/dθs = 1 + A·cos < 0).
  if (!(std::abs(speed_ripple_deg) < 45.0)) return "speed_ripple_deg must be within ±45";
  if (!(gravity_m_s2 > 0)) return "gravity_m_s2 must be > 0";
  if (!(imu_repeat_prob >= 0 && imu_repeat_prob < 1)) return "imu_repeat_prob must be in [0, 1)";
  if (!(glitch_prob >= 0 && glitch_prob < 1)) return "glitch_prob must be in [0, 1)";
  if (!(glitch_counts >= 0) || !std::isfinite(glitch_counts)) return "glitch_counts must be >= 0";
  if (!std::isfinite(temperature_c) || !std::isfinite(temperature_rise_c) || !(temperature_time_constant_s > 0))
    return "temperature_c and temperature_rise_c must be finite, temperature_time_constant_s > 0";
  for (const auto& [name, s] : sensors) {
    const SensorInfo* info = find_sensor(name);
    if (!info) return "unknown sensor '" + name + "'";
    if (info->kind != s.kind) return "sensor '" + name + "' has the wrong kind";
    if (std::abs(s.map.M.determinant()) < 1e-300) return "sensor '" + name + "' has a singular matrix";
    if (s.temperature.matrix.size() != s.temperature.offset.size())
      return "sensor '" + name + "': temperature matrix and offset need one coefficient each per degree";
    if (!s.size_effect_m.row(0).isZero()) return "sensor '" + name + "': size_effect_m row x must be zero";
  }
  return {};
}

namespace {

// One servo axis under rate control: the rate follows the commanded schedule
// with an acceleration limit, times (1 + ripple·sin 2πft). Integrated in small
// steps that land exactly on every queried time.
class AxisTruth {
 public:
  AxisTruth(std::vector<double> seg_end_s, std::vector<double> cmd_rad_s, double accel_rad_s2, double start_rad,
            double ripple_rel, double ripple_hz)
      : seg_end_(std::move(seg_end_s)),
        cmd_(std::move(cmd_rad_s)),
        a_max_(accel_rad_s2),
        angle_(start_rad),
        ripple_(ripple_rel),
        w_ripple_(2.0 * kPi * ripple_hz) {}

  double command(double t) const {
    auto it = std::upper_bound(seg_end_.begin(), seg_end_.end(), t);
    if (it == seg_end_.end()) return 0.0;
    return cmd_[static_cast<std::size_t>(it - seg_end_.begin())];
  }

  // Advances to time t (≥ current) and returns angle, rate, accel at t.
  void advance(double t, double& angle, double& rate, double& accel) {
    constexpr double kStep = 2.5e-4;
    while (t_ < t) {
      // Steps end on every query time, segment boundary and ramp end, so the truth
      // does not depend on the query grid (an IMU sampled at t + τ sees the same motion).
      double t_next = std::min(t_ + kStep, t);
      const auto next = std::upper_bound(seg_end_.begin(), seg_end_.end(), t_);
      if (next != seg_end_.end() && *next < t_next && *next - t_ > 1e-12) t_next = *next;
      const double c = command(0.5 * (t_ + t_next));  // the step's command, robust to rounding at a boundary
      const double gap = std::abs(c - base_);
      if (gap > 1e-15 && gap < a_max_ * (t_next - t_) && gap / a_max_ > 1e-12) t_next = t_ + gap / a_max_;
      const double h = t_next - t_;
      const double dr = std::clamp(c - base_, -a_max_ * h, a_max_ * h);
      ramp_ = dr / h;
      const double r0 = rate_at(t_, base_);
      base_ += dr;
      t_ = t_next;
      angle_ += 0.5 * h * (r0 + rate_at(t_, base_));
    }
    angle = angle_;
    rate = rate_at(t_, base_);
    const double settled = std::abs(command(t_) - base_) < 1e-12 ? 0.0 : ramp_;
    accel = settled * (1.0 + ripple_ * std::sin(w_ripple_ * t_)) +
            base_ * ripple_ * w_ripple_ * std::cos(w_ripple_ * t_);
  }

 private:
  double rate_at(double t, double base) const { return base * (1.0 + ripple_ * std::sin(w_ripple_ * t)); }

  std::vector<double> seg_end_, cmd_;
  double a_max_, angle_, ripple_, w_ripple_;
  double t_ = 0, base_ = 0, ramp_ = 0;
};

struct TrueMotion {
  std::vector<GimbalState<double>> state;
};

TrueMotion integrate(const SyntheticOptions& o, const std::vector<double>& times) {
  std::vector<double> ends, cx, cy;
  double acc = 0;
  for (const auto& s : o.schedule) {
    acc += s.duration_s;
    ends.push_back(acc);
    cx.push_back(s.outer_rate_deg_s * kDegToRad);
    cy.push_back(s.inner_rate_deg_s * kDegToRad);
  }
  // Distinct ripple phase per axis so the two ripples do not coincide.
  AxisTruth x(ends, cx, o.max_accel_deg_s2 * kDegToRad, o.start_outer_deg * kDegToRad, o.ripple_rel, o.ripple_hz);
  AxisTruth y(ends, cy, o.max_accel_deg_s2 * kDegToRad, o.start_inner_deg * kDegToRad, o.ripple_rel,
              o.ripple_hz * 1.37);
  // The shaft-fixed ripple θ = θs + A·sin(θs + φ), its rate and acceleration by the chain rule.
  const double a = o.speed_ripple_deg * kDegToRad;
  const auto shaft_ripple = [a](double phase, double& angle, double& rate, double& accel) {
    if (a == 0) return;
    const double s = std::sin(angle + phase), c = std::cos(angle + phase);
    accel = accel * (1.0 + a * c) - rate * rate * a * s;
    rate *= 1.0 + a * c;
    angle += a * s;
  };
  TrueMotion m;
  m.state.resize(times.size());
  for (std::size_t i = 0; i < times.size(); ++i) {
    const double t = std::max(times[i], 0.0);
    auto& s = m.state[i];
    x.advance(t, s.outer_rad, s.outer_rate_rad_s, s.outer_accel_rad_s2);
    y.advance(t, s.inner_rad, s.inner_rate_rad_s, s.inner_accel_rad_s2);
    shaft_ripple(0.9, s.outer_rad, s.outer_rate_rad_s, s.outer_accel_rad_s2);
    shaft_ripple(2.3, s.inner_rad, s.inner_rate_rad_s, s.inner_accel_rad_s2);
  }
  return m;
}

}  // namespace

SyntheticRun generate_synthetic_run(const SyntheticOptions& o) {
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("synthetic run: " + err);
  double duration = 0;
  for (const auto& s : o.schedule) duration += s.duration_s;
  const auto n = static_cast<std::size_t>(std::floor(duration * o.rate_hz));
  std::vector<double> t(n);
  for (std::size_t k = 0; k < n; ++k) t[k] = static_cast<double>(k) / o.rate_hz;

  std::mt19937_64 rng(o.seed);
  const TrueMotion enc = integrate(o, t);
  // The IMU's sensors sample the motion at t + τ; integrate once per distinct τ.
  std::map<double, TrueMotion> at_tau;
  for (const auto& [name, s] : o.sensors) {
    if (at_tau.count(s.time_offset_s)) continue;
    if (s.time_offset_s == 0.0) {
      at_tau.emplace(0.0, enc);
      continue;
    }
    std::vector<double> ts(t);
    for (auto& v : ts) v += s.time_offset_s;
    at_tau.emplace(s.time_offset_s, integrate(o, ts));
  }

  RunLog log;
  log.set_meta("format", "gimbal-log/1");
  log.set_meta("rate_hz", std::to_string(static_cast<int>(o.rate_hz)));
  log.set_meta("device", "synthetic");
  log.set_meta("profile", "multi-rate schedule, " + std::to_string(o.schedule.size()) + " segments");
  log.set_meta("note", "synthetic run, seed " + std::to_string(o.seed));

  const auto nan = std::numeric_limits<double>::quiet_NaN();
  std::normal_distribution<double> servo_noise(0.0, o.servo_rate_noise_deg_s);
  RunLog::Column col_t(t), xm(n, 2.0), ym(n, 2.0), xwr(n), ywr(n), xar(n, nan), yar(n, nan), xwm(n), ywm(n),
      xam(n), yam(n);
  std::vector<double> ends;
  {
    double acc = 0;
    for (const auto& s : o.schedule) ends.push_back(acc += s.duration_s);
  }
  for (std::size_t k = 0; k < n; ++k) {
    const auto& s = enc.state[k];
    const auto seg = static_cast<std::size_t>(std::upper_bound(ends.begin(), ends.end(), t[k]) - ends.begin());
    const RateSegment& cmd = o.schedule[std::min(seg, o.schedule.size() - 1)];
    xwr[k] = cmd.outer_rate_deg_s;
    ywr[k] = cmd.inner_rate_deg_s;
    xwm[k] = s.outer_rate_rad_s * kRadToDeg + servo_noise(rng);
    ywm[k] = s.inner_rate_rad_s * kRadToDeg + servo_noise(rng);
    xam[k] = o.encoder_x.read_counts(s.outer_rad, &rng) * (360.0 / o.encoder_x.counts_per_rev);
    yam[k] = o.encoder_y.read_counts(s.inner_rad, &rng) * (360.0 / o.encoder_y.counts_per_rev);
  }
  log.set("t", std::move(col_t));
  log.set("x_control_mode", std::move(xm));
  log.set("x_w_ref", std::move(xwr));
  log.set("x_angle_ref", std::move(xar));
  log.set("x_w_meas", std::move(xwm));
  log.set("x_angle_meas", std::move(xam));
  log.set("y_control_mode", std::move(ym));
  log.set("y_w_ref", std::move(ywr));
  log.set("y_angle_ref", std::move(yar));
  log.set("y_w_meas", std::move(ywm));
  log.set("y_angle_meas", std::move(yam));

  // IMU sample index: a repeated row carries the previous sample again.
  std::vector<bool> repeat(n, false);
  std::bernoulli_distribution rep(o.imu_repeat_prob);
  RunLog::Column index(n);
  double idx = 0;
  for (std::size_t k = 0; k < n; ++k) {
    repeat[k] = k > 0 && o.imu_repeat_prob > 0 && rep(rng);
    if (!repeat[k]) idx += 1;
    index[k] = idx;
  }

  const Vec3<double> up = up_base<double>(o.base_tilt_rad);
  // Die temperatures without the column's noise: the L3G4200D reads 1.5 °C above the MPU-6050.
  const auto board_c = [&](double ts) {
    return o.temperature_c + o.temperature_rise_c * (1.0 - std::exp(-std::max(ts, 0.0) / o.temperature_time_constant_s));
  };
  const auto die_c = [&](std::string_view column, double ts) {
    return board_c(ts) + (column == "temp_l3g4200d" ? 1.5 : 0.0);
  };
  Calibration truth;
  truth.gravity_m_s2 = o.gravity_m_s2;
  truth.base_tilt_rad = o.base_tilt_rad;
  for (const auto& info : known_sensors()) {
    const auto it = o.sensors.find(std::string(info.name));
    if (it == o.sensors.end()) continue;
    const SensorTruth& s = it->second;
    const TrueMotion& motion = at_tau.at(s.time_offset_s);
    const std::string temp_column = s.temperature.column.empty() ? std::string(default_temperature_column(info.name))
                                                                 : s.temperature.column;
    RunLog::Column cx(n), cy(n), cz(n);
    Eigen::Vector3d raw = Eigen::Vector3d::Zero();
    // Own stream so that glitches do not change the noise of a run without them.
    std::mt19937_64 glitch_rng(o.seed * 104729 + info.name.size() * 131 + static_cast<std::uint64_t>(info.name.back()));
    std::bernoulli_distribution glitch(o.glitch_prob);
    std::uniform_real_distribution<double> glitch_value(-o.glitch_counts, o.glitch_counts);
    for (std::size_t k = 0; k < n; ++k) {
      if (!repeat[k]) {
        const auto& st = motion.state[k];
        const Eigen::Vector3d value = sensed_value(s, st, up, o.gravity_m_s2, o.field_base_uT);
        raw = s.temperature.offset.empty()
                  ? simulate_raw(s, value, rng)
                  : simulate_raw(s, value, rng, die_c(temp_column, t[k] + s.time_offset_s));
        if (o.glitch_prob > 0 && glitch(glitch_rng))
          for (int i = 0; i < 3; ++i)
            raw[i] = std::clamp(std::nearbyint(raw[i] + glitch_value(glitch_rng)), static_cast<double>(s.raw_min),
                                static_cast<double>(s.raw_max));
      }
      cx[k] = raw.x();
      cy[k] = raw.y();
      cz[k] = raw.z();
    }
    log.set(info.columns[0], std::move(cx));
    log.set(info.columns[1], std::move(cy));
    log.set(info.columns[2], std::move(cz));

    SensorCalibration c = truth_calibration(s, info.name);
    c.samples = n;
    truth.sensors[std::string(info.name)] = c;
  }
  log.set("imu_data_index", std::move(index));
  std::normal_distribution<double> tn(0.0, 0.05);
  RunLog::Column t1(n), t2(n), abs_p(n), diff_p(n), sent(n);
  for (std::size_t k = 0; k < n; ++k) {
    t1[k] = std::round((die_c("temp_l3g4200d", t[k]) + tn(rng)) * 100) / 100;
    t2[k] = std::round((die_c("temp_mpu6050", t[k]) + tn(rng)) * 100) / 100;
    abs_p[k] = std::round(101325.0 + 3.0 * tn(rng) * 20);
    diff_p[k] = std::round(40.0 * tn(rng)) / 10;
    sent[k] = log.at("imu_data_index")[k];
  }
  log.set("temp_l3g4200d", std::move(t1));
  log.set("temp_mpu6050", std::move(t2));
  log.set("imu_sent_data_set_num", std::move(sent));
  log.set("abs_p", std::move(abs_p));
  log.set("diff_p", std::move(diff_p));
  return {std::move(log), std::move(truth)};
}

}  // namespace imucal
