// VirtualGimbalOptions: validation and the JSON config (docs/virtual-gimbal.md).
// nlohmann-json stays in this file.

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <limits>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <gimbal/frame_codec.hpp>
#include <gimbal/virtual_gimbal.hpp>
#include <imucal/json_error.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/sensor_terms.hpp>
#include <imucal/sensors.hpp>

namespace gimbal {
namespace {

using nlohmann::json;
constexpr const char* kConfigFormat = "virtual-gimbal/1";

bool finite_pos(double v) { return std::isfinite(v) && v > 0; }
bool finite_nonneg(double v) { return std::isfinite(v) && v >= 0; }

std::optional<std::string> check_gains(const ServoGains& g, const char* what) {
  for (double v : {g.kp, g.ki, g.kd})
    if (!std::isfinite(v) || std::abs(v) >= 32768.0) return fmt::format("{}: gains must be finite, |gain| < 32768 (Q16.16)", what);
  if (!(g.output_limit_permille >= 0 && g.output_limit_permille <= 1000))
    return fmt::format("{}: output_limit_permille must be in [0, 1000]", what);
  return std::nullopt;
}

// ---- JSON reading: every read names its key path; unknown keys are errors ----

struct ParseError {
  std::string message;
};

class Reader {
 public:
  Reader(const json& j, std::string path) : j_(j), path_(std::move(path)) {
    if (!j_.is_object()) throw ParseError{path_ + ": expected an object"};
  }
  ~Reader() = default;
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  const json* get(const char* key) {
    seen_.insert(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  std::string path(const char* key) const { return path_.empty() ? key : path_ + "." + key; }

  void number(const char* key, double& v) {
    if (const json* x = get(key)) {
      if (!x->is_number()) throw ParseError{path(key) + ": expected a number"};
      v = x->get<double>();
    }
  }
  template <class Int>
  void integer(const char* key, Int& v) {
    if (const json* x = get(key)) {
      if (!x->is_number_integer()) throw ParseError{path(key) + ": expected an integer"};
      bool ok = true;
      if (x->is_number_unsigned()) {
        const auto u = x->get<std::uint64_t>();
        ok = std::cmp_less_equal(u, std::numeric_limits<Int>::max());
        if (ok) v = static_cast<Int>(u);
      } else {
        const auto i = x->get<std::int64_t>();
        ok = std::cmp_greater_equal(i, std::numeric_limits<Int>::min()) &&
             std::cmp_less_equal(i, std::numeric_limits<Int>::max());
        if (ok) v = static_cast<Int>(i);
      }
      if (!ok) throw ParseError{path(key) + ": integer out of range"};
    }
  }
  template <int N>
  void vec(const char* key, Eigen::Matrix<double, N, 1>& v) {
    if (const json* x = get(key)) v = to_vec<N>(*x, path(key));
  }
  template <int N>
  static Eigen::Matrix<double, N, 1> to_vec(const json& x, const std::string& where) {
    if (!x.is_array() || x.size() != N) throw ParseError{fmt::format("{}: expected an array of {} numbers", where, N)};
    Eigen::Matrix<double, N, 1> v;
    for (int i = 0; i < N; ++i) {
      if (!x[static_cast<std::size_t>(i)].is_number()) throw ParseError{where + ": expected numbers"};
      v[i] = x[static_cast<std::size_t>(i)].get<double>();
    }
    return v;
  }
  void finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!seen_.count(it.key())) throw ParseError{path(it.key().c_str()) + ": unknown key"};
  }

