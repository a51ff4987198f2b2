// Calibration JSON (calibration-format.md). nlohmann-json stays in this file.

#include <Eigen/SVD>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include <imucal/calibration.hpp>
#include <imucal/json_error.hpp>
#include <imucal/sensor_terms.hpp>

#include "io/file_io.hpp"

namespace imucal {

namespace {

using Json = nlohmann::ordered_json;

constexpr std::string_view kFormatPrefix = "imucal-calibration/";
// σ_min/σ_max below this: M cannot be inverted in double precision to any use.
constexpr double kSingularRatio = 1e-12;
constexpr std::size_t kLineWidth = 100;

const char* const kTopFields[] = {"format", "gravity", "base_tilt_rad", "sensors"};
const char* const kSensorFields[] = {"kind",        "unit",          "model",    "matrix",
                                     "offset",      "lever_arm_m",   "time_offset_s",
                                     "residual",    "samples"};

template <std::size_t N>
bool known(const char* const (&fields)[N], std::string_view key) {
  for (const char* f : fields)
    if (key == f) return true;
  return false;
}

// ---------------------------------------------------------------- reading

class CalReader {
 public:
  explicit CalReader(std::string_view file) : file_(file) {}

  Result<Calibration> read(std::string_view text);

 private:
  std::unexpected<Error> bad(Errc code, const std::string& path, const std::string& what) const {
    return fail(code, path.empty() ? what : path + ": " + what, file_);
  }
  std::unexpected<Error> bad(const std::string& path, const std::string& what) const {
    return bad(Errc::parse_error, path, what);
  }
  Result<double> number(const Json& j, const std::string& path) const;
  template <int N>
  Result<Eigen::Matrix<double, N, 1>> vector(const Json& j, const std::string& path) const;
  Result<Eigen::Matrix3d> matrix(const Json& j, const std::string& path) const;
  Result<std::string> string(const Json& j, const std::string& path) const;
  Result<SensorCalibration> sensor(const std::string& key, const Json& j,
                                   const std::string& path) const;
  Result<void> check_format(const Json& root) const;
  Result<std::string> unit(const Json& j, SensorKind kind, const std::string& path) const;

