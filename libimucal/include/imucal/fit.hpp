#pragma once
// The calibration fit: sensor parameters from a run log and the gimbal's
// reference kinematics.
//
// Linear models are solved in closed form (normal equations, column-equilibrated,
// LDLT). Gyro, per sensor:  ω_S(t) = M·y(t) + b            (12 unknowns).
// Accelerometers, jointly:  f_S(t) = M_a·y_a(t) + b_a with
//   f_S = K(t)·r_a + g·C_SW(t)·up_W(tilt)     (kinematics.hpp)
// so M_a, b_a, the lever arm r_a (15 per sensor) and the shared base tilt (2)
// are estimated together; the tilt enters through up_W and is linearised and
// iterated (Gauss–Newton, 2–4 iterations from level).

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/reference.hpp>
#include <imucal/run_log.hpp>

namespace imucal {

enum class Termination { converged, max_iterations, numerical_failure, invalid_input };
IMUCAL_EXPORT std::string_view to_string(Termination t) noexcept;

struct FitOptions {
  std::vector<std::string> sensors;  // empty: every gyroscope and accelerometer in the log
  double gravity_m_s2 = 9.80665;     // local g
  bool fit_base_tilt = true;
  ReferenceOptions reference;
  bool drop_repeated_imu_samples = true;  // rows whose imu_data_index repeats carry no new sample
  bool exclude_saturated = true;          // samples with an axis at the sensor's integer limit
  double trim_start_s = 0.0;              // ignore the first/last seconds of the run
  double trim_end_s = 0.0;
  std::function<void(std::string_view)> log;  // diagnostics; silent when empty

  IMUCAL_EXPORT std::string validate() const;  // empty when valid
};

struct FitSummary {
  Termination termination = Termination::invalid_input;
  std::string message;
  std::vector<std::string> warnings;
  std::size_t rows = 0;            // rows in the log
  std::size_t repeated_rows = 0;   // dropped: repeated imu_data_index
  std::size_t index_jumps = 0;     // imu_data_index jumps by more than 1 (lost samples)
  std::size_t saturated = 0;       // samples dropped for saturation, all sensors
  int tilt_iterations = 0;
  Calibration calibration;         // a copy of the result, for the texts

  bool usable() const noexcept { return termination == Termination::converged; }
  IMUCAL_EXPORT std::string brief() const;
  IMUCAL_EXPORT std::string full() const;  // brief + the parameter table
};

struct FitResult {
  Calibration calibration;
  FitSummary summary;
};

// Errors (Errc::invalid_data): missing columns, no sensor to fit, too few samples.
// A fit that runs but cannot be trusted is not an error: see summary.usable().
IMUCAL_EXPORT Result<FitResult> fit_calibration(const RunLog& log, const FitOptions& options = {});

// The seed's Table 4.1 layout: per sensor and axis, lever arm (mm), mounting
// orientation (deg), offset, scale (SI per count), mean absolute error.
IMUCAL_EXPORT std::string calibration_table(const Calibration& c);
// Errors of `estimate` against `truth` per sensor: scale (ppm), misalignment (mrad),
// offset, lever arm (mm), tilt (mrad).
IMUCAL_EXPORT std::string truth_comparison_table(const Calibration& estimate, const Calibration& truth);

}  // namespace imucal
