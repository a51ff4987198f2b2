// Ferraris six-position calibration as imucal computes it (ferraris.hpp, docs/ferraris.md).

#include <fmt/format.h>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <imucal/ferraris.hpp>
#include <imucal/sensor_terms.hpp>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "json_text.hpp"

namespace imucal {

namespace {

constexpr std::array<std::string_view, 6> kPoses = {"x_p", "x_a", "y_p", "y_a", "z_p", "z_a"};
constexpr int kRot = 6;  // index of x_rot

using Json = nlohmann::ordered_json;

Result<void> check_sections(const FerrarisSections& s, std::size_t samples, std::string_view name) {
  const std::string where = name.empty() ? std::string() : std::string(name) + ": ";
  for (std::size_t i = 0; i < kFerrarisSectionCount; ++i) {
    if (s[i].empty()) return fail(Errc::invalid_data, fmt::format("{}section {} is missing", where, kFerrarisSectionNames[i]));
    std::size_t count = 0;
    for (const auto& iv : s[i]) {
      if (iv.end > samples)
        return fail(Errc::invalid_data,
                    fmt::format("{}section {} ends at sample {}, after the recording's {} samples", where,
                                kFerrarisSectionNames[i], iv.end, samples));
      count += iv.size();
    }
    if (count == 0)
      return fail(Errc::invalid_data, fmt::format("{}section {} has no samples", where, kFerrarisSectionNames[i]));
  }
  return {};
}

template <class F>
void for_each_sample(const std::vector<StaticInterval>& section, F&& f) {
  for (const auto& iv : section)
    for (std::size_t k = iv.begin; k < iv.end; ++k) f(k);
}

Eigen::Vector3d section_mean(const std::vector<Eigen::Vector3d>& x, const std::vector<StaticInterval>& section) {
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  std::size_t n = 0;
  for_each_sample(section, [&](std::size_t k) {
    s += x[k];
    ++n;
  });
  return s / static_cast<double>(n);
}

Eigen::Matrix3d matrix_of(const Json& j, const std::string& key, std::string_view name) {
  const Json& a = j.at(key);
  if (!a.is_array() || a.size() != 3) throw std::invalid_argument(fmt::format("{}: {} must be a 3x3 array", name, key));
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    const Json& row = a.at(static_cast<std::size_t>(r));
    if (!row.is_array() || row.size() != 3)
      throw std::invalid_argument(fmt::format("{}: {} must be a 3x3 array", name, key));
    for (int c = 0; c < 3; ++c) {
      const Json& v = row.at(static_cast<std::size_t>(c));
      if (!v.is_number() || !std::isfinite(v.get<double>()))
        throw std::invalid_argument(fmt::format("{}: {}[{}][{}] is not a finite number", name, key, r, c));
      m(r, c) = v.get<double>();
    }
  }
  return m;
}

Eigen::Vector3d vector_of(const Json& j, const std::string& key, std::string_view name) {
  const Json& a = j.at(key);
  if (!a.is_array() || a.size() != 3) throw std::invalid_argument(fmt::format("{}: {} must be 3 numbers", name, key));
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    const Json& x = a.at(static_cast<std::size_t>(i));
    if (!x.is_number() || !std::isfinite(x.get<double>()))
      throw std::invalid_argument(fmt::format("{}: {}[{}] is not a finite number", name, key, i));
    v[i] = x.get<double>();
  }
  return v;
}

std::string string_or_null(const Json& j, const char* key, const std::string& fallback) {
  if (!j.contains(key) || j.at(key).is_null()) return fallback;
  return j.at(key).is_string() ? j.at(key).get<std::string>() : fallback;
}

