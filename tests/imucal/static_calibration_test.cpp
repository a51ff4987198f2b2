// Static multi-position calibration: the real Xsens recording from imu_tk against
// that tool's published figures, and synthetic poses of known truth.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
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

}  // namespace
