#include <imucal/calibration.hpp>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <filesystem>
#include <random>

#include "temp_files.hpp"

namespace imucal {
namespace {

using ::testing::HasSubstr;

using test::temp_path;

std::string sample_text() {
  return test::read_file(std::filesystem::path(GIMBALCAL_TEST_DATA_DIR) / "sample_calibration.json");
}

bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }
template <class A, class B>
bool same_bits(const A& a, const B& b) {
  for (Eigen::Index i = 0; i < a.size(); ++i)
    if (!same_bits(a.data()[i], b.data()[i])) return false;
  return a.size() == b.size();
}

Calibration random_calibration(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Calibration c;
  c.gravity_m_s2 = 9.80665 + 1e-3 * u(rng);
  c.base_tilt_rad = {1e-3 * u(rng), 1e-3 * u(rng)};
  for (const char* name : {"gyr1", "acc2", "comp"}) {
    SensorCalibration s;
    s.kind = find_sensor(name)->kind;
    s.unit = std::string(si_unit(s.kind));
    s.model = "affine";
    // Full-precision doubles in every entry (not AffineModel::random: this test
    // is about the text, and must not depend on the model code).
    for (int i = 0; i < 9; ++i) s.map.M.data()[i] = 1.5e-5 * u(rng);
    s.map.M.diagonal() += Eigen::Vector3d::Constant(1.5e-4);
    for (int i = 0; i < 3; ++i) s.map.b[i] = 0.05 * u(rng);
    if (s.kind == SensorKind::accel) s.lever_arm_m = Eigen::Vector3d(0.04 * u(rng), 0.04 * u(rng), u(rng) / 3);
    s.time_offset_s = 1e-3 * u(rng);
    s.residual.mean_abs = Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseAbs() * 1e-3;
    s.residual.rms = s.residual.mean_abs * 1.25;
    s.samples = 15000;
    c.sensors[name] = s;
  }
  return c;
}

Error parse_err(const std::string& text) {
  auto c = parse_calibration(text, "cal.json");
  EXPECT_FALSE(c.has_value());
  return c ? Error{} : c.error();
}

// A valid one-sensor file with `field` of gyr1 replaced by `value` (JSON text).
std::string with_gyr1(const std::string& field, const std::string& value) {
  std::map<std::string, std::string> f = {
      {"kind", "\"gyro\""},
      {"unit", "\"rad/s\""},
      {"model", "\"affine\""},
      {"matrix", "[[1.5e-4, 0, 0], [0, 1.5e-4, 0], [0, 0, 1.5e-4]]"},
      {"offset", "[0.01, 0.02, 0.03]"},
      {"time_offset_s", "0.0"},
      {"residual", "{\"mean_abs\": [1, 2, 3], \"rms\": [1, 2, 3]}"},
      {"samples", "15000"}};
  if (value.empty())
    f.erase(field);
  else
    f[field] = value;
  std::string s = R"({"format": "imucal-calibration/1", "gravity": 9.80665, "base_tilt_rad": [0, 0], "sensors": {"gyr1": {)";
  bool first = true;
  for (const auto& [k, v] : f) {
    s += (first ? "\"" : ", \"") + k + "\": " + v;
    first = false;
  }
  return s + "}}}";
}

TEST(CalibrationIo, ReadsSampleFile) {
  auto c = read_calibration(std::filesystem::path(GIMBALCAL_TEST_DATA_DIR) / "sample_calibration.json");
  ASSERT_TRUE(c) << c.error().what();
  EXPECT_EQ(c->gravity_m_s2, 9.80665);
  EXPECT_EQ(c->base_tilt_rad, Eigen::Vector2d(0.0012, -0.00034));
  ASSERT_EQ(c->sensors.size(), 3u);
  const auto& acc = c->sensors.at("acc1");
  EXPECT_EQ(acc.kind, SensorKind::accel);
  EXPECT_EQ(acc.unit, "m/s^2");
  EXPECT_EQ(acc.map.M(0, 1), 0.0000081);  // row-major: [0][1]
  EXPECT_EQ(acc.map.M(1, 0), -0.0000065);
  EXPECT_EQ(acc.map.b, Eigen::Vector3d(0.0412, -0.0731, 0.118));
  ASSERT_TRUE(acc.lever_arm_m);
  EXPECT_EQ(*acc.lever_arm_m, Eigen::Vector3d(0.0123, -0.0451, 0.0087));
  EXPECT_EQ(acc.time_offset_s, 0.0021);
  EXPECT_EQ(acc.residual.rms[2], 0.0288);
  EXPECT_EQ(acc.samples, 15000u);
  EXPECT_EQ(acc.extra.at("temperature"), R"({"mean_c":31.4})");
  EXPECT_TRUE(acc.extra.contains("stddev"));
  const auto& gyr = c->sensors.at("gyr1");
  EXPECT_EQ(gyr.model, "scale_misalignment_offset");
  EXPECT_FALSE(gyr.lever_arm_m);
  EXPECT_EQ(gyr.extra.size(), 2u);
  EXPECT_EQ(c->sensors.at("comp").unit, "normalised");
  EXPECT_EQ(c->extra.at("fit"), R"({"tool":"imucal-fit","log":"spin_x_90.csv","cost":0.0123})");
}

TEST(CalibrationIo, WriterLayoutFollowsTheSpec) {
  Calibration c;
  SensorCalibration g;
  g.kind = SensorKind::gyro;
  g.unit = "rad/s";
  g.map.M = Eigen::Matrix3d::Identity() * 1.5e-4;
  g.map.M(0, 1) = 2e-6;
  g.map.b = {0.25, -0.5, 0};
  g.residual.mean_abs = {1e-3, 2e-3, 3e-3};
  g.residual.rms = {0.125, 0.25, 0.5};
  g.samples = 15000;
  g.extra["stddev"] = "[1,2,3]";
  SensorCalibration a;
  a.kind = SensorKind::accel;
  a.unit = "m/s^2";
  a.lever_arm_m = Eigen::Vector3d(0.04, 0, -0.01);
  c.sensors["gyr1"] = g;
  c.sensors["acc1"] = a;
  c.extra["zz_note"] = "\"hand-made\"";
  EXPECT_EQ(format_calibration(c),
            R"({
  "format": "imucal-calibration/1",
  "gravity": 9.80665,
  "base_tilt_rad": [0.0, 0.0],
  "sensors": {
    "acc1": {
      "kind": "accel",
      "unit": "m/s^2",
      "model": "affine",
      "matrix": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
      "offset": [0.0, 0.0, 0.0],
      "lever_arm_m": [0.04, 0.0, -0.01],
      "time_offset_s": 0.0,
      "residual": {"mean_abs": [0.0, 0.0, 0.0], "rms": [0.0, 0.0, 0.0]},
      "samples": 0
    },
    "gyr1": {
      "kind": "gyro",
      "unit": "rad/s",
      "model": "affine",
      "matrix": [[0.00015, 2e-06, 0.0], [0.0, 0.00015, 0.0], [0.0, 0.0, 0.00015]],
      "offset": [0.25, -0.5, 0.0],
      "time_offset_s": 0.0,
      "residual": {"mean_abs": [0.001, 0.002, 0.003], "rms": [0.125, 0.25, 0.5]},
      "samples": 15000,
      "stddev": [1, 2, 3]
    }
  },
  "zz_note": "hand-made"
}
)");
}