Json info_json(const FerrarisCalibrationInfo& f) {
  Json j;
  j["acc_unit"] = f.acc_unit;
  j["gyr_unit"] = f.gyr_unit;
  j["from_acc_unit"] = f.from_acc_unit;
  j["from_gyr_unit"] = f.from_gyr_unit;
  j["comment"] = f.comment.empty() ? Json(nullptr) : Json(f.comment);
  j["K_a"] = detail::matrix_json(f.K_a);
  j["R_a"] = detail::matrix_json(f.R_a);
  j["b_a"] = detail::vector_json(f.b_a);
  j["K_g"] = detail::matrix_json(f.K_g);
  j["R_g"] = detail::matrix_json(f.R_g);
  j["K_ga"] = detail::matrix_json(f.K_ga);
  j["b_g"] = detail::vector_json(f.b_g);
  j["cal_type"] = f.cal_type;
  j["_format_version"] = "2.0.0";
  return j;
}

FerrarisCalibrationInfo info_from_json(const Json& j, std::string_view name) {
  if (!j.is_object() || !j.contains("cal_type") || !j.at("cal_type").is_string())
    throw std::invalid_argument(fmt::format("{}: not an imucal calibration (no \"cal_type\")", name));
  FerrarisCalibrationInfo f;
  f.cal_type = j.at("cal_type").get<std::string>();
  if (f.cal_type != "Ferraris" && f.cal_type != "Turntable")
    throw std::invalid_argument(
        fmt::format("{}: imucal cal_type \"{}\" is not supported (Ferraris or Turntable)", name, f.cal_type));
  if (j.contains("_format_version")) {
    const std::string v = j.at("_format_version").is_string() ? j.at("_format_version").get<std::string>() : "";
    if (v.rfind("2.", 0) != 0)
      throw std::invalid_argument(fmt::format("{}: imucal _format_version \"{}\" is not supported (2.x)", name, v));
  }
  for (const char* k : {"K_a", "R_a", "b_a", "K_g", "R_g", "K_ga", "b_g"})
    if (!j.contains(k)) throw std::invalid_argument(fmt::format("{}: imucal calibration without {}", name, k));
  f.K_a = matrix_of(j, "K_a", name);
  f.R_a = matrix_of(j, "R_a", name);
  f.b_a = vector_of(j, "b_a", name);
  f.K_g = matrix_of(j, "K_g", name);
  f.R_g = matrix_of(j, "R_g", name);
  f.K_ga = matrix_of(j, "K_ga", name);
  f.b_g = vector_of(j, "b_g", name);
  f.acc_unit = string_or_null(j, "acc_unit", "m/s^2");
  f.gyr_unit = string_or_null(j, "gyr_unit", "deg/s");
  f.from_acc_unit = string_or_null(j, "from_acc_unit", "");
  f.from_gyr_unit = string_or_null(j, "from_gyr_unit", "");
  f.comment = string_or_null(j, "comment", "");
  return f;
}

bool invertible(const Eigen::Matrix3d& m) {
  const double d = m.determinant();
  return std::isfinite(d) && std::abs(d) > 1e-12 * std::max(1.0, m.cwiseAbs().maxCoeff() * m.cwiseAbs().maxCoeff() *
                                                                       m.cwiseAbs().maxCoeff());
}

}  // namespace

int ferraris_section_index(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kFerrarisSectionCount; ++i)
    if (kFerrarisSectionNames[i] == name) return static_cast<int>(i);
  return -1;
}

std::string FerrarisDetectOptions::validate() const {
  if (!(window_s > 0) || !std::isfinite(window_s)) return "the variance window must be > 0 s";
  if (!(threshold_factor > 1) || !std::isfinite(threshold_factor)) return "the threshold factor must be > 1";
  if (!(min_pose_s >= 0) || !std::isfinite(min_pose_s)) return "the minimum pose length must be >= 0 s";
  if (!(pose_axis_min > 0 && pose_axis_min <= 1)) return "pose_axis_min must be in (0, 1]";
  if (!(rotation_axis_min > 0 && rotation_axis_min <= 1)) return "rotation_axis_min must be in (0, 1]";
  return {};
}

