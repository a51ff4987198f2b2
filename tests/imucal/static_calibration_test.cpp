// Static multi-position calibration: the real Xsens recording from imu_tk against
// that tool's published figures, and synthetic poses of known truth.

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>
#include <imucal/static_calibration.hpp>

namespace {

namespace fs = std::filesystem;
using imucal::calibrate_static;
using imucal::ImuSeries;
using imucal::StaticCalibrationOptions;

const fs::path kXsensDir = fs::path(GIMBALCAL_SHARED_DATA_DIR) / "imu_tk-xsens";
constexpr std::uintmax_t kXsensFileBytes = 3326375;  // SHA256SUMS pins the content; size is the cheap check
constexpr std::size_t kXsensRows = 51175;

// imu_tk's result on this recording (the data folder's README), in its own model
// X' = T·K·(X − b), T upper unit-triangular for the accelerometer.
constexpr double kImuTkGravity = 9.81744;
constexpr double kImuTkAccelScale = 0.00241;  // (m/s²)/count, 3 significant digits
constexpr double kImuTkGyroScale = 0.000209;  // (rad/s)/count
const Eigen::Vector3d kImuTkAccelBias(33124, 33275, 32364);
// Acceptance: scale within 0.5 % (the README's figures have 3 digits: ±0.2 %),
// misalignment within 1 mrad of imu_tk's (T's off-diagonal; imu_tk's own spread).
constexpr double kScaleTolRel = 0.005;
constexpr double kMisalignTolRad = 1e-3;
// Bias: imu_tk's value to ±0.5 % of the raw reading of 1 g (≈ 4070 counts).
constexpr double kBiasTolCounts = 20.0;

class XsensRecording : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path acc = kXsensDir / "xsens_acc.mat", gyr = kXsensDir / "xsens_gyro.mat";
    if (!fs::exists(acc) || !fs::exists(gyr))
      GTEST_SKIP() << "no imu_tk Xsens recording in " << kXsensDir
                   << " (set GIMBALCAL_SHARED_DATA_DIR to the shared data folder)";
    ASSERT_EQ(fs::file_size(acc), kXsensFileBytes);
    ASSERT_EQ(fs::file_size(gyr), kXsensFileBytes);
    auto s = imucal::read_imu_tables(acc, gyr);
    ASSERT_TRUE(s.has_value()) << s.error().what();
    series_ = std::move(*s);
    ASSERT_EQ(series_.size(), kXsensRows);
  }
  ImuSeries series_;
};

// imu_tk's published figures are one scale per sensor ("≈ 0.00241") and the
// accelerometer bias; it publishes no misalignment. So: the bias per axis (a tight
// check that the same solution was found), the mean scale and every axis's scale
// within 0.5 % (accelerometer: its README figure is a rounded value for all three
// axes, ours spread ±0.4 %, so each axis within 1 %), and the misalignment within
// 1 mrad of imu_tk's own estimator (its 100 central samples per pose as residuals).
TEST_F(XsensRecording, MatchesImuTkScaleBiasAndMisalignment) {
  StaticCalibrationOptions o;
  o.gravity_m_s2 = kImuTkGravity;
  auto r = calibrate_static(series_, o);
  ASSERT_TRUE(r.has_value()) << r.error().what();
  const auto& s = r->summary;
  ASSERT_TRUE(s.usable()) << s.brief();
  std::printf("%s\n", s.full().c_str());
  // 38 static intervals including the first (README).
  EXPECT_EQ(s.poses.size(), 38u);
  // Residuals first: hand-held poses of a good MEMS unit fit |g| to a few mm/s²,
  // and the integrated gyro the gravity direction to about a centiradian.
  EXPECT_LT(s.accel_rms_m_s2, 0.003);
  EXPECT_LT(s.gyro_rms_rad, 0.015);

  const auto acc = imucal::triad_form(r->calibration.sensors.at("acc1").map);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(acc.bias_counts[i], kImuTkAccelBias[i], kBiasTolCounts) << "accel axis " << i;
    EXPECT_NEAR(acc.scale[i] / kImuTkAccelScale, 1.0, 2 * kScaleTolRel) << "accel axis " << i;
  }
  EXPECT_NEAR(acc.scale.mean() / kImuTkAccelScale, 1.0, kScaleTolRel);
  // Upper unit-triangular by construction.
  EXPECT_EQ(acc.T(1, 0), 0.0);
  EXPECT_EQ(acc.T(2, 0), 0.0);
  EXPECT_EQ(acc.T(2, 1), 0.0);
  const auto gyr = imucal::triad_form(r->calibration.sensors.at("gyr1").map);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(gyr.scale[i] / kImuTkGyroScale, 1.0, kScaleTolRel) << "gyro axis " << i;

  StaticCalibrationOptions imu_tk = o;
  imu_tk.samples_per_pose = 100;
  auto q = calibrate_static(series_, imu_tk);
  ASSERT_TRUE(q.has_value() && q->summary.usable());
  const auto acc_q = imucal::triad_form(q->calibration.sensors.at("acc1").map);
  const auto gyr_q = imucal::triad_form(q->calibration.sensors.at("gyr1").map);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(acc.T(i, j), acc_q.T(i, j), kMisalignTolRad) << "accel T(" << i << "," << j << ")";
      EXPECT_NEAR(gyr.T(i, j), gyr_q.T(i, j), kMisalignTolRad) << "gyro T(" << i << "," << j << ")";
    }
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(acc.scale[i] / acc_q.scale[i], 1.0, kScaleTolRel / 10);
    EXPECT_NEAR(gyr.scale[i] / gyr_q.scale[i], 1.0, kScaleTolRel);
  }
}

