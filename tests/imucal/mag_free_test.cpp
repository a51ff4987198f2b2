// Magnetometer without a gimbal: ellipsoid fit, coverage, accelerometer alignment
// and the foreign-table reader, on synthetic hand-waved recordings of known truth.

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <imucal/export_formats.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/mag_free.hpp>

namespace {

using imucal::fit_magnetometer_free;
using imucal::HandWavedOptions;
using imucal::MagFreeOptions;

// Heading error of a calibration over 16 known attitudes: headings every 22.5°, roll
// and pitch within ±15°; the calibrated field is tilt-compensated with the known
// attitude (w = C_WA·x) and its heading compared with the truth's (0: the field's
// horizontal part points along world x). Noise-free raw values: the calibration's
// error only (one HMC5883L sample alone has ≈ 0.2/25 rad ≈ 0.5° of noise).
double heading_rms_deg(const imucal::HandWavedRun& run, const imucal::AffineModel& map) {
  double s = 0;
  for (int k = 0; k < 16; ++k) {
    const double yaw = k * 22.5 * imucal::kDegToRad;
    const double roll = 15.0 * std::sin(0.7 * k) * imucal::kDegToRad, pitch = 15.0 * std::cos(1.3 * k) * imucal::kDegToRad;
    const Eigen::Matrix3d C = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    const Eigen::Vector3d w = C * map.apply(run.raw_at(C));
    const double e = std::atan2(w.y(), w.x());
    s += e * e;
  }
  return std::sqrt(s / 16) * imucal::kRadToDeg;
}

// The acceptance case: HMC5883L (10.9 counts/µT, 0.2 µT noise per axis,
// rounded to counts), hard iron 30 µT, symmetric soft iron up to 5 %, 2000 samples
// over 60 % of the sphere, field 50 µT with 60° dip.
TEST(MagFree, AcceptanceHandWavedHardIronHeadingAndNoWarning) {
  const HandWavedOptions ho;  // the defaults are the acceptance case
  const auto run = imucal::synthesize_hand_waved(ho);
  MagFreeOptions o;
  o.field_uT = ho.field_uT;
  auto r = fit_magnetometer_free(run.mag, {}, o);
  ASSERT_TRUE(r.has_value()) << r.error().what();
  ASSERT_TRUE(r->usable()) << r->message;
  std::printf("%s", r->full().c_str());
  EXPECT_TRUE(r->warnings.empty()) << r->warnings.front();
  EXPECT_EQ(r->calibration.unit, "uT");
  EXPECT_EQ(r->calibration.model, "ellipsoid");
  // Residual: the noise, 2.18 counts, with the rounding's 1/√12 count.
  const double noise_counts = std::hypot(ho.noise_uT * ho.gain_counts_per_uT, 1 / std::sqrt(12.0));
  EXPECT_NEAR(r->residual_rms_raw, noise_counts, 0.05 * noise_counts);
  // Hard iron: the acceptance bound 0.3 µT per axis; and within 5σ of the reported sigma.
  const Eigen::Vector3d o_true = ho.gain_counts_per_uT * run.hard_iron_uT;
  const Eigen::Vector3d err_uT = (r->hard_iron_raw - o_true) / ho.gain_counts_per_uT;
  std::printf("hard iron error (%.4f, %.4f, %.4f) uT, sigma (%.4f, %.4f, %.4f) uT\n", err_uT.x(), err_uT.y(),
              err_uT.z(), r->hard_iron_raw_stddev.x() / ho.gain_counts_per_uT,
              r->hard_iron_raw_stddev.y() / ho.gain_counts_per_uT, r->hard_iron_raw_stddev.z() / ho.gain_counts_per_uT);
  EXPECT_LT(err_uT.cwiseAbs().maxCoeff(), 0.3);
  for (int i = 0; i < 3; ++i) EXPECT_LT(std::abs(r->hard_iron_raw[i] - o_true[i]), 5 * r->hard_iron_raw_stddev[i]);
  // Soft iron: truth M = (gain·S)⁻¹ (symmetric), to ≈ 1e-3 relative.
  const Eigen::Matrix3d M_true = (ho.gain_counts_per_uT * run.soft_iron).inverse();
  EXPECT_LT((r->soft_iron - M_true).cwiseAbs().maxCoeff() / M_true.norm(), 2e-3);
  const double heading = heading_rms_deg(run, r->calibration.map);
  std::printf("heading error rms over 16 poses %.3f deg\n", heading);
  EXPECT_LT(heading, 0.5);
  // Uncalibrated (the driver's scale only) the heading is far off: the test can fail.
  imucal::AffineModel raw_only;
  raw_only.M = Eigen::Matrix3d::Identity() / ho.gain_counts_per_uT;
  raw_only.b.setZero();
  EXPECT_GT(heading_rms_deg(run, raw_only), 10.0);
  EXPECT_GE(r->coverage.fraction, 0.6);  // the cap, and its rim's partly hit cells
  EXPECT_LT(r->coverage.fraction, 0.8);
}

TEST(MagFree, WarnsAt20PercentCoverageAndNamesTheMissingDirections) {
  HandWavedOptions ho;
  ho.coverage = 0.2;
  const auto run = imucal::synthesize_hand_waved(ho);
  MagFreeOptions o;
  o.field_uT = ho.field_uT;
  auto r = fit_magnetometer_free(run.mag, {}, o);
  ASSERT_TRUE(r.has_value()) << r.error().what();
  // The cells on the cap's rim are partly hit and count: 0.2 plus the rim's ≈ 8 cells.
  EXPECT_GE(r->coverage.fraction, 0.2);
  EXPECT_LE(r->coverage.fraction, 0.35);
  ASSERT_EQ(r->warnings.size(), 1u);
  EXPECT_NE(r->warnings[0].find("of the sphere"), std::string::npos) << r->warnings[0];
  // The cap is around (0.3, −0.5, 0.8): the opposite directions are missing.
  ASSERT_FALSE(r->coverage.missing.empty());
  for (const char* d : {"-z", "+y", "-x"})
    EXPECT_NE(std::find(r->coverage.missing.begin(), r->coverage.missing.end(), d), r->coverage.missing.end()) << d;
  EXPECT_NE(r->warnings[0].find("-z"), std::string::npos);
}

TEST(MagFree, NormalisedWithoutAFieldStrength) {
  const HandWavedOptions ho;
  const auto run = imucal::synthesize_hand_waved(ho);
  auto r = fit_magnetometer_free(run.mag);
  ASSERT_TRUE(r && r->usable());
  EXPECT_EQ(r->calibration.unit, "normalised");
  const Eigen::Matrix3d M_true = (ho.gain_counts_per_uT * run.soft_iron).inverse() / ho.field_uT;
  EXPECT_LT((r->soft_iron - M_true).cwiseAbs().maxCoeff() / M_true.norm(), 2e-3);
  EXPECT_LT(heading_rms_deg(run, r->calibration.map), 0.5);
}

// With the magnetometer turned 10° against the accelerometer: without accelerometer
// samples the heading is off by up to the mounting; with them R and the dip follow.
TEST(MagFree, AccelerometerFixesTheMountingAndTheDip) {
  HandWavedOptions ho;
  ho.mag_to_accel_deg = 10;
  ho.seed = 7;
  const auto run = imucal::synthesize_hand_waved(ho);
  MagFreeOptions o;
  o.field_uT = ho.field_uT;
  auto plain = fit_magnetometer_free(run.mag, {}, o);
  ASSERT_TRUE(plain && plain->usable());
  EXPECT_FALSE(plain->aligned);
  EXPECT_GT(heading_rms_deg(run, plain->calibration.map), 2.0);
  auto r = fit_magnetometer_free(run.mag, run.accel, o);
  ASSERT_TRUE(r && r->usable()) << (r ? r->message : r.error().what());
  std::printf("%s", r->full().c_str());
  ASSERT_TRUE(r->aligned);
  const double angle_err = Eigen::AngleAxisd(r->mag_to_accel * run.mag_to_accel.transpose()).angle() * imucal::kRadToDeg;
  std::printf("rotation error %.4f deg, dip error %.4f deg\n", angle_err, r->dip_rad * imucal::kRadToDeg - ho.dip_deg);
  // Noise 0.2/50 rad per sample in the angle and 0.01/9.8 in â: ≈ 0.005 rad/√2000 ≈ 0.006°.
  EXPECT_LT(angle_err, 0.1);
  EXPECT_NEAR(r->dip_rad * imucal::kRadToDeg, ho.dip_deg, 0.05);
  EXPECT_LT(std::abs(r->dip_rad * imucal::kRadToDeg - ho.dip_deg), 5 * r->dip_stddev_rad * imucal::kRadToDeg + 1e-3);
  EXPECT_LT(heading_rms_deg(run, r->calibration.map), 0.5);
  EXPECT_TRUE(r->warnings.empty()) << r->warnings.front();
}

TEST(MagFree, SphereCoverageCellsAndMissingAxes) {
  std::vector<Eigen::Vector3d> d;
  const auto run = imucal::synthesize_hand_waved({.samples = 20000, .coverage = 1.0});
  // The truth's field directions in the sensor's axes (the raw values are off-centre).
  for (const auto& C : run.attitude) d.push_back(C.transpose() * run.field_world_uT);
  auto c = imucal::sphere_coverage(d);
  EXPECT_EQ(c.cells, 100);
  EXPECT_EQ(c.hit, 100);
  EXPECT_TRUE(c.missing.empty());
  std::vector<Eigen::Vector3d> top;
  for (const auto& v : d)
    if (v.z() > 0) top.push_back(v);
  c = imucal::sphere_coverage(top);
  EXPECT_EQ(c.hit, 50);  // z bands are equal-area: half the bands
  ASSERT_EQ(c.missing.size(), 1u);
  EXPECT_EQ(c.missing[0], "-z");
}

TEST(MagFree, TooFewOrConstantSamplesAreInvalidData) {
  std::vector<Eigen::Vector3d> few(49, Eigen::Vector3d(1, 2, 3));
  auto r = fit_magnetometer_free(few);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, imucal::Errc::invalid_data);
  EXPECT_NE(std::string(r.error().what()).find("too few magnetometer samples (49, need 50)"), std::string::npos);
  std::vector<Eigen::Vector3d> same(500, Eigen::Vector3d(1, 2, 3));
  r = fit_magnetometer_free(same);
  ASSERT_FALSE(r);
  EXPECT_NE(std::string(r.error().what()).find("do not vary"), std::string::npos);
}