std::string FerrarisOptions::validate() const {
  if (!std::isfinite(gravity) || gravity == 0) return "gravity must be a non-zero number";
  if (!std::isfinite(expected_angle) || expected_angle == 0) return "the expected angle must be a non-zero number";
  if (!(rate_hz >= 0) || !std::isfinite(rate_hz)) return "the sampling rate must be >= 0 Hz (0: from the series)";
  if (!(max_angle_error_deg > 0) || !std::isfinite(max_angle_error_deg)) return "the angle tolerance must be > 0 deg";
  if (accel_name.empty() || gyro_name.empty() || accel_name == gyro_name)
    return "the accelerometer and gyroscope need two different names";
  return detect.validate();
}

double FerrarisOptions::gyro_output_to_rad() const { return gyr_unit == "rad/s" ? 1.0 : std::numbers::pi / 180.0; }

Eigen::Vector3d FerrarisCalibrationInfo::calibrate_acc(const Eigen::Vector3d& acc) const {
  const Eigen::Matrix3d acc_mat = R_a.inverse() * K_a.inverse();
  return acc_mat * (acc - b_a);
}

Eigen::Vector3d FerrarisCalibrationInfo::calibrate_gyr(const Eigen::Vector3d& gyr,
                                                       const Eigen::Vector3d& calibrated_acc) const {
  const Eigen::Matrix3d gyro_mat = R_g.inverse() * K_g.inverse();
  return gyro_mat * (gyr - (K_ga * calibrated_acc + b_g));
}

std::string format_imucal_json(const FerrarisCalibrationInfo& info) { return info_json(info).dump(4) + "\n"; }

bool looks_like_imucal_json(std::string_view json) {
  const auto j = Json::parse(json, nullptr, false);
  return j.is_object() && j.contains("cal_type");
}

Result<FerrarisCalibrationInfo> parse_imucal_json(std::string_view json, std::string_view name) {
  const auto j = Json::parse(json, nullptr, false);
  if (j.is_discarded()) return fail(Errc::parse_error, "not valid JSON", std::string(name));
  try {
    return info_from_json(j, name);
  } catch (const std::exception& e) {
    return fail(Errc::parse_error, e.what());
  }
}

Calibration calibration_from_imucal(const FerrarisCalibrationInfo& f, std::string_view accel_name,
                                    std::string_view gyro_name) {
  Calibration c;
  const double to_rad = f.gyr_unit == "rad/s" ? 1.0 : std::numbers::pi / 180.0;
  const std::string form = info_json(f).dump();
  SensorCalibration acc;
  acc.kind = SensorKind::accel;
  acc.unit = "m/s^2";
  acc.model = "ferraris";
  acc.map.M = f.R_a.inverse() * f.K_a.inverse();
  acc.map.b = -acc.map.M * f.b_a;
  acc.extra["raw_unit"] = Json(f.from_acc_unit).dump();
  acc.extra["imucal_form"] = form;
  SensorCalibration gyr;
  gyr.kind = SensorKind::gyro;
  gyr.unit = "rad/s";
  gyr.model = "ferraris";
  const Eigen::Matrix3d P = to_rad * (f.R_g.inverse() * f.K_g.inverse());
  gyr.map.M = P;
  gyr.map.b = -P * f.b_g;
  SensorTerms terms;
  terms.g_sensitivity = -P * f.K_ga;
  set_sensor_terms(gyr, terms);
  gyr.extra["raw_unit"] = Json(f.from_gyr_unit).dump();
  gyr.extra["g_sensitivity_source"] = Json(std::string(accel_name)).dump();
  gyr.extra["imucal_form"] = form;
  c.sensors[std::string(accel_name)] = acc;
  c.sensors[std::string(gyro_name)] = gyr;
  c.notes.push_back(fmt::format(
      "imucal {} calibration converted: {} M = R_a^-1 K_a^-1, b = -M b_a; {} M = c R_g^-1 K_g^-1 (c = {}), b = -M b_g, "
      "g_sensitivity = -M K_ga (f = the calibrated {})",
      f.cal_type, accel_name, gyro_name, to_rad == 1.0 ? "1" : "pi/180", accel_name));
  return c;
}

