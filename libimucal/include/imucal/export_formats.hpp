#pragma once
// A calibration in the file formats of other programs: Kalibr's imu.yaml, OpenVINS's
// kalibr_imu_chain.yaml, PX4 and ArduPilot parameter files, and a flat CSV of the
// whole model. docs/exports.md has each target's equations and how ours map to them.
//
// Our model (conventions.md): x_S = M·y + b, y raw counts, x in the gimbal's frame S.
// The targets' drivers do not see counts: they read u = k·y in SI (k: the datasheet
// scale the driver applies, ExportOptions::input_scale) in the sensor's own axes, and
// they correct u in their own frame. Each export therefore also returns what the
// target will actually compute, as a Calibration from raw counts into the target's
// frame (`represented`), and names in `not_representable` every part of our model the
// format cannot hold. The parsers read the files these writers produce (and hand-edited
// ones in the same layout) back into that form, for round trips and imports.
//
// Nothing here prints; all functions are re-entrant.

#include <Eigen/Core>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>

namespace imucal {

enum class ExportTarget { kalibr, openvins, px4, ardupilot, csv };
IMUCAL_EXPORT std::string_view to_string(ExportTarget t) noexcept;
IMUCAL_EXPORT std::optional<ExportTarget> parse_export_target(std::string_view s) noexcept;

// The datasheet scale (SI per count; µT per count for magnetometers) of the lab IMU's
// sensors at the ranges the project uses (sensor-defaults.md): gyr1 L3G4200D 8.75 mdps,
// gyr2 MPU-6050 1/131 °/s, acc1 MPU-6050 g/8192, acc2 LIS331DLH 1.95 mg/16, comp
// HMC5883L 1/10.9 µT. Empty for other names.
IMUCAL_EXPORT std::optional<double> datasheet_input_scale(std::string_view sensor) noexcept;

struct ExportOptions {
  // k per sensor: the scale the target's driver applies to the counts (SI per count,
  // µT per count for a magnetometer). Missing sensors use datasheet_input_scale().
  std::map<std::string, double> input_scale;
  // Which sensors make the IMU of a Kalibr/OpenVINS file and the instance-0 sensors of
  // an autopilot file. Empty: acc1 with gyr2 (both the MPU-6050), else the first of each kind.
  std::string accel, gyro, mag;
  int instance = 0;                 // PX4 CAL_ACC<n>, ArduPilot INS_ACC<n+1> (0..2)
  std::string rostopic = "/imu0";   // Kalibr/OpenVINS
  double update_rate_hz = 0;        // Kalibr/OpenVINS; 0: the noise block's rate_hz, else 250
  IMUCAL_EXPORT std::string validate() const;  // empty when valid
};

struct ExportResult {
  std::string text;  // the file's content
  // What the target cannot hold, one sentence each, naming the sensor and the size of
  // what is lost (e.g. "acc1: lever arm [43.0, 35.0, -27.0] mm (the position on the
  // gimbal) is not exported").
  std::vector<std::string> not_representable;
  // What the target computes, from raw counts (y) into the target's frame T:
  // sensors' map.M·y + map.b; lever arms and time offsets only where the format holds them.
  Calibration represented;
  // Per exported sensor: x_T = frame_rotation · x_S. Identity for csv; the Kalibr/OpenVINS
  // IMU frame (the accelerometer's triangular axes) shared by its two sensors; each
  // sensor's own axes (the U of polar_decompose) for the autopilots.
  std::map<std::string, Eigen::Matrix3d> frame_rotation;
};

// Errc::invalid_data: no sensor the target takes, a sensor without an input scale, a
// singular matrix; Errc::unsupported: a mirrored (det M < 0) sensor for Kalibr/OpenVINS.
IMUCAL_EXPORT Result<ExportResult> export_calibration(const Calibration& c, ExportTarget target,
                                                      const ExportOptions& options = {});

// Reads an exported file back into the form of ExportResult::represented (the same
// options give the same input scales and sensor names). Errc::parse_error names the line.
IMUCAL_EXPORT Result<Calibration> parse_export(std::string_view text, ExportTarget target,
                                               const ExportOptions& options = {},
                                               std::string_view name = "<export>");

// The polar split used for the autopilots: M = U·P, U a rotation (or a reflection when
// det M < 0), P symmetric positive definite. x_sensor = Uᵀ·x_S = P·y + Uᵀ·b.
struct PolarDecomposition {
  Eigen::Matrix3d rotation;   // U
  Eigen::Matrix3d symmetric;  // P
};
IMUCAL_EXPORT PolarDecomposition polar_decompose(const Eigen::Matrix3d& M);

// A = L·Q with L lower-triangular with a positive diagonal and Q orthogonal
// (det Q = sign det A): Kalibr's and OpenVINS's "kalibr" intrinsic form.
struct LqDecomposition {
  Eigen::Matrix3d lower;
  Eigen::Matrix3d orthogonal;
};
IMUCAL_EXPORT LqDecomposition lq_decompose(const Eigen::Matrix3d& A);

}  // namespace imucal