 private:
  const json& j_;
  std::string path_;
  std::set<std::string> seen_;
};

void read_gains(const json& j, const std::string& where, ServoGains& g) {
  Reader r(j, where);
  r.number("kp", g.kp);
  r.number("ki", g.ki);
  r.number("kd", g.kd);
  r.number("output_limit_permille", g.output_limit_permille);
  r.finish();
}

void read_encoder(const json& j, const std::string& where, imucal::EncoderModel& e) {
  Reader r(j, where);
  r.integer("counts_per_rev", e.counts_per_rev);
  double noise_deg = e.noise_rms_rad * imucal::kRadToDeg;
  r.number("noise_rms_deg", noise_deg);
  e.noise_rms_rad = noise_deg * imucal::kDegToRad;
  if (const json* h = r.get("harmonics")) {
    if (!h->is_array()) throw ParseError{r.path("harmonics") + ": expected an array"};
    e.harmonics.clear();
    for (std::size_t i = 0; i < h->size(); ++i) {
      Reader hr((*h)[i], fmt::format("{}[{}]", r.path("harmonics"), i));
      imucal::EncoderHarmonic k;
      double amp_deg = 0;
      hr.integer("order", k.order);
      hr.number("amplitude_deg", amp_deg);
      hr.number("phase_rad", k.phase_rad);
      hr.finish();
      k.amplitude_rad = amp_deg * imucal::kDegToRad;
      e.harmonics.push_back(k);
    }
  }
  r.finish();
}

imucal::Result<imucal::EncoderLut> load_lut(const std::filesystem::path& p) {
  const auto ext = p.extension().string();
  if (ext == ".h" || ext == ".hpp") return imucal::read_lut_c_header(p);
  return imucal::read_lut_csv(p);
}

void read_servo(const json& j, const std::string& where, ServoModelOptions& s, const std::filesystem::path& base_dir) {
  Reader r(j, where);
  r.number("no_load_rate_deg_s", s.no_load_rate_deg_s);
  r.number("motor_time_constant_s", s.motor_time_constant_s);
  r.number("max_accel_deg_s2", s.max_accel_deg_s2);
  r.number("current_at_max_accel_a", s.current_at_max_accel_a);
  r.number("viscous_friction_per_s", s.viscous_friction_per_s);
  r.number("coulomb_friction_deg_s2", s.coulomb_friction_deg_s2);
  r.number("cogging_accel_deg_s2", s.cogging_accel_deg_s2);
  r.integer("cogging_cycles_per_rev", s.cogging_cycles_per_rev);
  r.number("cogging_phase_rad", s.cogging_phase_rad);
  r.number("max_rate_deg_s", s.max_rate_deg_s);
  r.number("control_rate_hz", s.control_rate_hz);
  if (const json* g = r.get("rate_gains")) read_gains(*g, r.path("rate_gains"), s.rate_gains);
  if (const json* g = r.get("angle_gains")) read_gains(*g, r.path("angle_gains"), s.angle_gains);
  if (const json* e = r.get("encoder")) read_encoder(*e, r.path("encoder"), s.encoder);
  if (const json* f = r.get("firmware_lut_file")) {
    if (f->is_null()) {
      s.firmware_lut.reset();
    } else if (f->is_string()) {
      std::filesystem::path p = f->get<std::string>();
      if (p.is_relative() && !base_dir.empty()) p = base_dir / p;
      auto lut = load_lut(p);
      if (!lut) throw lut.error();
      s.firmware_lut = std::move(*lut);
    } else {
      throw ParseError{r.path("firmware_lut_file") + ": expected a file name or null"};
    }
  }
  r.number("rate_noise_deg_s", s.rate_noise_deg_s);
  r.number("current_noise_ma", s.current_noise_ma);
  r.number("start_angle_deg", s.start_angle_deg);
  r.finish();
}

void read_sensor(const json& j, const std::string& where, imucal::SensorTruth& s) {
  Reader r(j, where);
  if (const json* k = r.get("kind")) {
    const auto kind = k->is_string() ? imucal::parse_sensor_kind(k->get<std::string>()) : std::nullopt;
    if (!kind) throw ParseError{r.path("kind") + ": expected \"gyro\", \"accel\" or \"mag\""};
    s.kind = *kind;
  }
  if (const json* m = r.get("matrix")) {
    if (!m->is_array() || m->size() != 3) throw ParseError{r.path("matrix") + ": expected 3 rows"};
    for (std::size_t i = 0; i < 3; ++i)
      s.map.M.row(static_cast<Eigen::Index>(i)) = Reader::to_vec<3>((*m)[i], r.path("matrix")).transpose();
  }
  r.vec<3>("offset", s.map.b);
  r.vec<3>("lever_arm_m", s.lever_arm_m);
  r.number("noise_sigma", s.noise_sigma);
  r.number("time_offset_s", s.time_offset_s);
  r.integer("raw_min", s.raw_min);
  r.integer("raw_max", s.raw_max);
  // The optional terms, in the calibration JSON's form (sensor_terms.hpp), so a
  // fitted calibration's fields can be pasted in as the truth.
  imucal::SensorCalibration terms_cal;
  terms_cal.kind = s.kind;
  for (const char* key : {"g_sensitivity", "g_sensitivity_position_m", "size_effect_m", "temperature"})
    if (const json* t = r.get(key)) {
      json v = *t;
      // The sim knows each chip's temperature column: the config may leave it out.
      if (std::string_view(key) == "temperature" && v.is_object() && !v.contains("column"))
        v["column"] = std::string(imucal::default_temperature_column(where.substr(where.rfind('.') + 1)));
      terms_cal.extra[key] = v.dump();
    }
  if (!terms_cal.extra.empty()) {
    if (terms_cal.extra.contains("g_sensitivity_position_m") && !terms_cal.extra.contains("g_sensitivity"))
      throw ParseError{r.path("g_sensitivity_position_m") + ": needs g_sensitivity"};
    auto t = imucal::sensor_terms(terms_cal, where);
    if (!t) throw ParseError{t.error().message};
    if (terms_cal.extra.contains("temperature") && !t->temperature)
      throw ParseError{r.path("temperature") + ": expected \"reference_c\" and \"offset\" and/or \"matrix\" coefficients"};
    if (t->g_sensitivity) s.g_sensitivity = *t->g_sensitivity, s.lever_arm_m = t->g_sensitivity_position_m;
    if (t->size_effect_m) s.size_effect_m = *t->size_effect_m;
    if (t->temperature) s.temperature = *t->temperature;
  }
  r.finish();
}

json gains_json(const ServoGains& g) {
  return {{"kp", g.kp}, {"ki", g.ki}, {"kd", g.kd}, {"output_limit_permille", g.output_limit_permille}};
}

json servo_json(const ServoModelOptions& s) {
  json h = json::array();
  for (const auto& k : s.encoder.harmonics)
    h.push_back({{"order", k.order}, {"amplitude_deg", k.amplitude_rad * imucal::kRadToDeg}, {"phase_rad", k.phase_rad}});
  return {
      {"no_load_rate_deg_s", s.no_load_rate_deg_s},
      {"motor_time_constant_s", s.motor_time_constant_s},
      {"max_accel_deg_s2", s.max_accel_deg_s2},
      {"current_at_max_accel_a", s.current_at_max_accel_a},
      {"viscous_friction_per_s", s.viscous_friction_per_s},
      {"coulomb_friction_deg_s2", s.coulomb_friction_deg_s2},
      {"cogging_accel_deg_s2", s.cogging_accel_deg_s2},
      {"cogging_cycles_per_rev", s.cogging_cycles_per_rev},
      {"cogging_phase_rad", s.cogging_phase_rad},
      {"max_rate_deg_s", s.max_rate_deg_s},
      {"control_rate_hz", s.control_rate_hz},
      {"rate_gains", gains_json(s.rate_gains)},
      {"angle_gains", gains_json(s.angle_gains)},
      {"encoder",
       {{"counts_per_rev", s.encoder.counts_per_rev},
        {"noise_rms_deg", s.encoder.noise_rms_rad * imucal::kRadToDeg},
        {"harmonics", h}}},
      {"firmware_lut_file", nullptr},
      {"rate_noise_deg_s", s.rate_noise_deg_s},
      {"current_noise_ma", s.current_noise_ma},
      {"start_angle_deg", s.start_angle_deg},
  };
}

template <int N>
json vec_json(const Eigen::Matrix<double, N, 1>& v) {
  json a = json::array();
  for (int i = 0; i < N; ++i) a.push_back(v[i]);
  return a;
}

}  // namespace

std::optional<std::string> ServoModelOptions::validate() const {
  if (!finite_pos(no_load_rate_deg_s)) return "no_load_rate_deg_s must be > 0";
  if (!finite_pos(motor_time_constant_s)) return "motor_time_constant_s must be > 0";
  if (!finite_pos(max_accel_deg_s2)) return "max_accel_deg_s2 must be > 0";
  if (!finite_nonneg(current_at_max_accel_a)) return "current_at_max_accel_a must be >= 0";
  if (!finite_nonneg(viscous_friction_per_s)) return "viscous_friction_per_s must be >= 0";
  if (!finite_nonneg(coulomb_friction_deg_s2)) return "coulomb_friction_deg_s2 must be >= 0";
  if (!finite_nonneg(cogging_accel_deg_s2)) return "cogging_accel_deg_s2 must be >= 0";
  if (cogging_cycles_per_rev < 0 || cogging_cycles_per_rev > 1000) return "cogging_cycles_per_rev must be in [0, 1000]";
  if (!std::isfinite(cogging_phase_rad)) return "cogging_phase_rad must be finite";
  if (!finite_pos(max_rate_deg_s)) return "max_rate_deg_s must be > 0";
  if (!(control_rate_hz >= 250.0 && control_rate_hz <= 4000.0)) return "control_rate_hz must be in [250, 4000]";
  if (auto e = check_gains(rate_gains, "rate_gains")) return e;
  if (auto e = check_gains(angle_gains, "angle_gains")) return e;
  if (encoder.counts_per_rev != 4096) return "encoder.counts_per_rev must be 4096 (the protocol's position_ticks)";
  if (!finite_nonneg(encoder.noise_rms_rad)) return "encoder noise must be >= 0";
  for (const auto& h : encoder.harmonics)
    if (h.order < 1 || !std::isfinite(h.amplitude_rad) || !std::isfinite(h.phase_rad))
      return "encoder harmonics need order >= 1 and finite amplitude and phase";
  if (firmware_lut && firmware_lut->counts_per_rev() != encoder.counts_per_rev)
    return "firmware_lut must have as many entries as the encoder has counts";
  if (!finite_nonneg(rate_noise_deg_s)) return "rate_noise_deg_s must be >= 0";
  if (!finite_nonneg(current_noise_ma)) return "current_noise_ma must be >= 0";
  if (!std::isfinite(start_angle_deg)) return "start_angle_deg must be finite";
  return std::nullopt;
}

VirtualGimbalOptions VirtualGimbalOptions::defaults(std::uint64_t seed) {
  VirtualGimbalOptions o;
  o.seed = seed;
  o.sensors = imucal::default_imu_truth(seed);
  return o;
}

std::optional<std::string> VirtualGimbalOptions::validate() const {
  if (auto e = servo_x.validate()) return "servo_x: " + *e;
  if (auto e = servo_y.validate()) return "servo_y: " + *e;
  for (const auto& [name, s] : sensors) {
    const imucal::SensorInfo* info = imucal::find_sensor(name);
    if (!info) return "unknown sensor '" + name + "' (gyr1, gyr2, acc1, acc2, comp)";
    if (info->kind != s.kind) return "sensor '" + name + "' must be of kind " + std::string(imucal::to_string(info->kind));
    if (!s.map.M.allFinite() || !s.map.b.allFinite() || !s.lever_arm_m.allFinite())
      return "sensor '" + name + "': matrix, offset and lever arm must be finite";
    if (std::abs(s.map.M.determinant()) < 1e-300) return "sensor '" + name + "' has a singular matrix";
    if (!finite_nonneg(s.noise_sigma)) return "sensor '" + name + "': noise_sigma must be >= 0";
    if (!(std::abs(s.time_offset_s) <= 0.1)) return "sensor '" + name + "': |time_offset_s| must be <= 0.1";
    if (s.raw_min < -32768 || s.raw_max > 32767 || s.raw_min >= s.raw_max)
      return "sensor '" + name + "': need -32768 <= raw_min < raw_max <= 32767";
  }
  if (!field_base_uT.allFinite()) return "field_base_uT must be finite";
  if (!finite_pos(gravity_m_s2)) return "gravity_m_s2 must be > 0";
  if (!base_tilt_rad.allFinite() || base_tilt_rad.cwiseAbs().maxCoeff() > 0.5) return "base_tilt_rad must be within ±0.5 rad";
  if (!(std::abs(imu_time_offset_s) <= 0.1)) return "|imu_time_offset_s| must be <= 0.1";
  if (!(std::abs(imu_clock_ppm) <= 10000)) return "|imu_clock_ppm| must be <= 10000";
  if (imu_calibration_capacity_bytes == 0 || imu_calibration_capacity_bytes > kMaxCalibrationBlobBytes)
    return "imu_calibration_capacity_bytes must be 1..4096";
  for (double v : {ambient_temp_c, self_heating_c, mpu6050_die_offset_c})
    if (!(std::isfinite(v) && std::abs(v) < 150)) return "temperatures must be finite and within ±150 °C";
  if (!finite_pos(self_heating_time_constant_s)) return "self_heating_time_constant_s must be > 0";
  if (!finite_nonneg(temp_noise_c)) return "temp_noise_c must be >= 0";
  if (!(abs_pressure_pa > 0 && abs_pressure_pa < 2e7)) return "abs_pressure_pa must be in (0, 2e7)";
  if (!finite_nonneg(abs_pressure_noise_pa) || !finite_nonneg(diff_pressure_noise_pa)) return "pressure noise must be >= 0";
  if (baud_bps < 1200 || baud_bps > 4'000'000) return "baud_bps must be in [1200, 4000000]";
  if (reference_timeout_ms != 0 &&
      (reference_timeout_ms < kMinReferenceTimeoutMs || reference_timeout_ms > kMaxReferenceTimeoutMs))
    return fmt::format("reference_timeout_ms must be 0 (off) or {}…{}", kMinReferenceTimeoutMs, kMaxReferenceTimeoutMs);
  if (tx_buffer_bytes < kMaxFrameBytes + 32)
    return fmt::format("tx_buffer_bytes must hold one frame and a reply ({} bytes)", kMaxFrameBytes + 32);
  return std::nullopt;
}

imucal::Result<VirtualGimbalOptions> VirtualGimbalOptions::from_json(std::string_view text, std::string_view name,
                                                                     const std::filesystem::path& base_dir) {
  const std::string file(name);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    return imucal::invalid_json(e.what(), e.byte, text, file);
  } catch (const json::exception& e) {  // out_of_range 406: a number too large for a double
    return imucal::invalid_json(e.what(), file);
  }
  try {
    Reader r(j, "");
    if (const json* f = r.get("format"); f && (!f->is_string() || f->get<std::string>() != kConfigFormat))
      throw ParseError{fmt::format("format: expected \"{}\"", kConfigFormat)};
    std::uint64_t seed = 1;
    r.integer("seed", seed);
    VirtualGimbalOptions o = defaults(seed);
    if (const json* s = r.get("servo_x")) read_servo(*s, "servo_x", o.servo_x, base_dir);
    if (const json* s = r.get("servo_y")) read_servo(*s, "servo_y", o.servo_y, base_dir);
    if (const json* s = r.get("sensors")) {
      Reader sr(*s, "sensors");
      for (const auto& info : imucal::known_sensors()) {
        const std::string key(info.name);
        const json* v = sr.get(key.c_str());
        if (!v) continue;
        if (v->is_null()) {
          o.sensors.erase(key);
          continue;
        }
        imucal::SensorTruth t = o.sensors.count(key) ? o.sensors[key] : imucal::SensorTruth{};
        t.kind = info.kind;
        read_sensor(*v, sr.path(key.c_str()), t);
        o.sensors[key] = t;
      }
      sr.finish();
    }
    r.vec<3>("field_base_uT", o.field_base_uT);
    r.number("gravity_m_s2", o.gravity_m_s2);
    r.vec<2>("base_tilt_rad", o.base_tilt_rad);
    r.number("imu_time_offset_s", o.imu_time_offset_s);
    r.number("imu_clock_ppm", o.imu_clock_ppm);
    r.number("ambient_temp_c", o.ambient_temp_c);
    r.number("self_heating_c", o.self_heating_c);
    r.number("self_heating_time_constant_s", o.self_heating_time_constant_s);
    r.number("mpu6050_die_offset_c", o.mpu6050_die_offset_c);
    r.number("temp_noise_c", o.temp_noise_c);
    r.number("abs_pressure_pa", o.abs_pressure_pa);
    r.number("abs_pressure_noise_pa", o.abs_pressure_noise_pa);
    r.number("diff_pressure_noise_pa", o.diff_pressure_noise_pa);
    r.integer("baud_bps", o.baud_bps);
    if (const json* t = r.get("telemetry")) {
      const auto mode = t->is_string() ? parse_telemetry_mode(t->get<std::string>()) : std::nullopt;
      if (!mode) throw ParseError{"telemetry: expected \"full\", \"reduced\" or \"off\""};
      o.telemetry = *mode;
    }
    r.integer("tx_buffer_bytes", o.tx_buffer_bytes);
    r.integer("rx_buffer_bytes", o.rx_buffer_bytes);
    r.integer("imu_calibration_capacity_bytes", o.imu_calibration_capacity_bytes);
    r.integer("reference_timeout_ms", o.reference_timeout_ms);
    r.finish();
    if (auto e = o.validate()) return imucal::fail(imucal::Errc::invalid_data, *e, file);
    return o;
  } catch (const ParseError& e) {
    return imucal::fail(imucal::Errc::parse_error, e.message, file);
  } catch (const imucal::Error& e) {
    return std::unexpected(e);
  }
}

