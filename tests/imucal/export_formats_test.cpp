#include <imucal/export_formats.hpp>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/rotation.hpp>
#include <imucal/sensor_terms.hpp>
#include <imucal/synthetic.hpp>

namespace imucal {
namespace {

using ::testing::HasSubstr;

constexpr double kTol = 1e-12;  // relative, the acceptance bound of a round trip

double rel_diff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const double scale = std::max(a.norm(), b.norm());
  return scale == 0 ? 0 : (a - b).norm() / scale;
}

Eigen::Matrix3d rotation(double ax, double ay, double az) {
  return (Eigen::AngleAxisd(ax, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(ay, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(az, Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

SensorCalibration sensor(SensorKind kind, const AffineModel& map) {
  SensorCalibration s;
  s.kind = kind;
  s.unit = std::string(si_unit(kind));
  s.map = map;
  return s;
}

// The lab IMU with general (misaligned, mounted) sensors: acc1, gyr2 (MPU-6050), comp.
Calibration general_calibration(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Calibration c;
  c.gravity_m_s2 = 9.8086;
  c.base_tilt_rad = {1.5e-3, -0.7e-3};
  auto acc = sensor(SensorKind::accel, AffineModel::random(rng, *datasheet_input_scale("acc1"), 0.03, 0.02, 0.1, 0.5));
  acc.lever_arm_m = Eigen::Vector3d(0.043, 0.035, -0.027);
  acc.time_offset_s = 2.5e-3;
  c.sensors["acc1"] = acc;
  auto gyr = sensor(SensorKind::gyro, AffineModel::random(rng, *datasheet_input_scale("gyr2"), 0.03, 0.02, 0.1, 0.3));
  gyr.time_offset_s = 2.5e-3;
  c.sensors["gyr2"] = gyr;
  c.sensors["comp"] = sensor(SensorKind::mag, AffineModel::random(rng, *datasheet_input_scale("comp"), 0.05, 0.02, 0.1, 20));
  return c;
}

bool mentions(const ExportResult& r, std::string_view what) {
  for (const auto& s : r.not_representable)
    if (s.find(what) != std::string::npos) return true;
  return false;
}

void expect_round_trip(const ExportResult& r, ExportTarget t, const ExportOptions& o = {}) {
  auto back = parse_export(r.text, t, o, "x");
  ASSERT_TRUE(back) << back.error().what() << "\n" << r.text;
  ASSERT_EQ(back->sensors.size(), r.represented.sensors.size()) << r.text;
  for (const auto& [name, s] : r.represented.sensors) {
    ASSERT_TRUE(back->sensors.contains(name)) << name;
    const auto& b = back->sensors.at(name);
    EXPECT_LE(rel_diff(b.map.M, s.map.M), kTol) << name;
    EXPECT_LE((b.map.b - s.map.b).norm(), kTol * std::max(1.0, s.map.b.norm())) << name;
    EXPECT_EQ(b.kind, s.kind) << name;
  }
}

TEST(ExportFormats, TargetNamesRoundTrip) {
  for (auto t : {ExportTarget::kalibr, ExportTarget::openvins, ExportTarget::px4, ExportTarget::ardupilot, ExportTarget::csv})
    EXPECT_EQ(parse_export_target(to_string(t)), t);
  EXPECT_FALSE(parse_export_target("rovio"));
}

TEST(ExportFormats, PolarAndLqDecompositionsReconstructTheMatrix) {
  std::mt19937_64 rng(3);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Matrix3d M = AffineModel::random(rng, 1e-3, 0.05, 0.03, 0.8, 0).M;
    const auto p = polar_decompose(M);
    EXPECT_LE(rel_diff(p.rotation * p.symmetric, M), 1e-14);
    EXPECT_LE(rel_diff(p.rotation.transpose() * p.rotation, Eigen::Matrix3d::Identity()), 1e-14);
    EXPECT_LE(rel_diff(p.symmetric, p.symmetric.transpose()), 0.0);
    const auto lq = lq_decompose(M);
    EXPECT_LE(rel_diff(lq.lower * lq.orthogonal, M), 1e-14);
    EXPECT_LE(rel_diff(lq.orthogonal * lq.orthogonal.transpose(), Eigen::Matrix3d::Identity()), 1e-14);
    EXPECT_EQ(lq.lower(0, 1), 0.0);
    EXPECT_EQ(lq.lower(0, 2), 0.0);
    EXPECT_EQ(lq.lower(1, 2), 0.0);
    EXPECT_GT(lq.lower.diagonal().minCoeff(), 0.0);
    EXPECT_NEAR(lq.orthogonal.determinant(), 1.0, 1e-14);
  }
}

TEST(ExportFormats, CsvHoldsTheFullModelExactly) {
  const Calibration c = general_calibration(1);
  auto r = export_calibration(c, ExportTarget::csv);
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->not_representable.empty());
  auto back = parse_export(r->text, ExportTarget::csv, {}, "cal.csv");
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_EQ(back->gravity_m_s2, c.gravity_m_s2);
  EXPECT_EQ(back->base_tilt_rad, c.base_tilt_rad);
  ASSERT_EQ(back->sensors.size(), c.sensors.size());
  for (const auto& [name, s] : c.sensors) {
    const auto& b = back->sensors.at(name);
    EXPECT_LE(rel_diff(b.map.M, s.map.M), kTol);
    EXPECT_LE(rel_diff(b.map.b, s.map.b), kTol);
    EXPECT_EQ(b.time_offset_s, s.time_offset_s);
    EXPECT_EQ(b.lever_arm_m.has_value(), s.lever_arm_m.has_value());
    if (s.lever_arm_m) {
      EXPECT_LE(rel_diff(*b.lever_arm_m, *s.lever_arm_m), kTol);
    }
    EXPECT_EQ(b.unit, s.unit);
    EXPECT_EQ(b.kind, s.kind);
  }
}

TEST(ExportFormats, CsvParserNamesTheBadLine) {
  auto r = parse_export("# format: imucal-calibration-csv/1\nsensor,kind\n", ExportTarget::csv, {}, "bad.csv");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::parse_error);
  EXPECT_EQ(r.error().line, 2u);
  EXPECT_FALSE(parse_export("gyr1,gyro\n", ExportTarget::csv, {}, "x"));
}

// OpenVINS and Kalibr hold both matrices exactly in the accelerometer's frame I; the
// offsets, the lever arm and the time offset are named as not representable.
TEST(ExportFormats, OpenvinsHoldsBothMatricesInTheImuFrame) {
  const Calibration c = general_calibration(2);
  auto r = export_calibration(c, ExportTarget::openvins);
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_TRUE(r->text.starts_with("%YAML:1.0\n"));
  EXPECT_THAT(r->text, HasSubstr("model: \"kalibr\""));
  EXPECT_THAT(r->text, HasSubstr("R_IMUtoACC:\n    - [1.0, 0.0, 0.0]"));
  expect_round_trip(*r, ExportTarget::openvins);
  const Eigen::Matrix3d C = r->frame_rotation.at("acc1");
  EXPECT_LE(rel_diff(C * C.transpose(), Eigen::Matrix3d::Identity()), 1e-14);
  EXPECT_EQ(r->frame_rotation.at("gyr2"), C);
  for (const char* name : {"acc1", "gyr2"})
    EXPECT_LE(rel_diff(r->represented.sensors.at(name).map.M, C * c.sensors.at(name).map.M), 1e-13) << name;
  // Ta is lower-triangular: Da = inv(Ta) too, as OpenVINS's kalibr model requires.
  auto back = parse_export(r->text, ExportTarget::openvins, {}, "x");
  ASSERT_TRUE(back);
  const Eigen::Matrix3d Da = back->sensors.at("acc1").map.M / *datasheet_input_scale("acc1");
  EXPECT_NEAR(Da(0, 1), 0, 1e-15);
  EXPECT_NEAR(Da(0, 2), 0, 1e-15);
  EXPECT_NEAR(Da(1, 2), 0, 1e-15);
  EXPECT_TRUE(mentions(*r, "acc1: offset"));
  EXPECT_TRUE(mentions(*r, "gyr2: offset"));
  EXPECT_TRUE(mentions(*r, "acc1: lever arm [43.0, 35.0, -27.0] mm"));
  EXPECT_TRUE(mentions(*r, "time offset 2.500 ms"));
  EXPECT_TRUE(mentions(*r, "no `noise` block"));
}

TEST(ExportFormats, KalibrWritesTheNoiseBlockAndScaleMisalignment) {
  Calibration c = general_calibration(4);
  c.extra["noise"] = R"({"acc1": {"unit": "m/s^2", "rate_hz": 200,
      "noise_density": {"value": [0.002, 0.003, 0.002]}, "bias_random_walk": {"value": [1e-4, 1e-4, 1e-4]}},
    "gyr2": {"unit": "rad/s", "rate_hz": 200,
      "noise_density": {"value": [1e-4, 1e-4, 1e-4]}, "bias_random_walk": {"value": [2e-6, 2e-6, 2e-6]}}})";
  auto r = export_calibration(c, ExportTarget::kalibr);
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_THAT(r->text, HasSubstr("model: scale-misalignment"));
  EXPECT_THAT(r->text, HasSubstr("update_rate: 200.0"));
  EXPECT_THAT(r->text, HasSubstr("gyroscope_noise_density: 0.0001"));
  const auto walk = r->text.find("gyroscope_random_walk: ");
  ASSERT_NE(walk, std::string::npos);
  EXPECT_NEAR(std::stod(r->text.substr(walk + 23, 24)), 2e-6, 1e-18);  // isotropic: unchanged by the rotation
  EXPECT_THAT(r->text, HasSubstr("A:\n      - [0.0, 0.0, 0.0]"));
  // The largest axis after rotating into I: between 0.003 and √(0.002² + 0.003² + 0.002²).
  const auto at = r->text.find("accelerometer_noise_density: ");
  ASSERT_NE(at, std::string::npos);
  const double density = std::stod(r->text.substr(at + 29, 24));
  EXPECT_GE(density, 0.0029);
  EXPECT_LE(density, std::sqrt(17e-6));
  EXPECT_TRUE(mentions(*r, "reduced to the largest"));
  EXPECT_FALSE(mentions(*r, "no `noise` block"));
  expect_round_trip(*r, ExportTarget::kalibr);
}