TEST_F(XsensRecording, EstimatedGyroBiasAgreesWithTheRestMean) {
  StaticCalibrationOptions o;
  o.gravity_m_s2 = kImuTkGravity;
  auto rest = calibrate_static(series_, o);
  o.gyro_bias = imucal::GyroBias::estimate;
  auto est = calibrate_static(series_, o);
  ASSERT_TRUE(rest && est && rest->summary.usable() && est->summary.usable());
  // Estimating 3 more unknowns can only lower the cost.
  EXPECT_LE(est->summary.gyro_rms_rad, rest->summary.gyro_rms_rad * (1 + 1e-9));
  const auto b_rest = imucal::triad_form(rest->calibration.sensors.at("gyr1").map).bias_counts;
  const auto b_est = imucal::triad_form(est->calibration.sensors.at("gyr1").map).bias_counts;
  // The rest mean is good to its noise/√n ≪ 1 count. From the motion: 37 segments
  // of ≈ 3 s with ≈ 9 mrad direction residuals resolve the bias to ≈ 0.5 mrad/s
  // (2.4 counts) each axis, 1σ; the bound is 4σ (the bias may also drift after the rest).
  EXPECT_LT((b_rest - b_est).cwiseAbs().maxCoeff(), 10.0) << (b_rest - b_est).transpose();
  std::printf("gyro direction rms: rest bias %.3f mrad, estimated bias %.3f mrad\n", 1e3 * rest->summary.gyro_rms_rad,
              1e3 * est->summary.gyro_rms_rad);
}

// ---------------------------------------------------------------- synthetic sessions

// An MPU-6050 placed by hand: ±2 g (16384 LSB/g), ±250 °/s (131 LSB/(°/s)), 100 Hz,
// noise of its datasheet (accelerometer 400 µg/√Hz, gyroscope 0.005 °/s/√Hz over a
// 44 Hz bandwidth: ≈ 43 and ≈ 4.4 LSB rms), readings rounded to whole counts.
struct Mpu6050Session {
  static constexpr double kRateHz = 100;
  static constexpr double kG = 9.80665;
  Eigen::Matrix3d accel_T, gyro_M;  // true calibrated = T·K·(raw − b) / M·(raw − b)
  Eigen::Vector3d accel_scale, accel_bias, gyro_bias;
};