TEST(CalibrationIo, RoundTripIsBitExact) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    Calibration c = random_calibration(seed);
    c.sensors["gyr1"].extra["covariance"] = "[[1e-300,2.5],[3,4]]";
    c.extra["fit"] = R"({"cost":0.1234567890123456789})";
    const auto path = temp_path("round.json");
    ASSERT_TRUE(write_calibration(path, c));
    auto back = read_calibration(path);
    ASSERT_TRUE(back) << back.error().what();
    EXPECT_TRUE(same_bits(back->gravity_m_s2, c.gravity_m_s2));
    EXPECT_TRUE(same_bits(back->base_tilt_rad, c.base_tilt_rad));
    ASSERT_EQ(back->sensors.size(), c.sensors.size());
    for (const auto& [name, s] : c.sensors) {
      const auto& b = back->sensors.at(name);
      EXPECT_EQ(b.kind, s.kind);
      EXPECT_EQ(b.unit, s.unit);
      EXPECT_TRUE(same_bits(b.map.M, s.map.M)) << name;
      EXPECT_TRUE(same_bits(b.map.b, s.map.b)) << name;
      EXPECT_EQ(b.lever_arm_m.has_value(), s.lever_arm_m.has_value());
      if (s.lever_arm_m) {
        EXPECT_TRUE(same_bits(*b.lever_arm_m, *s.lever_arm_m));
      }
      EXPECT_TRUE(same_bits(b.time_offset_s, s.time_offset_s));
      EXPECT_TRUE(same_bits(b.residual.mean_abs, s.residual.mean_abs));
      EXPECT_TRUE(same_bits(b.residual.rms, s.residual.rms));
      EXPECT_EQ(b.samples, s.samples);
    }
    EXPECT_EQ(back->sensors.at("gyr1").extra.at("covariance"), "[[1e-300,2.5],[3,4]]");
    EXPECT_EQ(format_calibration(*back), format_calibration(c));
  }
}