TEST(MagTable, HeaderByNameWithUnitsNanRowsAndRepeats) {
  const std::string text =
      "# a foreign logger\n"
      "time_ms,Mag X (uT),Mag Y (uT),Mag Z (uT),acc_x,acc_y,acc_z\n"
      "1,10.5,-3,40,0,0,9.8\n"
      "2,10.5,-3,40,0,0,9.8\n"  // repeated sample
      "2,nan,1,2,0,0,9.8\n"     // NaN row
      "3,11,,2,0,0,9.8\n"       // empty field
      "2.5,12,1,2,0,0.1,9.8\n"  // time goes back
      "4,-4096,1,2,0,0,9.8\n";  // HMC5883L overflow
  auto t = imucal::parse_mag_table(text, "f.csv");
  ASSERT_TRUE(t) << t.error().what();
  EXPECT_EQ(t->rows, 6u);
  EXPECT_EQ(t->mag.size(), 2u);
  EXPECT_EQ(t->accel.size(), 2u);
  EXPECT_EQ(t->missing, 2u);
  EXPECT_EQ(t->repeated, 1u);
  EXPECT_EQ(t->overflow, 1u);
  EXPECT_EQ(t->unit_hint, "uT");
  EXPECT_EQ(t->mag[1], Eigen::Vector3d(12, 1, 2));
  EXPECT_EQ(t->t_s.size(), 2u);
}