  std::string file_;
  mutable std::vector<std::string> notes_;
};

std::string got(const Json& j) { return std::string(", got ") + j.type_name(); }

Result<double> CalReader::number(const Json& j, const std::string& path) const {
  if (!j.is_number()) return bad(path, "expected a finite number" + got(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) return bad(path, "expected a finite number");
  return v;
}

template <int N>
Result<Eigen::Matrix<double, N, 1>> CalReader::vector(const Json& j,
                                                      const std::string& path) const {
  if (!j.is_array() || j.size() != N)
    return bad(path, "expected an array of " + std::to_string(N) + " numbers" +
                         (j.is_array() ? ", got " + std::to_string(j.size()) + " elements" : got(j)));
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) {
    auto x = number(j[static_cast<std::size_t>(i)], path + "[" + std::to_string(i) + "]");
    if (!x) return std::unexpected(x.error());
    v[i] = *x;
  }
  return v;
}

Result<Eigen::Matrix3d> CalReader::matrix(const Json& j, const std::string& path) const {
  if (!j.is_array() || j.size() != 3)
    return bad(path, "expected 3 rows of 3 numbers" +
                         (j.is_array() ? ", got " + std::to_string(j.size()) + " rows" : got(j)));
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    auto row = vector<3>(j[static_cast<std::size_t>(r)], path + "[" + std::to_string(r) + "]");
    if (!row) return std::unexpected(row.error());
    m.row(r) = row->transpose();
  }
  return m;
}

Result<std::string> CalReader::string(const Json& j, const std::string& path) const {
  if (!j.is_string()) return bad(path, "expected a string" + got(j));
  return j.get<std::string>();
}

Result<SensorCalibration> CalReader::sensor(const std::string& key, const Json& j,
                                            const std::string& path) const {
  if (!j.is_object()) return bad(path, "expected an object" + got(j));
  SensorCalibration s;

  if (!j.contains("kind")) return bad(path + ".kind", "missing");
  auto kind_text = string(j["kind"], path + ".kind");
  if (!kind_text) return std::unexpected(kind_text.error());
  const auto kind = parse_sensor_kind(*kind_text);
  if (!kind)
    return bad(path + ".kind", "unknown sensor kind \"" + *kind_text + "\" (expected gyro, accel or mag)");
  s.kind = *kind;
  if (const SensorInfo* info = find_sensor(key); info && info->kind != s.kind)
    return bad(Errc::invalid_data, path + ".kind",
               "\"" + *kind_text + "\" does not match sensor " + key + " (a " +
                   std::string(to_string(info->kind)) + ")");

  auto u = unit(j, s.kind, path + ".unit");
  if (!u) return std::unexpected(u.error());
  s.unit = std::move(*u);
  if (j.contains("model")) {
    auto m = string(j["model"], path + ".model");
    if (!m) return std::unexpected(m.error());
    s.model = std::move(*m);
  }

  if (!j.contains("matrix")) return bad(path + ".matrix", "missing");
  auto m = matrix(j["matrix"], path + ".matrix");
  if (!m) return std::unexpected(m.error());
  s.map.M = *m;
  if (!j.contains("offset")) return bad(path + ".offset", "missing");
  auto b = vector<3>(j["offset"], path + ".offset");
  if (!b) return std::unexpected(b.error());
  s.map.b = *b;

  if (j.contains("lever_arm_m") && !j["lever_arm_m"].is_null()) {
    auto r = vector<3>(j["lever_arm_m"], path + ".lever_arm_m");
    if (!r) return std::unexpected(r.error());
    s.lever_arm_m = *r;
  }
  if (j.contains("time_offset_s")) {
    auto t = number(j["time_offset_s"], path + ".time_offset_s");
    if (!t) return std::unexpected(t.error());
    s.time_offset_s = *t;
  }
  if (j.contains("residual")) {
    const Json& res = j["residual"];
    const std::string rpath = path + ".residual";
    if (!res.is_object()) return bad(rpath, "expected an object" + got(res));
    if (res.contains("mean_abs")) {
      auto v = vector<3>(res["mean_abs"], rpath + ".mean_abs");
      if (!v) return std::unexpected(v.error());
      s.residual.mean_abs = *v;
    }
    if (res.contains("rms")) {
      auto v = vector<3>(res["rms"], rpath + ".rms");
      if (!v) return std::unexpected(v.error());
      s.residual.rms = *v;
    }
  }
  if (j.contains("samples")) {
    const Json& n = j["samples"];
    if (n.is_number_unsigned()) {
      s.samples = n.get<std::size_t>();
    } else {
      const double v = n.is_number() ? n.get<double>() : -1.0;
      if (!(v >= 0 && v <= 9007199254740992.0 && std::floor(v) == v))
        return bad(path + ".samples", "expected a non-negative integer" +
                                          (n.is_number() ? ", got " + n.dump() : got(n)));
      s.samples = static_cast<std::size_t>(v);
    }
  }
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known(kSensorFields, it.key())) s.extra[it.key()] = it.value().dump();
  // The optional terms (sensor_terms.hpp) stay in `extra` but must be well formed.
  if (auto terms = sensor_terms(s, path); !terms) {
    Error e = terms.error();
    e.file = file_;
    return std::unexpected(e);
  }

  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(s.map.M);
  const auto& sv = svd.singularValues();
  if (!(sv[0] > 0) || sv[2] <= kSingularRatio * sv[0])
    return bad(Errc::invalid_data, path,
               "matrix of sensor " + key + " is singular (singular values " + Json(sv[0]).dump() +
                   ", " + Json(sv[1]).dump() + ", " + Json(sv[2]).dump() +
                   "): raw values cannot be recovered from it");
  return s;
}

Result<std::string> CalReader::unit(const Json& j, SensorKind kind, const std::string& path) const {
  const std::string si(si_unit(kind));
  if (!j.contains("unit")) {
    notes_.push_back(path + " missing: " + si + " assumed from the sensor's kind");
    return si;
  }
  auto u = string(j["unit"], path);
  if (!u) return std::unexpected(u.error());
  // The spec's ASCII spellings, and the Unicode ones a person types.
  struct Alias {
    std::string_view text, unit;
  };
  constexpr Alias kAliases[] = {{"m/s\u00B2", "m/s^2"}, {"\u00B5T", "uT"}, {"\u03BCT", "uT"}, {"normalized", "normalised"}};
  for (const auto& a : kAliases)
    if (*u == a.text) {
      notes_.push_back(path + ": \"" + *u + "\" read as \"" + std::string(a.unit) + "\"");
      *u = a.unit;
    }
  if (kind == SensorKind::mag) {
    if (*u == "uT" || *u == "normalised") return u;
    return bad(path, "expected \"uT\" or \"normalised\" for a magnetometer, got \"" + *u + "\"");
  }
  if (*u != si)
    return bad(Errc::invalid_data, path,
               "expected \"" + si + "\" (matrix and offset map raw counts to SI), got \"" + *u + "\"");
  return u;
}

