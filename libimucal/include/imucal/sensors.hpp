#pragma once
// The IMU's 3-axis sensors as the run log names them (docs/spec/log-format.md).

#include <array>
#include <optional>
#include <span>
#include <string_view>

#include <imucal/export.hpp>

namespace imucal {

enum class SensorKind { gyro, accel, mag };

IMUCAL_EXPORT std::string_view to_string(SensorKind k) noexcept;
IMUCAL_EXPORT std::optional<SensorKind> parse_sensor_kind(std::string_view s) noexcept;
// SI unit of the calibrated output: "rad/s", "m/s^2", "uT".
IMUCAL_EXPORT std::string_view si_unit(SensorKind k) noexcept;

struct SensorInfo {
  std::string_view name;                   // "acc1", …: log prefix and JSON key
  SensorKind kind;
  std::array<std::string_view, 3> columns;  // "acc1_x", "acc1_y", "acc1_z"
  std::string_view part;                   // chip on the lab's IMU board
};

// acc1 MPU-6050, acc2 LIS331DLH, gyr1 L3G4200D, gyr2 MPU-6050, comp HMC5883L
// (the seed's Table 4.1: Gyro1 ≈ 1.53e-4 rad/s/count is the L3G4200D).
IMUCAL_EXPORT std::span<const SensorInfo> known_sensors() noexcept;
IMUCAL_EXPORT const SensorInfo* find_sensor(std::string_view name) noexcept;

}  // namespace imucal