TEST(CalibrationIo, ReadModifyWriteKeepsUnknownFields) {
  auto c = parse_calibration(sample_text(), "sample.json");
  ASSERT_TRUE(c) << c.error().what();
  c->sensors.at("gyr1").map.b[0] = 0.5;
  auto again = parse_calibration(format_calibration(*c), "rewritten.json");
  ASSERT_TRUE(again) << again.error().what();
  EXPECT_EQ(again->sensors.at("gyr1").map.b[0], 0.5);
  EXPECT_EQ(again->extra, c->extra);
  EXPECT_EQ(again->sensors.at("acc1").extra, c->sensors.at("acc1").extra);
  EXPECT_EQ(again->sensors.at("gyr1").extra.at("orientation_euler_rad"), "[0.0104,-0.0046,0.0078]");
}

TEST(CalibrationIo, OptionalFieldsTakeDefaults) {
  auto c = parse_calibration(
      R"({"format": "imucal-calibration/1", "sensors": {"gyr2": {"kind": "gyro",
         "matrix": [[1,0,0],[0,1,0],[0,0,1]], "offset": [0,0,0], "lever_arm_m": null}}})",
      "min.json");
  ASSERT_TRUE(c) << c.error().what();
  EXPECT_EQ(c->gravity_m_s2, 9.80665);
  const auto& s = c->sensors.at("gyr2");
  EXPECT_EQ(s.unit, "rad/s");
  EXPECT_EQ(s.model, "affine");
  EXPECT_FALSE(s.lever_arm_m);
  EXPECT_EQ(s.samples, 0u);
}

TEST(CalibrationIo, EveryDefaultAndNormalisationIsNoted) {
  auto c = parse_calibration(
      R"({"format": "imucal-calibration/1.1", "sensors": {"gyr2": {"kind": "gyro",
         "matrix": [[1,0,0],[0,1,0],[0,0,1]], "offset": [0,0,0]},
         "acc1": {"kind": "accel", "unit": "m/s²", "matrix": [[1,0,0],[0,1,0],[0,0,1]], "offset": [0,0,0]},
         "comp": {"kind": "mag", "unit": "µT", "matrix": [[1,0,0],[0,1,0],[0,0,1]], "offset": [0,0,0]}}})",
      "min.json");
  ASSERT_TRUE(c) << c.error().what();
  EXPECT_EQ(c->sensors.at("acc1").unit, "m/s^2");
  EXPECT_EQ(c->sensors.at("comp").unit, "uT");
  EXPECT_THAT(c->notes, ::testing::UnorderedElementsAre(
                            HasSubstr("\"imucal-calibration/1.1\" is newer"), HasSubstr("gravity missing: 9.80665"),
                            HasSubstr("base_tilt_rad missing: [0, 0]"),
                            HasSubstr("sensors.gyr2.unit missing: rad/s assumed"),
                            HasSubstr("sensors.acc1.unit: \"m/s²\" read as \"m/s^2\""),
                            HasSubstr("sensors.comp.unit: \"µT\" read as \"uT\"")));
  // A file as the writer writes it carries no note.
  auto full = parse_calibration(format_calibration(random_calibration(5)), "full.json");
  ASSERT_TRUE(full) << full.error().what();
  EXPECT_TRUE(full->notes.empty()) << full->notes.front();
}

TEST(CalibrationIo, UnitsOutsideTheSpecAreRefused) {
  Error e = parse_err(with_gyr1("unit", "\"deg/s\""));
  EXPECT_EQ(e.code, Errc::invalid_data);
  EXPECT_EQ(e.what(), "cal.json: sensors.gyr1.unit: expected \"rad/s\" (matrix and offset map raw counts to SI), got "
                      "\"deg/s\"");
  e = parse_err(R"({"format": "imucal-calibration/1", "sensors": {"comp": {"kind": "mag", "unit": "G",
                   "matrix": [[1,0,0],[0,1,0],[0,0,1]], "offset": [0,0,0]}}})");
  EXPECT_EQ(e.what(), "cal.json: sensors.comp.unit: expected \"uT\" or \"normalised\" for a magnetometer, got \"G\"");
}

