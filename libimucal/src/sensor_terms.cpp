// The optional sensor terms (sensor_terms.hpp): evaluation and their JSON fields.

#include <imucal/sensor_terms.hpp>

#include <cmath>
#include <nlohmann/json.hpp>

namespace imucal {

namespace {

using Json = nlohmann::ordered_json;

Json vec(const Eigen::Vector3d& v) { return Json::array({v[0], v[1], v[2]}); }
Json mat(const Eigen::Matrix3d& m) { return Json::array({vec(m.row(0)), vec(m.row(1)), vec(m.row(2))}); }

struct Parser {
  std::string base;
  std::unexpected<Error> bad(const std::string& where, const std::string& what) const {
    return fail(Errc::parse_error, (base.empty() ? where : base + "." + where) + ": " + what);
  }
  Result<double> number(const Json& j, const std::string& where) const {
    if (!j.is_number() || !std::isfinite(j.get<double>())) return bad(where, "expected a finite number");
    return j.get<double>();
  }
  Result<Eigen::Vector3d> vector(const Json& j, const std::string& where) const {
    if (!j.is_array() || j.size() != 3) return bad(where, "expected an array of 3 numbers");
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) {
      auto x = number(j[static_cast<std::size_t>(i)], where + "[" + std::to_string(i) + "]");
      if (!x) return std::unexpected(x.error());
      v[i] = *x;
    }
    return v;
  }
  Result<Eigen::Matrix3d> matrix(const Json& j, const std::string& where) const {
    if (!j.is_array() || j.size() != 3) return bad(where, "expected 3 rows of 3 numbers");
    Eigen::Matrix3d m;
    for (int r = 0; r < 3; ++r) {
      auto row = vector(j[static_cast<std::size_t>(r)], where + "[" + std::to_string(r) + "]");
      if (!row) return std::unexpected(row.error());
      m.row(r) = row->transpose();
    }
    return m;
  }
};

Result<Json> parse_extra(const SensorCalibration& s, const char* key, const Parser& p) {
  try {
    return Json::parse(s.extra.at(key));
  } catch (const Json::exception&) {
    return p.bad(key, "not valid JSON");
  }
}

Json temperature_json(const TemperatureModel& t, const TemperatureModel* sd) {
  Json j = Json::object();
  j["column"] = t.column;
  j["reference_c"] = t.reference_c;
  if (std::isfinite(t.min_c) && std::isfinite(t.max_c)) j["valid_range_c"] = Json::array({t.min_c, t.max_c});
  j["terms"] = t.full_matrix ? "offset+matrix" : "offset+scale";
  j["degree"] = t.degree();
  j["smoothing_s"] = t.smoothing_s;
  Json off = Json::array(), m = Json::array();
  for (const auto& v : t.offset) off.push_back(vec(v));
  for (const auto& v : t.matrix) m.push_back(mat(v));
  j["offset"] = std::move(off);
  j["matrix"] = std::move(m);
  if (sd) {
    Json so = Json::array(), sm = Json::array();
    for (const auto& v : sd->offset) so.push_back(vec(v));
    for (const auto& v : sd->matrix) sm.push_back(mat(v));
    j["stddev"] = Json{{"offset", std::move(so)}, {"matrix", std::move(sm)}};
  }
  return j;
}

Result<TemperatureModel> parse_temperature(const Json& j, const Parser& p) {
  if (!j.is_object()) return p.bad("temperature", "expected an object");
  TemperatureModel t;
  if (j.contains("column")) {
    if (!j["column"].is_string()) return p.bad("temperature.column", "expected a string");
    t.column = j["column"].get<std::string>();
  }
  if (t.column.empty()) return p.bad("temperature.column", "missing (the log's temperature column)");
  if (!j.contains("reference_c")) return p.bad("temperature.reference_c", "missing");
  auto ref = p.number(j["reference_c"], "temperature.reference_c");
  if (!ref) return std::unexpected(ref.error());
  t.reference_c = *ref;
  if (j.contains("valid_range_c")) {
    const Json& r = j["valid_range_c"];
    if (!r.is_array() || r.size() != 2) return p.bad("temperature.valid_range_c", "expected [min, max]");
    auto lo = p.number(r[0], "temperature.valid_range_c[0]");
    auto hi = p.number(r[1], "temperature.valid_range_c[1]");
    if (!lo) return std::unexpected(lo.error());
    if (!hi) return std::unexpected(hi.error());
    if (*lo > *hi) return p.bad("temperature.valid_range_c", "min above max");
    t.min_c = *lo, t.max_c = *hi;
  }
  if (j.contains("terms")) {
    if (!j["terms"].is_string()) return p.bad("temperature.terms", "expected a string");
    const std::string terms = j["terms"].get<std::string>();
    if (terms != "offset+scale" && terms != "offset+matrix")
      return p.bad("temperature.terms", "expected \"offset+scale\" or \"offset+matrix\"");
    t.full_matrix = terms == "offset+matrix";
  }
  if (j.contains("smoothing_s")) {
    auto s = p.number(j["smoothing_s"], "temperature.smoothing_s");
    if (!s) return std::unexpected(s.error());
    if (*s < 0) return p.bad("temperature.smoothing_s", "expected >= 0");
    t.smoothing_s = *s;
  }
  const Json& off = j.contains("offset") ? j["offset"] : Json::array();
  const Json& m = j.contains("matrix") ? j["matrix"] : Json::array();
  if (!off.is_array() || off.empty() || off.size() > static_cast<std::size_t>(kMaxTemperatureDegree))
    return p.bad("temperature.offset",
                 "expected 1 to " + std::to_string(kMaxTemperatureDegree) + " coefficient vectors (one per degree)");
  if (!m.is_array() || m.size() != off.size())
    return p.bad("temperature.matrix", "expected one 3x3 matrix per degree, as many as \"offset\" has");
  for (std::size_t d = 0; d < off.size(); ++d) {
    auto v = p.vector(off[d], "temperature.offset[" + std::to_string(d) + "]");
    if (!v) return std::unexpected(v.error());
    auto mm = p.matrix(m[d], "temperature.matrix[" + std::to_string(d) + "]");
    if (!mm) return std::unexpected(mm.error());
    t.offset.push_back(*v);
    t.matrix.push_back(*mm);
  }
  return t;
}

}  // namespace