// A sensor whose matrix is a rotation times per-axis scales (no non-orthogonality):
// the autopilots hold it exactly in the sensor's own axes.
Calibration orthogonal_calibration() {
  Calibration c;
  const double ka = *datasheet_input_scale("acc1");
  const double kg = *datasheet_input_scale("gyr2");
  const double km = *datasheet_input_scale("comp");
  const Eigen::Matrix3d R = rotation(0.01, -0.02, 0.03);
  auto acc = sensor(SensorKind::accel, {R * Eigen::Vector3d(1.01, 0.98, 1.02).asDiagonal() * ka, {0.3, -0.2, 0.5}});
  c.sensors["acc1"] = acc;
  c.sensors["gyr2"] = sensor(SensorKind::gyro, {R * kg, {0.01, -0.02, 0.03}});
  // Soft iron: a general symmetric positive matrix.
  Eigen::Matrix3d S;
  S << 1.05, 0.02, -0.01, 0.02, 0.97, 0.03, -0.01, 0.03, 1.01;
  c.sensors["comp"] = sensor(SensorKind::mag, {R * S * km, {12.0, -7.5, 30.0}});
  return c;
}

TEST(ExportFormats, Px4HoldsScaledAxesAndSoftIronExactly) {
  const Calibration c = orthogonal_calibration();
  auto r = export_calibration(c, ExportTarget::px4);
  ASSERT_TRUE(r) << r.error().what();
  expect_round_trip(*r, ExportTarget::px4);
  for (const auto& [name, s] : c.sensors) {
    const Eigen::Matrix3d Ut = r->frame_rotation.at(name);
    EXPECT_LE(rel_diff(Ut, rotation(0.01, -0.02, 0.03).transpose()), 1e-12) << name;
    EXPECT_LE(rel_diff(r->represented.sensors.at(name).map.M, Ut * s.map.M), 1e-12) << name;
    EXPECT_LE(rel_diff(r->represented.sensors.at(name).map.b, Ut * s.map.b), 1e-12) << name;
  }
  EXPECT_THAT(r->text, HasSubstr("1\t1\tCAL_ACC0_XOFF\t"));
  EXPECT_THAT(r->text, HasSubstr("\tCAL_ACC0_ZSCALE\t"));
  EXPECT_THAT(r->text, HasSubstr("\tCAL_GYRO0_YOFF\t"));
  EXPECT_THAT(r->text, ::testing::Not(HasSubstr("CAL_GYRO0_XSCALE")));
  EXPECT_THAT(r->text, HasSubstr("\tCAL_MAG0_ZODIAG\t"));
  EXPECT_TRUE(mentions(*r, "acc1: mounting rotation"));
  EXPECT_FALSE(mentions(*r, "non-orthogonality"));
  EXPECT_FALSE(mentions(*r, "scale errors"));
}