TEST(CalibrationIo, BadMatrixElementNamesItsJsonPath) {
  const Error e = parse_err(with_gyr1("matrix", R"([[1,0,0],[0,1,0],[0,"x",1]])"));
  EXPECT_EQ(e.code, Errc::parse_error);
  EXPECT_EQ(e.what(), "cal.json: sensors.gyr1.matrix[2][1]: expected a finite number, got string");
}

TEST(CalibrationIo, ShapeErrorsNameTheField) {
  EXPECT_EQ(parse_err(with_gyr1("matrix", "[[1,0,0],[0,1,0]]")).what(),
            "cal.json: sensors.gyr1.matrix: expected 3 rows of 3 numbers, got 2 rows");
  EXPECT_EQ(parse_err(with_gyr1("matrix", "[[1,0,0],[0,1,0],[0,1]]")).what(),
            "cal.json: sensors.gyr1.matrix[2]: expected an array of 3 numbers, got 2 elements");
  EXPECT_EQ(parse_err(with_gyr1("offset", "[1,2,3,4]")).what(),
            "cal.json: sensors.gyr1.offset: expected an array of 3 numbers, got 4 elements");
  EXPECT_EQ(parse_err(with_gyr1("offset", "7")).what(),
            "cal.json: sensors.gyr1.offset: expected an array of 3 numbers, got number");
  EXPECT_EQ(parse_err(with_gyr1("lever_arm_m", "[1,2]")).what(),
            "cal.json: sensors.gyr1.lever_arm_m: expected an array of 3 numbers, got 2 elements");
  EXPECT_EQ(parse_err(with_gyr1("residual", R"({"rms": [1, null, 3]})")).what(),
            "cal.json: sensors.gyr1.residual.rms[1]: expected a finite number, got null");
  EXPECT_EQ(parse_err(with_gyr1("samples", "-3")).what(),
            "cal.json: sensors.gyr1.samples: expected a non-negative integer, got -3");
  EXPECT_EQ(parse_err(with_gyr1("samples", "1.5")).what(),
            "cal.json: sensors.gyr1.samples: expected a non-negative integer, got 1.5");
  EXPECT_EQ(parse_err(with_gyr1("time_offset_s", "\"0\"")).what(),
            "cal.json: sensors.gyr1.time_offset_s: expected a finite number, got string");
  EXPECT_EQ(parse_err(with_gyr1("unit", "3")).what(),
            "cal.json: sensors.gyr1.unit: expected a string, got number");
  EXPECT_EQ(parse_err(with_gyr1("matrix", "")).what(), "cal.json: sensors.gyr1.matrix: missing");
  EXPECT_EQ(parse_err(with_gyr1("offset", "")).what(), "cal.json: sensors.gyr1.offset: missing");
  EXPECT_EQ(parse_err(with_gyr1("kind", "")).what(), "cal.json: sensors.gyr1.kind: missing");
}

TEST(CalibrationIo, OverflowingNumberIsNotFinite) {
  const Error e = parse_err(with_gyr1("offset", "[1e999, 0, 0]"));
  EXPECT_EQ(e.code, Errc::parse_error);
  EXPECT_EQ(e.what(), "cal.json: invalid JSON: number overflow parsing '1e999'");
}

TEST(CalibrationIo, UnknownKindIsAParseError) {
  const Error e = parse_err(with_gyr1("kind", "\"baro\""));
  EXPECT_EQ(e.code, Errc::parse_error);
  EXPECT_EQ(e.what(), "cal.json: sensors.gyr1.kind: unknown sensor kind \"baro\" (expected gyro, accel or mag)");
}

TEST(CalibrationIo, KindContradictingTheSensorNameIsInvalidData) {
  const Error e = parse_err(with_gyr1("kind", "\"accel\""));
  EXPECT_EQ(e.code, Errc::invalid_data);
  EXPECT_EQ(e.what(), "cal.json: sensors.gyr1.kind: \"accel\" does not match sensor gyr1 (a gyro)");
}