Result<void> CalReader::check_format(const Json& root) const {
  const std::string expected = std::string("expected \"") + kCalibrationFormat + "\"";
  if (!root.contains("format")) return bad("format", "missing (" + expected + ")");
  if (!root["format"].is_string()) return bad("format", expected + got(root["format"]));
  const auto tag = root["format"].get<std::string>();
  if (!tag.starts_with(kFormatPrefix))
    return bad("format", expected + ", got \"" + tag + "\" (not a calibration file?)");
  const std::string version = tag.substr(kFormatPrefix.size());
  const std::string major = version.substr(0, version.find('.'));
  if (major.empty() || major.find_first_not_of("0123456789") != std::string::npos)
    return bad("format", expected + ", got \"" + tag + "\"");
  if (major != "1")
    return bad(Errc::unsupported, "format",
               "\"" + tag + "\" is not supported (this reader reads " + kCalibrationFormat + ")");
  if (tag != kCalibrationFormat)
    notes_.push_back("format \"" + tag + "\" is newer than this reader's \"" + kCalibrationFormat +
                     "\": fields it does not know are kept and ignored");
  return {};
}

Result<Calibration> CalReader::read(std::string_view text) {
  Json root;
  try {
    root = Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& e) {
    return invalid_json(e.what(), e.byte, text, file_);
  } catch (const Json::exception& e) {  // e.g. out_of_range 406: number overflow
    return invalid_json(e.what(), file_);
  }
  if (!root.is_object()) return bad("", "expected a JSON object at the top level" + got(root));
  if (auto r = check_format(root); !r) return std::unexpected(r.error());

  Calibration c;
  if (root.contains("gravity")) {
    auto g = number(root["gravity"], "gravity");
    if (!g) return std::unexpected(g.error());
    if (*g <= 0) return bad("gravity", "expected a positive number (m/s^2)");
    c.gravity_m_s2 = *g;
  } else {
    notes_.push_back("gravity missing: 9.80665 m/s^2 (standard gravity) assumed");
  }
  if (root.contains("base_tilt_rad")) {
    auto t = vector<2>(root["base_tilt_rad"], "base_tilt_rad");
    if (!t) return std::unexpected(t.error());
    c.base_tilt_rad = *t;
  } else {
    notes_.push_back("base_tilt_rad missing: [0, 0] (a level base) assumed");
  }
  if (!root.contains("sensors")) return bad("sensors", "missing");
  const Json& sensors = root["sensors"];
  if (!sensors.is_object()) return bad("sensors", "expected an object" + got(sensors));
  for (auto it = sensors.begin(); it != sensors.end(); ++it) {
    if (it.key().empty()) return bad("sensors", "empty sensor name");
    auto s = sensor(it.key(), it.value(), "sensors." + it.key());
    if (!s) return std::unexpected(s.error());
    c.sensors.emplace(it.key(), std::move(*s));
  }
  for (auto it = root.begin(); it != root.end(); ++it)
    if (!known(kTopFields, it.key())) c.extra[it.key()] = it.value().dump();
  c.notes = std::move(notes_);
  return c;
}

// ---------------------------------------------------------------- writing

