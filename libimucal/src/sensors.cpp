#include <imucal/sensors.hpp>

namespace imucal {

namespace {
constexpr SensorInfo kSensors[] = {
    {"acc1", SensorKind::accel, {"acc1_x", "acc1_y", "acc1_z"}, "MPU-6050"},
    {"acc2", SensorKind::accel, {"acc2_x", "acc2_y", "acc2_z"}, "LIS331DLH"},
    {"gyr1", SensorKind::gyro, {"gyr1_x", "gyr1_y", "gyr1_z"}, "L3G4200D"},
    {"gyr2", SensorKind::gyro, {"gyr2_x", "gyr2_y", "gyr2_z"}, "MPU-6050"},
    {"comp", SensorKind::mag, {"comp_x", "comp_y", "comp_z"}, "HMC5883L"},
};
}  // namespace

std::string_view to_string(SensorKind k) noexcept {
  switch (k) {
    case SensorKind::gyro: return "gyro";
    case SensorKind::accel: return "accel";
    case SensorKind::mag: return "mag";
  }
  return "?";
}

std::optional<SensorKind> parse_sensor_kind(std::string_view s) noexcept {
  if (s == "gyro") return SensorKind::gyro;
  if (s == "accel") return SensorKind::accel;
  if (s == "mag") return SensorKind::mag;
  return std::nullopt;
}

std::string_view si_unit(SensorKind k) noexcept {
  switch (k) {
    case SensorKind::gyro: return "rad/s";
    case SensorKind::accel: return "m/s^2";
    case SensorKind::mag: return "uT";
  }
  return "?";
}

std::span<const SensorInfo> known_sensors() noexcept { return kSensors; }

const SensorInfo* find_sensor(std::string_view name) noexcept {
  for (const auto& s : kSensors)
    if (s.name == name) return &s;
  return nullptr;
}

}  // namespace imucal