TEST(CalibrationIo, SingularMatrixIsInvalidDataNamingTheSensor) {
  const Error e = parse_err(with_gyr1("matrix", "[[1.5e-4, 0, 0], [3e-4, 0, 0], [0, 0, 1.5e-4]]"));
  EXPECT_EQ(e.code, Errc::invalid_data);
  EXPECT_THAT(e.what(), HasSubstr("cal.json: sensors.gyr1: matrix of sensor gyr1 is singular"));
  // Small but well-conditioned (a gyro's scale is 1e-4 per count) is fine.
  EXPECT_TRUE(parse_calibration(with_gyr1("matrix", "[[1e-9,0,0],[0,1e-9,0],[0,0,1e-9]]"), "ok.json"));
}

TEST(CalibrationIo, FormatTagIsChecked) {
  std::string text = with_gyr1("samples", "1");
  auto with_format = [&](const std::string& tag) {
    std::string t = text;
    t.replace(t.find("\"imucal-calibration/1\""), 22, tag);
    return t;
  };
  EXPECT_TRUE(parse_calibration(with_format("\"imucal-calibration/1.3\""), "cal.json"));
  Error e = parse_err(with_format("\"imucal-calibration/2\""));
  EXPECT_EQ(e.code, Errc::unsupported);
  EXPECT_EQ(e.what(), "cal.json: format: \"imucal-calibration/2\" is not supported (this reader reads imucal-calibration/1)");
  e = parse_err(with_format("\"gimbal-log/1\""));
  EXPECT_EQ(e.code, Errc::parse_error);
  EXPECT_THAT(e.what(), HasSubstr("cal.json: format: expected \"imucal-calibration/1\", got \"gimbal-log/1\""));
  e = parse_err(with_format("1"));
  EXPECT_EQ(e.what(), "cal.json: format: expected \"imucal-calibration/1\", got number");
  e = parse_err(R"({"sensors": {}})");
  EXPECT_EQ(e.what(), "cal.json: format: missing (expected \"imucal-calibration/1\")");
}

TEST(CalibrationIo, TopLevelErrors) {
  EXPECT_EQ(parse_err("[1,2]").what(), "cal.json: expected a JSON object at the top level, got array");
  EXPECT_EQ(parse_err(R"({"format": "imucal-calibration/1"})").what(), "cal.json: sensors: missing");
  EXPECT_EQ(parse_err(R"({"format": "imucal-calibration/1", "sensors": []})").what(),
            "cal.json: sensors: expected an object, got array");
  EXPECT_EQ(parse_err(R"({"format": "imucal-calibration/1", "gravity": -9.8, "sensors": {}})").what(),
            "cal.json: gravity: expected a positive number (m/s^2)");
  EXPECT_EQ(parse_err(R"({"format": "imucal-calibration/1", "base_tilt_rad": [0], "sensors": {}})").what(),
            "cal.json: base_tilt_rad: expected an array of 2 numbers, got 1 elements");
  EXPECT_EQ(parse_err(R"({"format": "imucal-calibration/1", "sensors": {"gyr1": 3}})").what(),
            "cal.json: sensors.gyr1: expected an object, got number");
}

TEST(CalibrationIo, SyntaxErrorGivesLineAndColumn) {
  const Error e = parse_err("{\n  \"format\": \"imucal-calibration/1\",\n  \"sensors\": {,}\n}\n");
  EXPECT_EQ(e.code, Errc::parse_error);
  EXPECT_EQ(e.file, "cal.json");
  EXPECT_EQ(e.line, 3u);
  EXPECT_EQ(e.column, 15u);
  EXPECT_THAT(e.message, HasSubstr("invalid JSON"));
  EXPECT_EQ(parse_err("").code, Errc::parse_error);
}

TEST(CalibrationIo, MissingFileIsAnIoError) {
  auto c = read_calibration(temp_path("nope.json"));
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, Errc::io_error);
}

TEST(CalibrationIo, WriterRejectsValuesItCannotWrite) {
  Calibration c = random_calibration(5);
  c.sensors["gyr1"].map.M(2, 1) = std::nan("");
  auto r = write_calibration(temp_path("nan.json"), c);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::invalid_data);
  EXPECT_EQ(r.error().message, "sensors.gyr1.matrix: not a finite number");
  EXPECT_THROW(format_calibration(c), std::invalid_argument);

  c = random_calibration(5);
  c.sensors["gyr1"].extra["matrix"] = "1";  // would shadow the canonical map
  EXPECT_THROW(format_calibration(c), std::invalid_argument);
  c = random_calibration(5);
  c.extra["fit"] = "{not json";
  EXPECT_THROW(format_calibration(c), std::invalid_argument);
}

}  // namespace
}  // namespace imucal
