#pragma once
// Using a calibration on a run: the errors of the calibrated signals against the
// gimbal's reference (the seed's Table 4.2), and the calibrated signals themselves.
//
// The reference is the fit's (fit.hpp): encoder angles (corrected by the calibration's
// encoder self-calibration, if any) → smoothing differentiator → kinematics at t + τ,
// with the calibration's lever arms, base tilt and gravity.
// The optional terms of sensor_terms.hpp are used when the calibration has them:
// the map at the sample's temperature (the log's column, smoothed as in the fit),
// G·f with the reference specific force, each accelerometer axis's own lever arm.
// Sample selection is the fit's too (repeated IMU samples dropped, saturated
// samples excluded, optional trims).

#include <Eigen/Core>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/reference.hpp>
#include <imucal/run_log.hpp>

namespace imucal {

struct ValidationOptions {
  std::vector<std::string> sensors;  // empty: every calibrated sensor the log has (gyros, accelerometers)
  ReferenceOptions reference;
  bool drop_repeated_imu_samples = true;
  bool exclude_saturated = true;
  double trim_start_s = 0.0, trim_end_s = 0.0;
  double settle_s = 0.0;
  // Apply the calibration's encoder self-calibration ("encoder_harmonics") to the
  // encoder angles, on top of reference.encoder_lut_x/y, as the fit did.
  bool use_encoder_correction = true;
  // Warnings (e.g. samples outside a temperature model's fitted range) as they arise;
  // validate_calibration() also returns them in the summary.
  std::function<void(std::string_view)> log;
  IMUCAL_EXPORT std::string validate() const;
};

struct SensorErrors {
  SensorKind kind = SensorKind::gyro;
  std::string unit;
  Residual errors;  // per axis: mean |calibrated − reference| and RMS
  std::size_t samples = 0;
};

struct ValidationSummary {
  std::size_t rows = 0;
  std::map<std::string, SensorErrors> sensors;
  std::vector<std::string> warnings;
  // One line per sensor and axis: mean_abs, rms, unit, samples.
  IMUCAL_EXPORT std::string table() const;
};

// Errc::invalid_data: missing columns, or a requested sensor the calibration or the log lacks.
IMUCAL_EXPORT Result<ValidationSummary> validate_calibration(const Calibration& c, const RunLog& log,
                                                             const ValidationOptions& options = {});

// The run with calibrated signals in SI next to their references: columns `t`,
// `x_angle_meas`, `y_angle_meas`, then per sensor `<s>_{x,y,z}_<unit>` (calibrated) and
// `<s>_ref_{x,y,z}_<unit>` with unit `rad_s` or `m_s2`; one row per log row that has
// time and both encoder angles; calibrated values NaN where the raw sample is
// missing, repeated or saturated. Metadata: the log's, plus `calibration`.
IMUCAL_EXPORT Result<RunLog> apply_calibration(const Calibration& c, const RunLog& log,
                                               const ValidationOptions& options = {});

}  // namespace imucal