TEST(MagTable, NoHeaderByColumnCountAndExplicitColumns) {
  auto t = imucal::parse_mag_table("0.0 1 2 3\n0.1 2 3 4\n", "x.txt");
  ASSERT_TRUE(t) << t.error().what();
  EXPECT_EQ(t->mag[1], Eigen::Vector3d(2, 3, 4));
  EXPECT_TRUE(t->accel.empty());
  t = imucal::parse_mag_table("1;2;3\n4;5;6\n", "x.txt");
  ASSERT_TRUE(t);
  EXPECT_EQ(t->mag[0], Eigen::Vector3d(1, 2, 3));
  EXPECT_TRUE(t->t_s.empty());
  t = imucal::parse_mag_table("9,1,2,3,4,5\n", "x.txt", {{-1, 3, 4, 5}});
  ASSERT_TRUE(t);
  EXPECT_EQ(t->mag[0], Eigen::Vector3d(3, 4, 5));
  auto bad = imucal::parse_mag_table("1,2,3,4,5\n", "x.txt");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, imucal::Errc::invalid_data);
  EXPECT_NE(std::string(bad.error().what()).find("5 columns and no header"), std::string::npos);
  bad = imucal::parse_mag_table("mx,my,mz\n1,2,3\n1,x,3\n", "x.txt");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, imucal::Errc::parse_error);
  EXPECT_NE(std::string(bad.error().what()).find("line 3"), std::string::npos);
  bad = imucal::parse_mag_table("ax,ay,az\n1,2,3\n", "x.txt");
  ASSERT_FALSE(bad);
  EXPECT_NE(std::string(bad.error().what()).find("no magnetometer columns"), std::string::npos);
}

