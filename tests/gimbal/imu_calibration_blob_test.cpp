// The IMU's calibration blob: byte layout, every refusal of the decoder, and the
// float32 arithmetic the IMU applies against the double-precision corrector.
#include <gimbal/frame_codec.hpp>
#include <gimbal/imu_calibration_blob.hpp>
#include <gtest/gtest.h>
#include <imucal/corrector.hpp>
#include <imucal/sensor_terms.hpp>
#include <imucal/synthetic.hpp>

#include <cmath>
#include <cstring>
#include <limits>

namespace {

imucal::Calibration lab_calibration() {
  imucal::Calibration c;
  for (const auto& [name, t] : imucal::default_imu_truth(3)) {
    imucal::SensorCalibration s;
    s.kind = t.kind;
    s.unit = std::string(imucal::si_unit(t.kind));
    s.map = t.map;
    s.time_offset_s = 1.5e-3;
    if (t.kind == imucal::SensorKind::accel) s.lever_arm_m = Eigen::Vector3d(0.04, 0.03, -0.02);
    c.sensors.emplace(name, s);
  }
  return c;
}

TEST(ImuCalibrationBlob, LayoutSizeAndHeaderAreTheDocumented) {
  const auto c = lab_calibration();
  auto e = gimbal::encode_calibration_blob(c);
  ASSERT_TRUE(e) << e.error().what();
  // 4-byte header, 56 bytes per sensor, CRC.
  EXPECT_EQ(e->bytes.size(), 4 + 56 * c.sensors.size() + 2);
  EXPECT_EQ(e->bytes[0], 'G');
  EXPECT_EQ(e->bytes[1], 'C');
  EXPECT_EQ(e->bytes[2], gimbal::kCalibrationBlobVersion);
  EXPECT_EQ(e->bytes[3], c.sensors.size());
  const std::size_t n = e->bytes.size();
  const std::uint16_t crc = gimbal::crc16_ccitt_false(std::span<const std::uint8_t>(e->bytes.data(), n - 2));
  EXPECT_EQ(e->bytes[n - 2], crc & 0xFF);
  EXPECT_EQ(e->bytes[n - 1], crc >> 8);
  EXPECT_TRUE(e->not_representable.empty());
  // The records ascend by sensor index; the first float is M(0,0) of that sensor, LE.
  EXPECT_LT(e->blob.sensors[0].index, e->blob.sensors[1].index);
  float m00;
  std::memcpy(&m00, e->bytes.data() + 8, 4);
  EXPECT_EQ(m00, e->blob.sensors[0].M[0]);
}

TEST(ImuCalibrationBlob, RoundTripKeepsEveryFloat) {
  auto c = lab_calibration();
  imucal::SensorTerms t;
  Eigen::Matrix3d G;
  G << 1e-4, -2e-5, 3e-6, 4e-5, 5e-4, -6e-5, 7e-6, 8e-5, -9e-4;
  t.g_sensitivity = G;
  imucal::set_sensor_terms(c.sensors.at("gyr1"), t);
  auto e = gimbal::encode_calibration_blob(c);
  ASSERT_TRUE(e) << e.error().what();
  EXPECT_EQ(e->bytes.size(), 4 + 56 * c.sensors.size() + 36 + 2);
  auto d = gimbal::decode_calibration_blob(e->bytes);
  ASSERT_TRUE(d) << d.error().what();
  EXPECT_EQ(*d, e->blob);
  // Each value is the double rounded to float32: relative error ≤ 2⁻²⁴.
  const auto back = gimbal::to_calibration(*d);
  for (const auto& [name, s] : c.sensors) {
    const auto& b = back.sensors.at(name);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j)
        EXPECT_NEAR(b.map.M(i, j), s.map.M(i, j), std::abs(s.map.M(i, j)) * 0x1p-24) << name;
      EXPECT_NEAR(b.map.b[i], s.map.b[i], std::abs(s.map.b[i]) * 0x1p-24) << name;
    }
    EXPECT_FLOAT_EQ(static_cast<float>(b.time_offset_s), 1.5e-3f);
  }
  auto terms = imucal::sensor_terms(back.sensors.at("gyr1"));
  ASSERT_TRUE(terms && terms->g_sensitivity);
  EXPECT_NEAR((*terms->g_sensitivity)(2, 2), -9e-4, 9e-4 * 0x1p-24);
}

