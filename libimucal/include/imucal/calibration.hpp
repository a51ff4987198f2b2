#pragma once
// A calibration result (docs/spec/calibration-format.md) and its JSON I/O.

#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/sensor_model.hpp>
#include <imucal/sensors.hpp>

namespace imucal {

struct Residual {
  Eigen::Vector3d mean_abs = Eigen::Vector3d::Zero();  // per axis, in the sensor's unit
  Eigen::Vector3d rms = Eigen::Vector3d::Zero();
};

struct SensorCalibration {
  SensorKind kind = SensorKind::gyro;
  std::string unit;             // "rad/s", "m/s^2", "uT" or "normalised"
  std::string model = "affine";  // the model that was fitted
  AffineModel map;              // canonical: calibrated = M·raw + b, into S
  std::optional<Eigen::Vector3d> lever_arm_m;  // accelerometers
  double time_offset_s = 0.0;   // τ: the sample stamped t was taken at t + τ
  Residual residual;
  std::size_t samples = 0;
  // Fields this version does not model (e.g. "stddev", "temperature"), kept as
  // JSON text so a read-modify-write keeps them. Key → serialised JSON value.
  std::map<std::string, std::string> extra;
};

struct Calibration {
  double gravity_m_s2 = 9.80665;
  // Base tilt [about x, about y], rad; up_W = Ry(ty)·Rx(tx)·e_z (see kinematics.hpp).
  Eigen::Vector2d base_tilt_rad = Eigen::Vector2d::Zero();
  std::map<std::string, SensorCalibration> sensors;  // key: log sensor name ("gyr1", …)
  std::map<std::string, std::string> extra;          // unknown top-level fields, as JSON text
  // What the reader assumed or normalised, one sentence each: a default for a missing
  // field, a unit spelled in Unicode, a newer minor version. Tools print them once per
  // file; never written back.
  std::vector<std::string> notes;
};

inline constexpr const char* kCalibrationFormat = "imucal-calibration/1";

// Reader checks the format tag, sizes and finiteness; names the JSON path of a bad field.
// The one rule of every reader (docs/calibration-json.md "Versions, defaults, units"):
// - "imucal-calibration/1" and its minor versions "1.N" are read (a newer minor with a
//   note: its unknown fields are kept and ignored); another major is refused.
// - A missing `gravity` is 9.80665, a missing `base_tilt_rad` is [0, 0], a missing
//   `unit` is the kind's SI unit: each with a note.
// - `unit` must be the spec's: rad/s (gyro), m/s^2 (accel), uT or normalised (mag);
//   the Unicode spellings m/s², µT and the spelling "normalized" are read as those,
//   with a note; anything else is refused.
IMUCAL_EXPORT Result<Calibration> read_calibration(const std::filesystem::path& path);
IMUCAL_EXPORT Result<Calibration> parse_calibration(std::string_view json, std::string_view name);
IMUCAL_EXPORT Result<void> write_calibration(const std::filesystem::path& path, const Calibration& c);
IMUCAL_EXPORT std::string format_calibration(const Calibration& c);  // pretty JSON, full precision

}  // namespace imucal