Result<FerrarisCalibrationInfo> imucal_form(const Calibration& c) {
  for (const auto& [name, s] : c.sensors) {
    const auto it = s.extra.find("imucal_form");
    if (it == s.extra.end()) continue;
    const auto j = Json::parse(it->second, nullptr, false);
    if (j.is_discarded()) return fail(Errc::parse_error, fmt::format("sensors.{}.imucal_form is not valid JSON", name));
    try {
      return info_from_json(j, fmt::format("sensors.{}.imucal_form", name));
    } catch (const std::exception& e) {
      return fail(Errc::parse_error, e.what());
    }
  }
  return fail(Errc::invalid_data,
              "the calibration has no imucal form (sensors' \"imucal_form\"): only a Ferraris calibration "
              "(imucal-fit ferraris, or one read from imucal) can be exported to imucal");
}

Result<FerrarisSections> parse_ferraris_section_list(std::string_view json, std::string_view name,
                                                     std::size_t samples) {
  const auto j = Json::parse(json, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return fail(Errc::parse_error, "not a JSON object of sections", std::string(name));
  FerrarisSections s;
  for (const auto& [key, v] : j.items()) {
    const int i = ferraris_section_index(key);
    if (i < 0)
      return fail(Errc::invalid_data,
                  fmt::format("{}: unknown section \"{}\" (expected x_p, x_a, y_p, y_a, z_p, z_a, x_rot, y_rot, z_rot)",
                              name, key));
    if (!v.is_object() || !v.contains("start") || !v.contains("end") || !v["start"].is_number_integer() ||
        !v["end"].is_number_integer())
      return fail(Errc::invalid_data, fmt::format("{}: section {} needs integer \"start\" and \"end\"", name, key));
    const auto a = v["start"].get<long long>(), b = v["end"].get<long long>();
    if (a < 0 || b <= a)
      return fail(Errc::invalid_data,
                  fmt::format("{}: section {} has start {} and end {} (need 0 <= start < end)", name, key, a, b));
    s[static_cast<std::size_t>(i)] = {{static_cast<std::size_t>(a), static_cast<std::size_t>(b)}};
  }
  if (auto ok = check_sections(s, samples, name); !ok) return std::unexpected(ok.error());
  return s;
}

Result<FerrarisSections> read_ferraris_section_list(const std::filesystem::path& path, std::size_t samples) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return fail(Errc::io_error, "cannot open the section list", path.string());
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_ferraris_section_list(ss.str(), path.string(), samples);
}

Result<FerrarisSections> ferraris_sections_from_labels(const std::vector<std::string>& labels) {
  FerrarisSections s;
  std::size_t k = 0;
  while (k < labels.size()) {
    const std::string& l = labels[k];
    std::size_t e = k + 1;
    while (e < labels.size() && labels[e] == l) ++e;
    if (!l.empty() && l != "-") {
      const int i = ferraris_section_index(l);
      if (i < 0)
        return fail(Errc::invalid_data,
                    fmt::format("unknown section label \"{}\" at sample {} (expected x_p, x_a, y_p, y_a, z_p, z_a, "
                                "x_rot, y_rot, z_rot, or empty)",
                                l, k));
      s[static_cast<std::size_t>(i)].push_back({k, e});
    }
    k = e;
  }
  if (auto ok = check_sections(s, labels.size(), "label column"); !ok) return std::unexpected(ok.error());
  return s;
}