TEST(ExportFormats, Px4NamesWhatItCannotHold) {
  const Calibration c = general_calibration(5);
  auto r = export_calibration(c, ExportTarget::px4);
  ASSERT_TRUE(r);
  EXPECT_TRUE(mentions(*r, "acc1: axis non-orthogonality"));
  EXPECT_TRUE(mentions(*r, "gyr2: scale errors"));
  EXPECT_TRUE(mentions(*r, "acc1: lever arm"));
  EXPECT_FALSE(mentions(*r, "comp: axis"));  // the soft-iron matrix is symmetric: held
  expect_round_trip(*r, ExportTarget::px4);
  // What PX4 computes differs from our model by exactly the named parts: its diagonal is ours.
  const auto p = polar_decompose(c.sensors.at("acc1").map.M);
  EXPECT_LE(rel_diff(r->represented.sensors.at("acc1").map.M.diagonal(), p.symmetric.diagonal()), 1e-13);
}

TEST(ExportFormats, ArduPilotCompassOffsetsAreAddedInMilligauss) {
  const Calibration c = orthogonal_calibration();
  auto ap = export_calibration(c, ExportTarget::ardupilot);
  auto px = export_calibration(c, ExportTarget::px4);
  ASSERT_TRUE(ap);
  ASSERT_TRUE(px);
  expect_round_trip(*ap, ExportTarget::ardupilot);
  for (const auto& [name, s] : px->represented.sensors) {
    EXPECT_LE(rel_diff(ap->represented.sensors.at(name).map.M, s.map.M), 1e-15) << name;
    EXPECT_LE(rel_diff(ap->represented.sensors.at(name).map.b, s.map.b), 1e-15) << name;
  }
  EXPECT_THAT(ap->text, HasSubstr("\nINS_ACCOFFS_X,"));
  EXPECT_THAT(ap->text, HasSubstr("\nINS_ACCSCAL_Z,"));
  EXPECT_THAT(ap->text, HasSubstr("\nINS_GYROFFS_Y,"));
  EXPECT_THAT(ap->text, HasSubstr("\nCOMPASS_DIA_X,"));
  EXPECT_THAT(ap->text, HasSubstr("\nCOMPASS_ODI_Z,"));
  // PX4 subtracts gauss, ArduPilot adds milligauss: OFS = −1000·OFF.
  auto value = [](const std::string& text, const std::string& key, char sep) {
    const auto at = text.find(key + sep);
    return std::stod(text.substr(at + key.size() + 1, 30));
  };
  EXPECT_NEAR(value(ap->text, "COMPASS_OFS_X", ','), -1000 * value(px->text, "CAL_MAG0_XOFF", '\t'), 1e-9);
  ExportOptions second;
  second.instance = 1;
  auto ap2 = export_calibration(c, ExportTarget::ardupilot, second);
  ASSERT_TRUE(ap2);
  EXPECT_THAT(ap2->text, HasSubstr("\nINS_ACC2OFFS_X,"));
  EXPECT_THAT(ap2->text, HasSubstr("\nINS_GYR2OFFS_X,"));
  EXPECT_THAT(ap2->text, HasSubstr("\nCOMPASS_OFS2_X,"));
  expect_round_trip(*ap2, ExportTarget::ardupilot, second);
}