// A run log's own columns: comp_*, acc1_*, and imu_data_index for repeats.
TEST(MagTable, RunLogColumnsAndImuDataIndex) {
  const std::string text =
      "# format: gimbal-log/1\n"
      "t,x_angle_meas,imu_data_index,acc1_x,acc1_y,acc1_z,comp_x,comp_y,comp_z\n"
      "0.000,1,7,0,0,8192,100,200,300\n"
      "0.004,1,7,0,0,8192,100,200,300\n"
      "0.008,1,8,0,0,8192,100,200,300\n";  // new index, same values: kept
  auto t = imucal::parse_mag_table(text, "run.csv");
  ASSERT_TRUE(t) << t.error().what();
  EXPECT_EQ(t->mag.size(), 2u);
  EXPECT_EQ(t->repeated, 1u);
  EXPECT_EQ(t->accel.size(), 2u);
  EXPECT_EQ(t->accel[0], Eigen::Vector3d(0, 0, 8192));
}

}  // namespace

// ---------------------------------------------------------------------------------
// The free result in the autopilots' files, read back the way the autopilot computes
// (docs/exports.md): PX4 x = S·(u − OFF), u in gauss; ArduPilot x = S·(u + OFS), u in
// milligauss; u = k·raw with the driver's k = 1/10.9 µT per count.
namespace {

double param(const std::string& text, const std::string& key, char sep) {
  const auto at = text.find("\t" + key + sep) != std::string::npos ? text.find("\t" + key + sep) + 1
                                                                     : text.find("\n" + key + sep) + 1;
  EXPECT_NE(at, 0u) << key;
  return at == 0 ? std::nan("") : std::stod(text.substr(at + key.size() + 1, 40));
}

// The autopilot's field in µT for a raw sample, from the parameter text.
Eigen::Vector3d autopilot_field_uT(const std::string& text, bool px4, const Eigen::Vector3d& raw) {
  const auto p = [&](const std::string& px4_field, const std::string& ap_field, char axis) {
    return px4 ? param(text, std::string("CAL_MAG0_") + axis + px4_field, '\t')
               : param(text, "COMPASS_" + ap_field + "_" + std::string(1, axis), ',');
  };
  Eigen::Matrix3d S;
  S << p("SCALE", "DIA", 'X'), p("ODIAG", "ODI", 'X'), p("ODIAG", "ODI", 'Y'), p("ODIAG", "ODI", 'X'),
      p("SCALE", "DIA", 'Y'), p("ODIAG", "ODI", 'Z'), p("ODIAG", "ODI", 'Y'), p("ODIAG", "ODI", 'Z'),
      p("SCALE", "DIA", 'Z');
  const Eigen::Vector3d off(p("OFF", "OFS", 'X'), p("OFF", "OFS", 'Y'), p("OFF", "OFS", 'Z'));
  const Eigen::Vector3d u_uT = raw / 10.9;
  return px4 ? Eigen::Vector3d(100.0 * S * (u_uT / 100.0 - off)) : Eigen::Vector3d(0.1 * S * (u_uT / 0.1 + off));
}

}  // namespace