Result<FerrarisResult> calibrate_ferraris(const ImuSeries& series, const FerrarisSections& sections,
                                          const FerrarisOptions& o) {
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("calibrate_ferraris: " + err);
  const std::size_t n = series.accel_counts.size();
  if (series.gyro_counts.size() != n)
    return fail(Errc::invalid_data, "a Ferraris calibration needs a gyroscope and an accelerometer of equal length");
  if (auto ok = check_sections(sections, n, {}); !ok) return std::unexpected(ok.error());
  FerrarisResult out;
  out.sections = sections;
  out.rate_hz = o.rate_hz > 0 ? o.rate_hz : series.rate_hz();
  if (!(out.rate_hz > 0)) return fail(Errc::invalid_data, "the sampling rate is unknown: give rate_hz");
  const auto& acc = series.accel_counts;
  const auto& gyr = series.gyro_counts;
  const double g = o.gravity;
  FerrarisCalibrationInfo& f = out.info;
  f.from_acc_unit = o.acc_unit;
  f.from_gyr_unit = o.gyr_unit;
  f.acc_unit = "m/s^2";
  f.gyr_unit = o.gyr_unit == "rad/s" ? "rad/s" : "deg/s";

  // Accelerometer (imucal's Eq. 19-23): pose means as columns.
  Eigen::Matrix3d Uap, Uan, Ugp, Ugn;
  for (int a = 0; a < 3; ++a) {
    Uap.col(a) = section_mean(acc, sections[static_cast<std::size_t>(2 * a)]);
    Uan.col(a) = section_mean(acc, sections[static_cast<std::size_t>(2 * a + 1)]);
    Ugp.col(a) = section_mean(gyr, sections[static_cast<std::size_t>(2 * a)]);
    Ugn.col(a) = section_mean(gyr, sections[static_cast<std::size_t>(2 * a + 1)]);
  }
  f.b_a = ((Uap + Uan) / 2).diagonal();
  const Eigen::Matrix3d Ud = Uap - Uan;
  const Eigen::Vector3d ka_sq = 1 / (4 * g * g) * (Ud * Ud.transpose()).diagonal();
  f.K_a = ka_sq.cwiseSqrt().asDiagonal();
  if (!invertible(Ud) || !(ka_sq.minCoeff() > 0))
    return fail(Errc::invalid_data,
                "the six poses do not span three axes (U_a+ - U_a- is singular): check the pose sections");
  f.R_a = f.K_a.inverse() * Ud / (2 * g);

  // Gyroscope bias: the mean of all samples of the six poses; g-sensitivity Eq. 9.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  std::size_t count = 0;
  for (std::size_t p = 0; p < 6; ++p)
    for_each_sample(sections[p], [&](std::size_t k) {
      sum += gyr[k];
      ++count;
    });
  f.b_g = sum / static_cast<double>(count);
  f.K_ga = (Ugp - Ugn) / (2 * g);

  // Rotations (Eq. 13-15, 12): integrate the offset- and acc-corrected gyro.
  const Eigen::Matrix3d acc_mat = f.R_a.inverse() * f.K_a.inverse();
  Eigen::Matrix3d Ws;
  for (int a = 0; a < 3; ++a) {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    for_each_sample(sections[static_cast<std::size_t>(kRot + a)], [&](std::size_t k) {
      const Eigen::Vector3d ca = acc_mat * (acc[k] - f.b_a);
      s += gyr[k] - (f.K_ga * ca + f.b_g);
    });
    Ws.col(a) = s / out.rate_hz;
    out.rotations[static_cast<std::size_t>(a)].angle = Ws.col(a);
  }
  const bool angle_known = o.gyr_unit == "deg/s" || o.gyr_unit == "rad/s";
  const double to_deg = o.gyr_unit == "rad/s" ? 180.0 / std::numbers::pi : 1.0;
  for (int a = 0; a < 3; ++a) {
    const Eigen::Vector3d w = Ws.col(a);
    const auto name = kFerrarisSectionNames[static_cast<std::size_t>(kRot + a)];
    if (angle_known) {
      const double deg = w.norm() * to_deg, want = std::abs(o.expected_angle) * to_deg;
      if (std::abs(deg - want) > o.max_angle_error_deg)
        return fail(Errc::invalid_data,
                    fmt::format("rotation {} turns {:.1f} deg, far from the expected {:.0f} deg (tolerance {:g} deg): "
                                "check the section or the sampling rate",
                                name, deg, want, o.max_angle_error_deg));
    }
    Eigen::Index axis = 0;
    w.cwiseAbs().maxCoeff(&axis);
    if (axis != a)
      out.warnings.push_back(fmt::format("rotation {} turns mostly about the gyroscope's {} axis", name, "xyz"[axis]));
    else if (w[a] * o.expected_angle < 0)
      out.warnings.push_back(fmt::format(
          "rotation {} turns the other way than expected_angle {:g} (R_g gets a negative diagonal)", name,
          o.expected_angle));
  }
  const Eigen::Matrix3d W = Ws * (o.expected_angle * Eigen::Matrix3d::Identity()).inverse();
  const Eigen::Vector3d kg_sq = (W * W.transpose()).diagonal();
  f.K_g = kg_sq.cwiseSqrt().asDiagonal();
  if (!invertible(W)) return fail(Errc::invalid_data, "the three rotations do not span three axes");
  f.R_g = f.K_g.inverse() * W;

  out.calibration = calibration_from_imucal(f, o.accel_name, o.gyro_name);
  out.calibration.notes.clear();
  out.calibration.gravity_m_s2 = std::abs(g);
  std::size_t pose_samples = 0;
  for (std::size_t p = 0; p < 6; ++p)
    for (const auto& iv : sections[p]) pose_samples += iv.size();
  out.calibration.sensors[o.accel_name].samples = pose_samples;
  std::size_t rot_samples = 0;
  for (std::size_t p = 6; p < 9; ++p)
    for (const auto& iv : sections[p]) rot_samples += iv.size();
  out.calibration.sensors[o.gyro_name].samples = pose_samples + rot_samples;
  Json info;
  info["method"] = "ferraris";
  info["reference"] = "imucal (mad-lab-fau/imucal) FerrarisCalibration";
  info["gravity"] = g;
  info["expected_angle"] = o.expected_angle;
  info["sampling_rate_hz"] = out.rate_hz;
  Json sec;
  for (std::size_t i = 0; i < kFerrarisSectionCount; ++i) {
    Json runs = Json::array();
    for (const auto& iv : sections[i]) runs.push_back({{"start", iv.begin}, {"end", iv.end}});
    sec[std::string(kFerrarisSectionNames[i])] = runs;
  }
  info["sections"] = sec;
  Json angles;
  for (int a = 0; a < 3; ++a)
    angles[std::string(kFerrarisSectionNames[static_cast<std::size_t>(kRot + a)])] = detail::vector_json(Ws.col(a));
  info["rotation_angles"] = angles;
  out.calibration.extra["ferraris_calibration"] = info.dump();
  return out;
}