TEST(ExportFormats, InputScaleOverridesTheDatasheet) {
  Calibration c;
  c.sensors["gyrX"] = sensor(SensorKind::gyro, {Eigen::Matrix3d::Identity() * 2e-3, Eigen::Vector3d::Zero()});
  auto missing = export_calibration(c, ExportTarget::px4);
  ASSERT_FALSE(missing);
  EXPECT_THAT(missing.error().message, HasSubstr("no input scale for 'gyrX'"));
  ExportOptions o;
  o.input_scale["gyrX"] = 2e-3;
  auto r = export_calibration(c, ExportTarget::px4, o);
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_FALSE(mentions(*r, "scale errors"));
  o.input_scale["gyrX"] = -1;
  EXPECT_THROW((void)export_calibration(c, ExportTarget::px4, o), std::invalid_argument);
}

// The three rows of the YAML matrix `key` at or after `from` ("      - [a, b, c]").
Eigen::Matrix3d yaml_rows(const std::string& text, const std::string& key, std::size_t from = 0) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Constant(std::nan(""));
  std::size_t at = text.find(" " + key + ":\n", from);
  if (at == std::string::npos) return m;
  at = text.find('\n', at) + 1;
  for (int r = 0; r < 3; ++r) {
    const std::size_t end = text.find('\n', at);
    const std::string line = text.substr(at, end - at);
    if (std::sscanf(line.c_str(), " - [%lf, %lf, %lf]", &m(r, 0), &m(r, 1), &m(r, 2)) != 3) return m;
    at = end + 1;
  }
  return m;
}