AffineModel TemperatureModel::at(const AffineModel& base, double t_c) const {
  AffineModel m = base;
  const double dt = t_c - reference_c;
  double p = 1.0;
  for (std::size_t d = 0; d < offset.size(); ++d) {
    p *= dt;
    m.M += p * matrix[d];
    m.b += p * offset[d];
  }
  return m;
}

Result<SensorTerms> sensor_terms(const SensorCalibration& s, std::string_view path) {
  const Parser p{std::string(path)};
  SensorTerms t;
  if (s.extra.contains("g_sensitivity")) {
    auto j = parse_extra(s, "g_sensitivity", p);
    if (!j) return std::unexpected(j.error());
    if (s.kind != SensorKind::gyro) return p.bad("g_sensitivity", "only gyroscopes have a g-sensitivity");
    auto m = p.matrix(*j, "g_sensitivity");
    if (!m) return std::unexpected(m.error());
    t.g_sensitivity = *m;
    if (s.extra.contains("g_sensitivity_position_m")) {
      auto jp = parse_extra(s, "g_sensitivity_position_m", p);
      if (!jp) return std::unexpected(jp.error());
      auto v = p.vector(*jp, "g_sensitivity_position_m");
      if (!v) return std::unexpected(v.error());
      t.g_sensitivity_position_m = *v;
    }
  }
  if (s.extra.contains("size_effect_m")) {
    auto j = parse_extra(s, "size_effect_m", p);
    if (!j) return std::unexpected(j.error());
    if (s.kind != SensorKind::accel) return p.bad("size_effect_m", "only accelerometers have a size effect");
    auto m = p.matrix(*j, "size_effect_m");
    if (!m) return std::unexpected(m.error());
    if (!m->row(0).isZero()) return p.bad("size_effect_m[0]", "the x axis is the reference point: expected zeros");
    t.size_effect_m = *m;
  }
  if (s.extra.contains("temperature")) {
    auto j = parse_extra(s, "temperature", p);
    if (!j) return std::unexpected(j.error());
    // Other tools may write a "temperature" field of their own (calibration-format.md
    // names it without a layout): only one with coefficients is a temperature model.
    if (!j->is_object() || (!j->contains("offset") && !j->contains("matrix"))) return t;
    auto tm = parse_temperature(*j, p);
    if (!tm) return std::unexpected(tm.error());
    t.temperature = std::move(*tm);
  }
  return t;
}

void set_sensor_terms(SensorCalibration& s, const SensorTerms& t, const SensorTerms* sd) {
  for (const char* k : {"g_sensitivity", "g_sensitivity_position_m", "size_effect_m", "temperature"}) s.extra.erase(k);
  if (t.g_sensitivity) {
    s.extra["g_sensitivity"] = mat(*t.g_sensitivity).dump();
    s.extra["g_sensitivity_position_m"] = vec(t.g_sensitivity_position_m).dump();
  }
  if (t.size_effect_m) s.extra["size_effect_m"] = mat(*t.size_effect_m).dump();
  if (t.temperature)
    s.extra["temperature"] =
        temperature_json(*t.temperature, sd && sd->temperature ? &*sd->temperature : nullptr).dump();
  if (!sd) return;
  Json stddev = Json::object();
  if (const auto it = s.extra.find("stddev"); it != s.extra.end()) {
    try {
      stddev = Json::parse(it->second);
    } catch (const Json::exception&) {
      stddev = Json::object();
    }
  }
  if (!stddev.is_object()) stddev = Json::object();
  if (sd->g_sensitivity) stddev["g_sensitivity"] = mat(*sd->g_sensitivity);
  if (sd->size_effect_m) stddev["size_effect_m"] = mat(*sd->size_effect_m);
  if (!stddev.empty()) s.extra["stddev"] = stddev.dump();
}

std::string_view default_temperature_column(std::string_view sensor) noexcept {
  if (sensor == "gyr1") return "temp_l3g4200d";
  return "temp_mpu6050";
}

std::string TermOptions::validate() const {
  if (!g_sensitivity_position_m.allFinite()) return "g_sensitivity_position_m must be finite";
  if (temperature_degree < 1 || temperature_degree > kMaxTemperatureDegree)
    return "temperature_degree must be 1 to " + std::to_string(kMaxTemperatureDegree);
  if (std::isinf(temperature_reference_c)) return "temperature_reference_c must be finite (NaN: automatic)";
  if (!(temperature_smoothing_s >= 0) || !std::isfinite(temperature_smoothing_s))
    return "temperature_smoothing_s must be >= 0";
  return {};
}

}  // namespace imucal