std::string FerrarisResult::summary() const {
  std::string s = fmt::format("Ferraris calibration (imucal's equations), sampling rate {:g} Hz\n", rate_hz);
  for (std::size_t i = 0; i < kFerrarisSectionCount; ++i) {
    s += fmt::format("  {:<6}", kFerrarisSectionNames[i]);
    for (const auto& iv : sections[i]) s += fmt::format(" [{}, {})", iv.begin, iv.end);
    if (i >= 6) {
      const auto& w = rotations[i - 6].angle;
      s += fmt::format("  angle {:.2f} {:.2f} {:.2f} ({}·s)", w[0], w[1], w[2], info.from_gyr_unit);
    }
    s += "\n";
  }
  const auto mat = [](const Eigen::Matrix3d& m) {
    return fmt::format("[{:.9g} {:.9g} {:.9g}; {:.9g} {:.9g} {:.9g}; {:.9g} {:.9g} {:.9g}]", m(0, 0), m(0, 1), m(0, 2),
                       m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2));
  };
  const auto vec = [](const Eigen::Vector3d& v) { return fmt::format("[{:.9g} {:.9g} {:.9g}]", v[0], v[1], v[2]); };
  s += fmt::format("  K_a  {}\n  R_a  {}\n  b_a  {}\n", mat(info.K_a), mat(info.R_a), vec(info.b_a));
  s += fmt::format("  K_g  {}\n  R_g  {}\n  K_ga {}\n  b_g  {}\n", mat(info.K_g), mat(info.R_g), mat(info.K_ga),
                   vec(info.b_g));
  return s;
}