// The sign of the g-sensitivity, end to end. A gyro that reads +0.1 °/s too much per g
// of specific force along its own axis has the correction G = −0.1 °/s/g (the JSON's
// g_sensitivity), the table prints the datasheet's +0.1, and Kalibr's A (measured-side,
// ω_m = M·C_gyro_i·ω_i + A·C_gyro_i·a_i + b) is +0.1 °/s/g in (rad/s)/(m/s²).
TEST(ExportFormats, GSensitivitySignIsTheDatasheetsAndKalibrsA) {
  const double k = 1e-6;  // rad/s per count: 0.1 °/s is 1745 counts, rounding is 3e-5 °/s
  const double per_g = 0.1 * kDegToRad / kStandardGravity;  // 0.1 °/s/g in rad/s per m/s²
  SensorTruth gyr;
  gyr.kind = SensorKind::gyro;
  gyr.map = {Eigen::Matrix3d::Identity() * k, Eigen::Vector3d::Zero()};
  gyr.g_sensitivity = -per_g * Eigen::Matrix3d::Identity();
  // At rest and level the specific force is +g along up (e_z of S): the gyro reads
  // +0.1 °/s on z and nothing on x and y.
  std::mt19937_64 rng(1);
  const Eigen::Vector3d raw = simulate_raw(
      gyr,
      sensed_value(gyr, GimbalState<double>{}, Eigen::Vector3d::UnitZ(), kStandardGravity, Eigen::Vector3d::Zero()),
      rng);
  EXPECT_NEAR(raw.z() * k * kRadToDeg, 0.1, 1e-4);
  EXPECT_EQ(raw.x(), 0);
  EXPECT_EQ(raw.y(), 0);

  Calibration c;
  c.sensors["gyr2"] = truth_calibration(gyr, "gyr2");
  // The printed table: S = −G, +0.1 on the diagonal.
  FitSummary sum;
  sum.calibration = c;
  SensorReport& r = sum.sensors["gyr2"];
  r.terms.g_sensitivity = gyr.g_sensitivity;
  r.terms_stddev.g_sensitivity = Eigen::Matrix3d::Constant(per_g / 100);
  const std::string table = fit_table(sum);
  EXPECT_THAT(table, HasSubstr("gyr2 g-sensitivity S [deg/s/g] +-1 sigma, datasheet sign: reading = true + S*f"));
  EXPECT_THAT(table, HasSubstr("  z: +0.0000±0.0010  +0.0000±0.0010  +0.1000±0.0010\n"));

  ExportOptions o;
  o.input_scale["gyr2"] = k;
  auto e = export_calibration(c, ExportTarget::kalibr, o);
  ASSERT_TRUE(e) << e.error().what();
  const Eigen::Matrix3d A = yaml_rows(e->text, "A", e->text.find("  gyroscopes:\n"));
  EXPECT_LE((A - per_g * Eigen::Matrix3d::Identity()).norm(), 1e-12 * per_g) << e->text;
  auto v = export_calibration(c, ExportTarget::openvins, o);
  ASSERT_TRUE(v) << v.error().what();
  EXPECT_LE((yaml_rows(v->text, "Tg") - per_g * Eigen::Matrix3d::Identity()).norm(), 1e-12 * per_g) << v->text;
}