Json vec(const auto& v) {
  Json a = Json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

void merge_extra(Json& object, const std::map<std::string, std::string>& extra,
                 const std::string& where) {
  for (const auto& [key, text] : extra) {
    if (object.contains(key))
      throw std::invalid_argument("calibration: extra field \"" + key + "\" of " + where +
                                  " collides with a modelled field");
    try {
      object[key] = Json::parse(text);
    } catch (const Json::parse_error&) {
      throw std::invalid_argument("calibration: extra field \"" + key + "\" of " + where +
                                  " is not valid JSON text");
    }
  }
}

// Path of the first non-finite number, or "".
std::string first_non_finite(const Calibration& c) {
  auto check = [](const auto& m) { return m.allFinite(); };
  if (!std::isfinite(c.gravity_m_s2) || !(c.gravity_m_s2 > 0)) return "gravity";
  if (!check(c.base_tilt_rad)) return "base_tilt_rad";
  for (const auto& [key, s] : c.sensors) {
    const std::string p = "sensors." + key;
    if (!check(s.map.M)) return p + ".matrix";
    if (!check(s.map.b)) return p + ".offset";
    if (s.lever_arm_m && !check(*s.lever_arm_m)) return p + ".lever_arm_m";
    if (!std::isfinite(s.time_offset_s)) return p + ".time_offset_s";
    if (!check(s.residual.mean_abs)) return p + ".residual.mean_abs";
    if (!check(s.residual.rms)) return p + ".residual.rms";
  }
  return {};
}

Json to_json(const Calibration& c) {
  Json root = Json::object();
  root["format"] = kCalibrationFormat;
  root["gravity"] = c.gravity_m_s2;
  root["base_tilt_rad"] = vec(c.base_tilt_rad);
  Json sensors = Json::object();
  auto add = [&](const std::string& key, const SensorCalibration& s) {
    if (key.empty()) throw std::invalid_argument("calibration: empty sensor name");
    Json j = Json::object();
    j["kind"] = std::string(to_string(s.kind));
    j["unit"] = s.unit;
    j["model"] = s.model;
    Json m = Json::array();
    for (int r = 0; r < 3; ++r) m.push_back(vec(s.map.M.row(r)));
    j["matrix"] = std::move(m);
    j["offset"] = vec(s.map.b);
    if (s.lever_arm_m) j["lever_arm_m"] = vec(*s.lever_arm_m);
    j["time_offset_s"] = s.time_offset_s;
    j["residual"] = Json{{"mean_abs", vec(s.residual.mean_abs)}, {"rms", vec(s.residual.rms)}};
    j["samples"] = s.samples;
    merge_extra(j, s.extra, "sensor " + key);
    sensors[key] = std::move(j);
  };
  // The log's sensor order first, then any others (std::map: alphabetical).
  for (const auto& info : known_sensors())
    if (auto it = c.sensors.find(std::string(info.name)); it != c.sensors.end())
      add(it->first, it->second);
  for (const auto& [key, s] : c.sensors)
    if (!find_sensor(key)) add(key, s);
  root["sensors"] = std::move(sensors);
  merge_extra(root, c.extra, "the calibration");
  return root;
}

// Pretty JSON that keeps short arrays on one line ("matrix" rows, "offset"):
// a value goes on one line when it fits in kLineWidth; the top level, "sensors"
// and each sensor always open one member per line.
void pretty(const Json& j, std::string& out, std::size_t indent, std::size_t used,
            std::size_t depth) {
  const bool structured = (j.is_object() || j.is_array()) && !j.empty();
  const bool must_break = j.is_object() && depth < 3;
  // nlohmann's compact dump has no blanks after ',' and ':'; this one-line form has.
  auto one_line = [](const Json& v, auto&& self) -> std::string {
    if (v.is_array()) {
      std::string s = "[";
      for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + self(v[i], self);
      return s + "]";
    }
    if (v.is_object()) {
      std::string s = "{";
      bool first = true;
      for (auto it = v.begin(); it != v.end(); ++it) {
        s += (first ? "" : ", ") + Json(it.key()).dump() + ": " + self(it.value(), self);
        first = false;
      }
      return s + "}";
    }
    return v.dump();
  };
  if (!structured) {
    out += j.dump();
    return;
  }
  const std::string line = one_line(j, one_line);
  if (!must_break && used + line.size() <= kLineWidth) {
    out += line;
    return;
  }
  const std::string pad(indent + 2, ' ');
  out += j.is_object() ? "{\n" : "[\n";
  bool first = true;
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (!first) out += ",\n";
      first = false;
      const std::string key = Json(it.key()).dump() + ": ";
      out += pad + key;
      pretty(it.value(), out, indent + 2, pad.size() + key.size(), depth + 1);
    }
  } else {
    for (const auto& v : j) {
      if (!first) out += ",\n";
      first = false;
      out += pad;
      pretty(v, out, indent + 2, pad.size(), depth + 1);
    }
  }
  out += "\n" + std::string(indent, ' ') + (j.is_object() ? "}" : "]");
}

}  // namespace

Result<Calibration> parse_calibration(std::string_view json, std::string_view name) {
  return CalReader(name).read(json);
}

Result<Calibration> read_calibration(const std::filesystem::path& path) {
  auto text = detail::read_whole_file(path);
  if (!text) return std::unexpected(text.error());
  return parse_calibration(*text, path.string());
}

std::string format_calibration(const Calibration& c) {
  if (auto p = first_non_finite(c); !p.empty())
    throw std::invalid_argument("format_calibration: " + p + ": not a finite number" +
                                (p == "gravity" ? " > 0" : ""));
  std::string out;
  pretty(to_json(c), out, 0, 0, 0);
  out += '\n';
  return out;
}

Result<void> write_calibration(const std::filesystem::path& path, const Calibration& c) {
  if (auto p = first_non_finite(c); !p.empty())
    return fail(Errc::invalid_data, p + ": not a finite number" + (p == "gravity" ? " > 0" : ""),
                path.string());
  return detail::write_whole_file(path, format_calibration(c));
}

}  // namespace imucal