TEST(MagFreeExport, Px4AndArduPilotComputeTheFreeCalibration) {
  const HandWavedOptions ho;
  const auto run = imucal::synthesize_hand_waved(ho);
  MagFreeOptions o;
  o.field_uT = ho.field_uT;
  auto r = fit_magnetometer_free(run.mag, {}, o);
  ASSERT_TRUE(r && r->usable());
  imucal::Calibration c;
  c.sensors["comp"] = r->calibration;
  for (auto t : {imucal::ExportTarget::px4, imucal::ExportTarget::ardupilot}) {
    auto e = imucal::export_calibration(c, t);
    ASSERT_TRUE(e) << e.error().what();
    EXPECT_TRUE(e->not_representable.empty()) << e->not_representable.front();  // symmetric M: all held
    for (std::size_t i = 0; i < run.mag.size(); i += 97) {
      const Eigen::Vector3d want = r->calibration.map.apply(run.mag[i]);
      const Eigen::Vector3d got = autopilot_field_uT(e->text, t == imucal::ExportTarget::px4, run.mag[i]);
      EXPECT_LT((got - want).norm(), 1e-9 * want.norm()) << to_string(t) << " sample " << i;
    }
  }
  // ArduPilot adds its offsets: COMPASS_OFS = −(hard iron) in mG = −o·k/0.1.
  auto ap = imucal::export_calibration(c, imucal::ExportTarget::ardupilot);
  ASSERT_TRUE(ap);
  EXPECT_NEAR(param(ap->text, "COMPASS_OFS_X", ','), -r->hard_iron_raw.x() / 10.9 / 0.1, 1e-9);
}

// Normalised (no field strength): the autopilot gets S with det 1 (its driver's scale,
// |x| ≈ the field in µT, as its field-strength checks expect) and the same offsets.
TEST(MagFreeExport, NormalisedIsWrittenWithDeterminantOne) {
  const HandWavedOptions ho;
  const auto run = imucal::synthesize_hand_waved(ho);
  auto r = fit_magnetometer_free(run.mag);
  ASSERT_TRUE(r && r->usable());
  imucal::Calibration c;
  c.sensors["comp"] = r->calibration;
  auto e = imucal::export_calibration(c, imucal::ExportTarget::ardupilot);
  ASSERT_TRUE(e) << e.error().what();
  ASSERT_EQ(e->not_representable.size(), 1u);
  EXPECT_NE(e->not_representable[0].find("scaled to determinant 1"), std::string::npos);
  EXPECT_NEAR(param(e->text, "COMPASS_OFS_X", ','), -r->hard_iron_raw.x() / 10.9 / 0.1, 1e-9);
  for (char axis : {'X', 'Y', 'Z'}) EXPECT_NEAR(param(e->text, std::string("COMPASS_DIA_") + axis, ','), 1.0, 0.1);
  // The field the autopilot sees has the truth's strength to the soft iron's ≈ 5 %.
  const Eigen::Vector3d x = autopilot_field_uT(e->text, false, run.mag[0]);
  EXPECT_NEAR(x.norm(), ho.field_uT, 0.1 * ho.field_uT);
  EXPECT_EQ(e->represented.sensors.at("comp").unit, "uT");
}