TEST(ImuCalibrationBlob, ApplyMatchesTheDoubleCorrectorToFloatPrecision) {
  const auto c = lab_calibration();
  auto e = gimbal::encode_calibration_blob(c);
  ASSERT_TRUE(e);
  const imucal::ImuCorrector corr(c);
  for (const auto& s : e->blob.sensors) {
    const int slot = s.index;
    for (int k = 0; k < 200; ++k) {
      const std::array<float, 3> raw{static_cast<float>(-32768 + 327 * k), static_cast<float>(12000 - 97 * k),
                                     static_cast<float>(31 * k - 3000)};
      const auto v = gimbal::CalibrationBlob::apply(s, raw);
      const Eigen::Vector3d ref = corr.apply(slot, Eigen::Vector3d(raw[0], raw[1], raw[2]));
      // Three products and three sums in float32 (each rounding ≤ 2⁻²⁴ relative), of
      // terms bounded by |M|·|raw| + |b|, plus the rounding of M and b themselves.
      for (int i = 0; i < 3; ++i) {
        double bound = std::abs(s.b[i]);
        for (int j = 0; j < 3; ++j) bound += std::abs(s.M[3 * i + j] * raw[j]);
        EXPECT_NEAR(v[i], ref[i], 8 * bound * 0x1p-24) << "sensor " << slot << " axis " << i;
      }
    }
  }
}

TEST(ImuCalibrationBlob, RefusesWhatTheImuCannotHold) {
  auto c = lab_calibration();
  c.sensors.at("acc1").map.M(1, 1) = 1e300;
  auto e = gimbal::encode_calibration_blob(c);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().message, "acc1: M is not finite or outside float32's range");
  c = lab_calibration();
  c.sensors.at("gyr2").unit = "deg/s";
  e = gimbal::encode_calibration_blob(c);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().message, "gyr2: unit \"deg/s\" cannot be stored in the IMU (it takes rad/s)");
  imucal::Calibration other;
  other.sensors.emplace("imu0_gyro", imucal::SensorCalibration{});
  e = gimbal::encode_calibration_blob(other);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().message, "no sensor of the IMU in the calibration (it has acc1, acc2, gyr1, gyr2, comp)");
  // A sensor the IMU lacks beside known ones is named, not fatal.
  c = lab_calibration();
  c.sensors.emplace("gyr9", c.sensors.at("gyr1"));
  e = gimbal::encode_calibration_blob(c);
  ASSERT_TRUE(e);
  ASSERT_EQ(e->not_representable.size(), 1u);
  EXPECT_EQ(e->not_representable[0], "gyr9: not one of the IMU's sensors, left out");
}

TEST(ImuCalibrationBlob, DecoderNamesEachDefect) {
  auto e = gimbal::encode_calibration_blob(lab_calibration());
  ASSERT_TRUE(e);
  const auto refuse = [](std::vector<std::uint8_t> b) {
    auto d = gimbal::decode_calibration_blob(b);
    EXPECT_FALSE(d);
    return d ? std::string("decoded") : d.error().message;
  };
  const auto fix_crc = [](std::vector<std::uint8_t>& b) {
    const std::size_t n = b.size();
    const std::uint16_t crc = gimbal::crc16_ccitt_false(std::span<const std::uint8_t>(b.data(), n - 2));
    b[n - 2] = crc & 0xFF, b[n - 1] = static_cast<std::uint8_t>(crc >> 8);
  };
  EXPECT_EQ(refuse({'G', 'C', 1}), "calibration blob: 3 bytes, too short for a header");
  auto b = e->bytes;
  b[0] = 'X';
  EXPECT_EQ(refuse(b), "calibration blob: no \"GC\" magic at its start");
  b = e->bytes;
  b[2] = 2;
  EXPECT_EQ(refuse(b), "calibration blob: version 2, this program reads version 1");
  b = e->bytes;
  b[20] ^= 0x01;
  EXPECT_NE(refuse(b).find("calibration blob: CRC 0x"), std::string::npos);
  b = e->bytes;
  b.erase(b.end() - 10, b.end() - 2);  // a truncated last record
  fix_crc(b);
  EXPECT_EQ(refuse(b), "calibration blob: sensor record 4 (comp) runs past the end");
  b = e->bytes;
  b[4] = 9;
  fix_crc(b);
  EXPECT_EQ(refuse(b), "calibration blob: sensor index 9 (the IMU has 5)");
  b = e->bytes;
  b[4 + 56] = b[4];
  fix_crc(b);
  EXPECT_NE(refuse(b).find("appears twice"), std::string::npos);
}

}  // namespace
