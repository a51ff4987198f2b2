#pragma once
// Optional terms of a sensor beyond its affine map (docs/calibration-model.md,
// "Richer sensor models"), as the fit estimates them and the calibration JSON
// stores them beside `matrix`/`offset`:
//
//   gyro g-sensitivity   ω = M·y + b + G·f           "g_sensitivity" (rad/s per m/s²)
//   accel size effect    x_i = f_i(r + δ_i), δ_x = 0  "size_effect_m" (rows δ_x, δ_y, δ_z)
//   temperature          M(T) = M + Σ_d ΔT^d·M_d,  b(T) = b + Σ_d ΔT^d·b_d,  ΔT = T − T_ref
//                                                     "temperature" block
//
// f is the reference specific force (m/s², frame S) at the point
// `g_sensitivity_position_m` (default the origin of S, the gimbal centre);
// f_i(p) is axis i of the specific force at the point p, r the lever arm.

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/sensor_model.hpp>

namespace imucal {

inline constexpr int kMaxTemperatureDegree = 3;

// Temperature dependence of a sensor's map around reference_c. `matrix[d−1]` and
// `offset[d−1]` are the coefficients of ΔT^d (SI per count per °C^d, SI per °C^d).
// A fit of the scales only has diagonal matrices.
struct TemperatureModel {
  std::string column;           // the log's temperature column the model is in (°C)
  double reference_c = 25.0;    // T_ref
  double min_c = -std::numeric_limits<double>::infinity();  // fitted range
  double max_c = std::numeric_limits<double>::infinity();
  bool full_matrix = false;     // every matrix element varies (else the scales only)
  double smoothing_s = 2.0;     // moving average applied to the column before use
  std::vector<Eigen::Matrix3d> matrix;
  std::vector<Eigen::Vector3d> offset;

  int degree() const noexcept { return static_cast<int>(offset.size()); }
  bool in_range(double t_c) const noexcept { return t_c >= min_c && t_c <= max_c; }
  // The map at temperature t_c (`base` is the map at reference_c).
  IMUCAL_EXPORT AffineModel at(const AffineModel& base, double t_c) const;
};

// One sensor's optional terms; absent = not modelled. Also used for their 1σ values.
struct SensorTerms {
  std::optional<Eigen::Matrix3d> g_sensitivity;  // gyros: rad/s per m/s²
  Eigen::Vector3d g_sensitivity_position_m = Eigen::Vector3d::Zero();
  std::optional<Eigen::Matrix3d> size_effect_m;  // accelerometers: row i = δ_i (row x zero)
  std::optional<TemperatureModel> temperature;

  bool empty() const noexcept { return !g_sensitivity && !size_effect_m && !temperature; }
};

// The terms stored in a sensor's `extra` fields; errors (Errc::parse_error) name the
// JSON path below `path` (e.g. "sensors.gyr1"). A "temperature" field without
// "offset"/"matrix" coefficients is another tool's and not a model (it stays in extra).
IMUCAL_EXPORT Result<SensorTerms> sensor_terms(const SensorCalibration& s, std::string_view path = {});
// Writes the terms (and, if given, their standard deviations under "stddev" of the
// same field) into s.extra, replacing earlier ones; absent terms are removed.
IMUCAL_EXPORT void set_sensor_terms(SensorCalibration& s, const SensorTerms& terms,
                                    const SensorTerms* stddev = nullptr);

// The log column with the temperature of a sensor's chip: gyr1 temp_l3g4200d,
// gyr2/acc1 temp_mpu6050; acc2 (no sensor of its own) the board's temp_mpu6050.
IMUCAL_EXPORT std::string_view default_temperature_column(std::string_view sensor) noexcept;

// What the fit adds to the sensor model (FitOptions::terms); all off by default.
struct TermOptions {
  bool gyro_g_sensitivity = false;
  Eigen::Vector3d g_sensitivity_position_m = Eigen::Vector3d::Zero();  // where f is taken, in S
  bool size_effect = false;
  bool temperature = false;
  int temperature_degree = 1;       // 1 … kMaxTemperatureDegree
  bool temperature_matrix = false;  // the whole matrix (else the scales only) and the offset
  // T_ref; NaN: per sensor the mean temperature of the fit's samples, rounded to 0.1 °C.
  double temperature_reference_c = std::numeric_limits<double>::quiet_NaN();
  std::string temperature_column;   // empty: default_temperature_column() per sensor
  double temperature_smoothing_s = 2.0;

  bool any() const noexcept { return gyro_g_sensitivity || size_effect || temperature; }
  IMUCAL_EXPORT std::string validate() const;  // empty when valid
};

}  // namespace imucal