// `rest_s` at rest (gravity along +z), then one pose per direction in `poses` (each
// turned ≈ 1° off by hand), held 4 s, with 2.5 s smooth turns between them.
ImuSeries mpu6050_session(const Mpu6050Session& truth, double rest_s, const std::vector<Eigen::Vector3d>& poses,
                          unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> unit(0, 1);
  const double accel_noise = 43, gyro_noise = 4.4, dt = 1 / Mpu6050Session::kRateHz;
  const Eigen::Matrix3d accel_raw_from_si =
      (truth.accel_T * truth.accel_scale.asDiagonal()).inverse();  // raw = A⁻¹·f + b
  const Eigen::Matrix3d gyro_raw_from_si = truth.gyro_M.inverse();
  ImuSeries s;
  double t = 0;
  const auto sample = [&](const Eigen::Vector3d& f_s, const Eigen::Vector3d& omega_s) {
    Eigen::Vector3d a = accel_raw_from_si * f_s + truth.accel_bias, g = gyro_raw_from_si * omega_s + truth.gyro_bias;
    for (int i = 0; i < 3; ++i) {
      a[i] = std::round(a[i] + accel_noise * unit(rng));
      g[i] = std::round(g[i] + gyro_noise * unit(rng));
    }
    s.t_s.push_back(t);
    s.accel_counts.push_back(a);
    s.gyro_counts.push_back(g);
    t += dt;
  };
  // Specific force at rest is +g up; in the sensor frame along the pose's direction.
  Eigen::Vector3d f = Eigen::Vector3d::UnitZ() * Mpu6050Session::kG;
  for (int i = 0; i < static_cast<int>(rest_s / dt); ++i) sample(f, Eigen::Vector3d::Zero());
  for (Eigen::Vector3d target : poses) {
    const Eigen::Vector3d tilt(unit(rng), unit(rng), unit(rng));
    target = (Eigen::AngleAxisd(0.017, tilt.normalized()) * target.normalized()) * Mpu6050Session::kG;
    // Turn about u = f × target by θ: f_s(t) = Rot(u, φ(t))·f, body rate ω = −u·φ̇
    // (ḟ_s = −ω × f_s for a fixed specific force in the world).
    Eigen::Vector3d u = f.cross(target);
    const double theta = std::atan2(u.norm(), f.dot(target));
    u = u.norm() > 1e-9 ? Eigen::Vector3d(u.normalized()) : Eigen::Vector3d::UnitX();
    const double turn_s = 2.5;
    const Eigen::Vector3d f0 = f;
    for (int k = 0; k < static_cast<int>(turn_s / dt); ++k) {
      const double x = k * dt / turn_s;
      const double phi = theta * (1 - std::cos(M_PI * x)) / 2, phi_dot = theta * M_PI / (2 * turn_s) * std::sin(M_PI * x);
      sample(Eigen::AngleAxisd(phi, u) * f0, -u * phi_dot);
    }
    f = target;
    for (int i = 0; i < static_cast<int>(4.0 / dt); ++i) sample(f, Eigen::Vector3d::Zero());
  }
  return s;
}

Mpu6050Session mpu6050_truth() {
  Mpu6050Session m;
  m.accel_T << 1, 3e-3, -2e-3, 0, 1, 4e-3, 0, 0, 1;
  m.accel_scale = Eigen::Vector3d(1.004, 0.997, 1.002) * (Mpu6050Session::kG / 16384);
  m.accel_bias << 120, -80, 300;
  const double s = M_PI / 180 / 131;
  m.gyro_M << 1.003 * s, 2e-3 * s, -3e-3 * s, 1e-3 * s, 0.998 * s, 4e-3 * s, -2e-3 * s, 1e-3 * s, 1.001 * s;
  m.gyro_bias << 20, -15, 8;
  return m;
}