imucal::Result<VirtualGimbalOptions> VirtualGimbalOptions::from_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return imucal::fail(imucal::Errc::io_error, "cannot open the config file", path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return from_json(ss.str(), path.string(), path.parent_path());
}

std::string VirtualGimbalOptions::to_json() const {
  json sensors_j = json::object();
  for (const auto& [name, s] : sensors) {
    json m = json::array();
    for (int i = 0; i < 3; ++i) m.push_back(vec_json<3>(s.map.M.row(i).transpose()));
    json js = {{"kind", std::string(imucal::to_string(s.kind))},
               {"matrix", m},
               {"offset", vec_json<3>(s.map.b)},
               {"noise_sigma", s.noise_sigma},
               {"time_offset_s", s.time_offset_s},
               {"raw_min", s.raw_min},
               {"raw_max", s.raw_max}};
    if (s.kind == imucal::SensorKind::accel) js["lever_arm_m"] = vec_json<3>(s.lever_arm_m);
    imucal::SensorTerms terms;
    if (!s.g_sensitivity.isZero()) terms.g_sensitivity = s.g_sensitivity, terms.g_sensitivity_position_m = s.lever_arm_m;
    if (!s.size_effect_m.isZero()) terms.size_effect_m = s.size_effect_m;
    if (!s.temperature.offset.empty() || !s.temperature.matrix.empty()) terms.temperature = s.temperature;
    imucal::SensorCalibration terms_cal;
    imucal::set_sensor_terms(terms_cal, terms);
    for (const auto& [key, text] : terms_cal.extra) js[key] = json::parse(text);
    sensors_j[name] = js;
  }
  for (const auto& info : imucal::known_sensors())
    if (!sensors.count(std::string(info.name))) sensors_j[std::string(info.name)] = nullptr;
  const json j = {
      {"format", kConfigFormat},
      {"seed", seed},
      {"servo_x", servo_json(servo_x)},
      {"servo_y", servo_json(servo_y)},
      {"sensors", sensors_j},
      {"field_base_uT", vec_json<3>(field_base_uT)},
      {"gravity_m_s2", gravity_m_s2},
      {"base_tilt_rad", vec_json<2>(base_tilt_rad)},
      {"imu_time_offset_s", imu_time_offset_s},
      {"imu_clock_ppm", imu_clock_ppm},
      {"ambient_temp_c", ambient_temp_c},
      {"self_heating_c", self_heating_c},
      {"self_heating_time_constant_s", self_heating_time_constant_s},
      {"mpu6050_die_offset_c", mpu6050_die_offset_c},
      {"temp_noise_c", temp_noise_c},
      {"abs_pressure_pa", abs_pressure_pa},
      {"abs_pressure_noise_pa", abs_pressure_noise_pa},
      {"diff_pressure_noise_pa", diff_pressure_noise_pa},
      {"baud_bps", baud_bps},
      {"telemetry", std::string(gimbal::to_string(telemetry))},
      {"tx_buffer_bytes", tx_buffer_bytes},
      {"rx_buffer_bytes", rx_buffer_bytes},
      {"imu_calibration_capacity_bytes", imu_calibration_capacity_bytes},
      {"reference_timeout_ms", reference_timeout_ms},
  };
  return j.dump(2) + "\n";
}

}  // namespace gimbal