Result<FerrarisSections> find_ferraris_sections(const ImuSeries& series, const FerrarisOptions& o,
                                                std::vector<std::string>* report) {
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("find_ferraris_sections: " + err);
  const std::size_t n = series.accel_counts.size();
  if (series.gyro_counts.size() != n || n < 10)
    return fail(Errc::invalid_data, "too few samples, or no gyroscope, to find the Ferraris sections");
  const double rate = o.rate_hz > 0 ? o.rate_hz : series.rate_hz();
  if (!(rate > 0)) return fail(Errc::invalid_data, "the sampling rate is unknown: give rate_hz");
  const auto say = [&](std::string line) {
    if (report) report->push_back(std::move(line));
  };
  const auto window = static_cast<std::size_t>(std::lround(o.detect.window_s * rate));
  // Static: both the accelerometer's and the gyroscope's variance norm below factor ×
  // their 10 % quantile (a turn about the vertical leaves the accelerometer still).
  const auto quantile10 = [](std::vector<double> x) {
    const std::size_t q = x.size() / 10;
    std::nth_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(q), x.end());
    return std::max(x[q], 1e-300);
  };
  const auto va = moving_variance_norm(series.accel_counts, window);
  const auto vg = moving_variance_norm(series.gyro_counts, window);
  const double ta = o.detect.threshold_factor * quantile10(va), tg = o.detect.threshold_factor * quantile10(vg);
  std::vector<double> v(n);
  for (std::size_t k = 0; k < n; ++k) v[k] = std::max(va[k] / ta, vg[k] / tg);
  const auto min_pose = static_cast<std::size_t>(std::lround(o.detect.min_pose_s * rate));
  const auto intervals = static_intervals(v, 1.0, std::max<std::size_t>(min_pose, 1));
  say(fmt::format("static detector: window {} samples, variance norm below {:g} x its 10 % quantile (accelerometer "
                  "{:.3g}, gyroscope {:.3g}): {} static intervals",
                  window, o.detect.threshold_factor, ta, tg, intervals.size()));
  if (intervals.empty()) return fail(Errc::invalid_data, "no static intervals found: cannot find the six poses");

  FerrarisSections s;
  std::array<std::size_t, 6> best_len{};
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();
  for (const auto& iv : intervals) {
    const Eigen::Vector3d m = section_mean(series.accel_counts, {iv});
    Eigen::Index axis = 0;
    m.cwiseAbs().maxCoeff(&axis);
    if (!(std::abs(m[axis]) >= o.detect.pose_axis_min * m.norm())) continue;
    // imucal: x_p is where the x accelerometer reads +grav.
    const bool plus = (m[axis] > 0) == (o.gravity > 0);
    const auto p = static_cast<std::size_t>(2 * axis + (plus ? 0 : 1));
    if (iv.size() > best_len[p]) {
      best_len[p] = iv.size();
      s[p] = {iv};
    }
  }
  std::string missing;
  for (std::size_t p = 0; p < 6; ++p) {
    if (s[p].empty()) {
      missing += (missing.empty() ? "" : ", ") + std::string(kPoses[p]);
      continue;
    }
    say(fmt::format("{:<6} samples [{}, {}) ({:.1f} s)", kPoses[p], s[p][0].begin, s[p][0].end,
                    static_cast<double>(s[p][0].size()) / rate));
  }
  if (!missing.empty())
    return fail(Errc::invalid_data,
                fmt::format("no static pose found for {} (each axis must be held along +g and -g)", missing));
  {
    std::size_t cnt = 0;
    for (std::size_t p = 0; p < 6; ++p)
      for_each_sample(s[p], [&](std::size_t k) {
        bias += series.gyro_counts[k];
        ++cnt;
      });
    bias /= static_cast<double>(cnt);
  }
  // Rotations: spans from the end of static interval i to the start of a later one j.
  std::vector<Eigen::Vector3d> prefix(n + 1, Eigen::Vector3d::Zero());
  for (std::size_t k = 0; k < n; ++k) prefix[k + 1] = prefix[k] + (series.gyro_counts[k] - bias);
  const bool angle_known = o.gyr_unit == "deg/s" || o.gyr_unit == "rad/s";
  const double to_deg = o.gyr_unit == "rad/s" ? 180.0 / std::numbers::pi : 1.0;
  const double want = std::abs(o.expected_angle) * to_deg;
  std::array<double, 3> best_err{1e300, 1e300, 1e300};
  std::array<double, 3> nearest_far{0, 0, 0};
  for (std::size_t i = 0; i < intervals.size(); ++i) {
    for (std::size_t j = i + 1; j < intervals.size(); ++j) {
      const std::size_t a = intervals[i].end, b = intervals[j].begin;
      if (b <= a) continue;
      const Eigen::Vector3d w = (prefix[b] - prefix[a]) / rate;
      Eigen::Index axis = 0;
      w.cwiseAbs().maxCoeff(&axis);
      if (!(std::abs(w[axis]) >= o.detect.rotation_axis_min * w.norm())) continue;
      const double deg = angle_known ? w.norm() * to_deg : want;
      const double err = std::abs(deg - want);
      const auto ax = static_cast<std::size_t>(axis);
      if (err > o.max_angle_error_deg) {
        if (std::abs(deg - want) < std::abs(nearest_far[ax] - want)) nearest_far[ax] = deg;
        continue;
      }
      // Of the spans about this axis, the one nearest the ideal turn ±angle·e_axis (a
      // span that also holds part of a flip to the next pose has off-axis angle).
      Eigen::Vector3d ideal = Eigen::Vector3d::Zero();
      ideal[axis] = std::copysign(want, w[axis]);
      const double dist = angle_known ? (w * to_deg - ideal).norm() : (w - w[axis] * Eigen::Vector3d::Unit(axis)).norm();
      if (dist < best_err[ax]) {
        best_err[ax] = dist;
        s[6 + ax] = {{a, b}};
      }
      break;  // the shortest span from interval i about this axis; later ones contain it
    }
  }
  missing.clear();
  for (std::size_t a = 0; a < 3; ++a) {
    const auto name = kFerrarisSectionNames[6 + a];
    if (s[6 + a].empty()) {
      missing += fmt::format("{}{}", missing.empty() ? "" : "; ", name);
      if (nearest_far[a] != 0)
        missing += fmt::format(" (the nearest turn about {} is {:.1f} deg, far from {:.0f})", "xyz"[a], nearest_far[a], want);
      continue;
    }
    const Eigen::Vector3d w = (prefix[s[6 + a][0].end] - prefix[s[6 + a][0].begin]) / rate;
    say(fmt::format("{:<6} samples [{}, {}) ({:.1f} s), angle {:.1f} deg about {}", name, s[6 + a][0].begin,
                    s[6 + a][0].end, static_cast<double>(s[6 + a][0].size()) / rate, w.norm() * to_deg, "xyz"[a]));
  }
  if (!missing.empty())
    return fail(Errc::invalid_data,
                fmt::format("no full rotation found for {} (between two static intervals, within {:g} deg of {:.0f} "
                            "deg about one axis)",
                            missing, o.max_angle_error_deg, want));
  return s;
}

}  // namespace imucal
