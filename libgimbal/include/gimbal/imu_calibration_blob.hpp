#pragma once
// The calibration blob the IMU stores and applies (docs/protocol.md "Calibration
// blob"): what `gimbal-ctl upload` sends in imu_calibration_chunk frames. The
// IMU's firmware computes in float32, so the blob holds float32 values and
// apply() evaluates them the way the IMU does: calibrated = M·raw + b (+ G·f for
// a gyro with a g-sensitivity), each product and sum rounded to float32.
//
// Layout, little-endian (version 1):
//   0  u8[2] magic "GC"     2  u8 version (1)     3  u8 sensor count n (1…8)
//   then n sensor records:
//   0  u8 sensor index (imucal::known_sensors())   1  u8 unit (0 SI, 1 normalised)
//   2  u8 flags (bit 0: g-sensitivity follows)     3  u8 reserved (0)
//   4  f32 M[9] row-major   40  f32 b[3]   52  f32 time offset τ (s)
//   56 f32 G[9] row-major (rad/s per m/s²), only with flag bit 0
//   last: u16 CRC-16/CCITT-FALSE of every byte before it.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <gimbal/export.hpp>
#include <imucal/calibration.hpp>
#include <imucal/error.hpp>

namespace gimbal {

inline constexpr std::uint8_t kCalibrationBlobVersion = 1;
// What the virtual IMU's storage holds by default (the real board's EEPROM page).
inline constexpr std::size_t kDefaultImuCalibrationStorageBytes = 1024;

enum class BlobUnit : std::uint8_t { si = 0, normalised = 1 };

struct BlobSensor {
  std::uint8_t index = 0;  // into imucal::known_sensors()
  BlobUnit unit = BlobUnit::si;
  std::array<float, 9> M{};  // row-major
  std::array<float, 3> b{};
  float time_offset_s = 0;
  bool has_g_sensitivity = false;
  std::array<float, 9> G{};  // row-major; gyros only
  friend bool operator==(const BlobSensor&, const BlobSensor&) = default;
};

struct CalibrationBlob {
  std::vector<BlobSensor> sensors;  // ascending index, each at most once
  // Calibrated value of `raw` (counts) in float32, as the IMU computes it;
  // specific_force (m/s², at the gyro) only matters with a g-sensitivity.
  GIMBAL_EXPORT static std::array<float, 3> apply(const BlobSensor& s, const std::array<float, 3>& raw,
                                                  const std::array<float, 3>& specific_force = {}) noexcept;
  GIMBAL_EXPORT const BlobSensor* find(std::uint8_t index) const noexcept;
  friend bool operator==(const CalibrationBlob&, const CalibrationBlob&) = default;
};

struct EncodedBlob {
  std::vector<std::uint8_t> bytes;
  CalibrationBlob blob;  // what the bytes hold (the float32 values)
  // What the blob cannot hold, one sentence each naming the sensor (a temperature
  // model, the size effect, a sensor that is not one of the IMU's).
  std::vector<std::string> not_representable;
};

// The calibration's sensors that known_sensors() names, in float32. Lever arms are
// the gimbal's geometry, not the IMU's, and are left out silently. Errc::invalid_data:
// no sensor the IMU has, a non-finite value or one outside float32's range, a unit
// other than the kind's SI unit or "normalised".
GIMBAL_EXPORT imucal::Result<EncodedBlob> encode_calibration_blob(const imucal::Calibration& c);

// Errc::parse_error naming what is wrong: too short, bad magic, another version,
// a CRC mismatch, a record running past the end, an unknown sensor index.
GIMBAL_EXPORT imucal::Result<CalibrationBlob> decode_calibration_blob(std::span<const std::uint8_t> bytes);

// The blob as a Calibration (model "imu-blob"), for printing and comparing what an
// IMU holds with a calibration file.
GIMBAL_EXPORT imucal::Calibration to_calibration(const CalibrationBlob& blob);

}  // namespace gimbal