// With the accelerometer's rotation: the autopilot holds S and the hard iron; the
// rotation is the board orientation's and is named.
TEST(MagFreeExport, AlignedResultNamesTheMountingRotation) {
  HandWavedOptions ho;
  ho.mag_to_accel_deg = 10;
  const auto run = imucal::synthesize_hand_waved(ho);
  MagFreeOptions o;
  o.field_uT = ho.field_uT;
  auto r = fit_magnetometer_free(run.mag, run.accel, o);
  ASSERT_TRUE(r && r->aligned);
  imucal::Calibration c;
  c.sensors["comp"] = r->calibration;
  auto e = imucal::export_calibration(c, imucal::ExportTarget::px4);
  ASSERT_TRUE(e);
  ASSERT_EQ(e->not_representable.size(), 1u);
  EXPECT_NE(e->not_representable[0].find("comp: mounting rotation 10.0"), std::string::npos) << e->not_representable[0];
  // In the sensor's own axes the autopilot computes S·(raw − o): the symmetric part.
  const Eigen::Vector3d got = autopilot_field_uT(e->text, true, run.mag[5]);
  const Eigen::Vector3d want = r->soft_iron * (run.mag[5] - r->hard_iron_raw);
  EXPECT_LT((got - want).norm(), 1e-9 * want.norm());
}

// A mirrored magnetometer (y wired the other way round) fits as well: with P the
// mirror, the rotation −R·P maps it onto the accelerometer with the dip's sign and
// the field reversed. Only the hemisphere tells; the warning says so.
TEST(MagFree, MirroredMagnetometerShowsAsAReversedDip) {
  const auto run = imucal::synthesize_hand_waved({});
  std::vector<Eigen::Vector3d> mirrored = run.mag;
  for (auto& y : mirrored) y.y() = -y.y();
  MagFreeOptions o;
  o.field_uT = 50;
  auto r = fit_magnetometer_free(mirrored, run.accel, o);
  ASSERT_TRUE(r && r->usable());
  EXPECT_NEAR(r->dip_rad * imucal::kRadToDeg, -60.0, 0.05);
  EXPECT_LT(r->dip_residual_rms_rad * imucal::kRadToDeg, 0.2);  // a good fit: no residual to see it by
  ASSERT_EQ(r->warnings.size(), 1u);
  EXPECT_NE(r->warnings[0].find("the field points up (dip -60.0"), std::string::npos) << r->warnings[0];
  // The calibrated field is the true one reversed: heading 180° off.
  const Eigen::Matrix3d C = run.attitude[3];
  const Eigen::Vector3d x = r->calibration.map.apply(mirrored[3]);
  const Eigen::Vector3d h = C.transpose() * run.field_world_uT;
  EXPECT_GT(std::acos(x.normalized().dot(h.normalized())) * imucal::kRadToDeg, 179.0);
}

// Waved too briskly: 1.5 m/s² across gravity (|a| within 1.2 % of g, so kept) tilts
// the measured "up" by ≈ 9°: the angle residual is far above a still sensor's 0.12°.
TEST(MagFree, MotionInTheAccelerometerIsWarnedAboutThroughTheAngleResidual) {
  auto run = imucal::synthesize_hand_waved({});
  for (std::size_t i = 0; i < run.accel.size(); ++i) {
    const Eigen::Vector3d g = run.accel[i];
    const Eigen::Vector3d across = g.cross(Eigen::Vector3d(std::cos(0.37 * i), std::sin(0.37 * i), 0.3)).normalized();
    run.accel[i] = g + 1.5 * across;
  }
  MagFreeOptions o;
  o.field_uT = 50;
  auto r = fit_magnetometer_free(run.mag, run.accel, o);
  ASSERT_TRUE(r && r->usable() && r->aligned);
  EXPECT_GT(r->dip_residual_rms_rad * imucal::kRadToDeg, 2.0);
  ASSERT_FALSE(r->warnings.empty());
  EXPECT_NE(r->warnings[0].find("the angle between gravity and the field varies by"), std::string::npos)
      << r->warnings[0];
}

// Turned about one axis only: a circle of samples, the ellipsoid undetermined along its normal.
TEST(MagFree, SamplesInAPlaneAreRefused) {
  std::vector<Eigen::Vector3d> circle;
  for (int i = 0; i < 500; ++i) {
    const double a = 0.05 * i;
    circle.emplace_back(300 + 500 * std::cos(a), 100 + 500 * std::sin(a), 20 + ((i * 7) % 5 - 2));  // ±2 counts
  }
  auto r = fit_magnetometer_free(circle);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, imucal::Errc::invalid_data);
  EXPECT_NE(std::string(r.error().what()).find("the samples lie in a plane or on a line"), std::string::npos)
      << r.error().what();
}