// The general case: mounted, misaligned sensors and a full G. Kalibr's forward model
// with the exported M, A and C_gyro_i reproduces the driver's reading k·y of our model
// y = M⁻¹·(ω − b − G·f), for any ω and f, up to the offset (exported as a start value).
TEST(ExportFormats, KalibrForwardModelWithAReproducesTheGyroReading) {
  Calibration c = general_calibration(7);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  SensorTerms t;
  t.g_sensitivity = Eigen::Matrix3d::NullaryExpr([&] { return 0.2 * kDegToRad / kStandardGravity * u(rng); });
  t.g_sensitivity_position_m = *c.sensors.at("acc1").lever_arm_m;
  SensorCalibration& g = c.sensors.at("gyr2");
  set_sensor_terms(g, t);
  auto e = export_calibration(c, ExportTarget::kalibr);
  ASSERT_TRUE(e) << e.error().what();
  EXPECT_FALSE(mentions(*e, "g-sensitivity"));
  const std::size_t gyro = e->text.find("  gyroscopes:\n");
  const Eigen::Matrix3d M = yaml_rows(e->text, "M", gyro), A = yaml_rows(e->text, "A", gyro),
                        C_gi = yaml_rows(e->text, "C_gyro_i", gyro);
  const Eigen::Matrix3d C = e->frame_rotation.at("gyr2");  // x_i = C·x_S
  const double k = *datasheet_input_scale("gyr2");
  for (int n = 0; n < 20; ++n) {
    const Eigen::Vector3d w = Eigen::Vector3d::NullaryExpr([&] { return 3 * u(rng); });   // rad/s
    const Eigen::Vector3d f = Eigen::Vector3d::NullaryExpr([&] { return 15 * u(rng); });  // m/s²
    const Eigen::Vector3d y = g.map.M.inverse() * (w - g.map.b - *t.g_sensitivity * f);
    const Eigen::Vector3d bias = -k * g.map.M.inverse() * g.map.b;
    const Eigen::Vector3d kalibr = M * C_gi * (C * w) + A * C_gi * (C * f) + bias;
    // The yaml holds 17 significant digits; the reading is a few rad/s.
    EXPECT_LE((kalibr - k * y).norm(), 1e-12 * (k * y).norm() + 1e-14) << n;
  }
  // A G fitted on the specific force at another point is named.
  t.g_sensitivity_position_m.setZero();
  set_sensor_terms(g, t);
  auto moved = export_calibration(c, ExportTarget::kalibr);
  ASSERT_TRUE(moved);
  EXPECT_TRUE(mentions(*moved, "gyr2: g-sensitivity was fitted on the specific force at [0.0, 0.0, 0.0] mm"));
}

TEST(ExportFormats, MirroredAxesAreRefusedForKalibr) {
  Calibration c;
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity() * 1e-3;
  M(2, 2) = -1e-3;
  c.sensors["acc1"] = sensor(SensorKind::accel, {M, Eigen::Vector3d::Zero()});
  auto r = export_calibration(c, ExportTarget::kalibr);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::unsupported);
}

}  // namespace
}  // namespace imucal