// The recording: a 36 s initial rest and 10 static poses (the rest is the
// first), none with gravity between x and y. With default options it must calibrate,
// and name the x–y misalignment as not determined (and only that).
TEST(StaticCalibration, ShortRestTenPosesDefaultOptionsNameTheUnexcitedMisalignment) {
  const Mpu6050Session truth = mpu6050_truth();
  const double r2 = std::sqrt(0.5);
  const std::vector<Eigen::Vector3d> poses = {
      {r2, 0, r2}, {1, 0, 0}, {0, 1, 0}, {0, r2, r2}, {0, 0, -1}, {r2, 0, -r2}, {-1, 0, 0}, {0, -1, 0}, {0, -r2, r2}};
  const ImuSeries series = mpu6050_session(truth, 36.0, poses, 7);
  auto r = calibrate_static(series);  // default options
  ASSERT_TRUE(r.has_value()) << r.error().what();
  const auto& s = r->summary;
  for (const auto& w : s.warnings) std::printf("warning: %s\n", w.c_str());
  std::printf("options: %s\n%s\n", s.options_used.c_str(), s.full().c_str());
  ASSERT_TRUE(s.usable()) << s.brief();
  EXPECT_EQ(s.poses.size(), 10u);
  EXPECT_TRUE(s.init_rest_detected);
  // The turn starts at 36 s; the 1 s centred window sees it half a window earlier.
  EXPECT_NEAR(s.init_rest_s, 35.6, 0.5);
  const auto has = [&](std::string_view text) {
    return std::any_of(s.warnings.begin(), s.warnings.end(),
                       [&](const std::string& w) { return w.find(text) != std::string::npos; });
  };
  EXPECT_TRUE(has("acc1: x-y misalignment not determined (sigma ")) << "no warning names the x-y misalignment";
  EXPECT_TRUE(has("add poses with gravity between +x and +y"));
  EXPECT_FALSE(has("x-z misalignment")) << "x-z is excited by the poses between x and z";
  EXPECT_FALSE(has("y-z misalignment"));
  EXPECT_FALSE(has("scale not determined"));
  EXPECT_TRUE(has("only 10 poses"));
  EXPECT_NE(s.options_used.find("initial rest 35."), std::string::npos) << s.options_used;

  // What the poses determine is right: scale to 0.1 % (≈ 43 LSB noise over 400
  // samples per pose, 10 poses: ≈ 0.02 %, plus the pose-to-pose placement), the
  // excited misalignments to 1 mrad, the bias to 10 counts (≈ 0.6 mg).
  const auto acc = imucal::triad_form(r->calibration.sensors.at("acc1").map);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(acc.scale[i] / truth.accel_scale[i], 1.0, 1e-3) << "accel scale " << i;
    EXPECT_NEAR(acc.bias_counts[i], truth.accel_bias[i], 10.0) << "accel bias " << i;
  }
  EXPECT_NEAR(acc.T(0, 2), truth.accel_T(0, 2), 1e-3);
  EXPECT_NEAR(acc.T(1, 2), truth.accel_T(1, 2), 1e-3);
  EXPECT_LT(s.accel_rms_m_s2, 0.01);
  // The gyroscope: 9 turns about x, y and z axes between the poses fix its scale to
  // ≈ 0.5 % (direction residuals ≈ the accelerometer's 1 mrad pose noise over ≈ 1 rad turns).
  ASSERT_TRUE(s.gyro_fitted);
  const auto gyr = imucal::triad_form(r->calibration.sensors.at("gyr1").map);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(gyr.scale[i] / truth.gyro_M(i, i), 1.0, 5e-3) << "gyro scale " << i;
}

// Twelve poses that do put gravity between x and y: no misalignment warning.
TEST(StaticCalibration, PosesBetweenEveryPairOfAxesDetermineEveryMisalignment) {
  const Mpu6050Session truth = mpu6050_truth();
  const double r2 = std::sqrt(0.5);
  const std::vector<Eigen::Vector3d> poses = {{r2, 0, r2},  {1, 0, 0},  {r2, r2, 0},  {0, 1, 0},
                                              {0, r2, r2},  {0, 0, -1}, {-r2, 0, -r2}, {-1, 0, 0},
                                              {-r2, -r2, 0}, {0, -1, 0}, {0, -r2, r2}};
  auto r = calibrate_static(mpu6050_session(truth, 40.0, poses, 8));
  ASSERT_TRUE(r.has_value()) << r.error().what();
  const auto& s = r->summary;
  ASSERT_TRUE(s.usable()) << s.brief();
  EXPECT_EQ(s.poses.size(), 12u);
  for (const auto& w : s.warnings) EXPECT_EQ(w.find("not determined"), std::string::npos) << w;
  const auto acc = imucal::triad_form(r->calibration.sensors.at("acc1").map);
  EXPECT_NEAR(acc.T(0, 1), truth.accel_T(0, 1), 1e-3);
}

// No rest at the start: refused with what to do, not a calibration of moving data.
TEST(StaticCalibration, NoInitialRestIsRefused) {
  const Mpu6050Session truth = mpu6050_truth();
  const std::vector<Eigen::Vector3d> poses = {{1, 0, 0}, {0, 1, 0}, {0, 0, -1}, {-1, 0, 0}, {0, -1, 0}, {0, 0, 1}};
  auto r = calibrate_static(mpu6050_session(truth, 0.5, poses, 9));
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("no initial rest"), std::string::npos) << r.error().what();
}

}  // namespace
