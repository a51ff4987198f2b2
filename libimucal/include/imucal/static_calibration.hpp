#pragma once
// Multi-position calibration without a gimbal: the IMU is put down by hand in many
// static poses (≥ 12, well spread over the sphere) after an initial rest, with
// rotations between them (the method of Tedaldi, Pretto & Menegatti, ICRA 2014).
//
// 0. The initial rest is detected (unless given): it ends at the first sample whose
//    variance norm (below) exceeds 3 times the norm's 10 % quantile over the
//    recording (the level of a static sample); it must be at least 3 windows long.
// 1. Static intervals: per sample, the variance of each accelerometer axis over a
//    centred window of `window_s`; the norm of the three variances below a
//    threshold means "static". The threshold is k·σ²_rest, σ²_rest the same norm
//    over the initial rest; k is chosen automatically: among the candidates with
//    enough poses, those whose accelerometer fit's residual standard deviation (RMS
//    corrected for the 9 unknowns) is within 5 % of the lowest, the largest k.
// 2. Accelerometer, from the mean raw reading ȳ_p of each pose p:
//        minimise Σ_p (g − |U·(ȳ_p − o)|)²
//    U upper-triangular (6) and o (3). Only the magnitude of gravity is known, so
//    the orientation of the calibrated frame is a gauge; the upper-triangular U
//    fixes it: calibrated z is along the sensor's z axis, calibrated y in its y–z
//    plane (imu_tk's "body frame" choice, X' = T·K·(X − b) with T upper
//    unit-triangular, K diagonal: U = T·K, b = o).
// 3. Gyroscope, in that calibrated accelerometer frame (the frame S of the result):
//        ω = M_g·(y − o_g),  o_g from the initial rest (or estimated)
//    The gyro is integrated (exact exponential per sample step, midpoint rates)
//    from the end of each pose to the start of the next; the predicted gravity
//    direction R(M_g)ᵀ·u_p must match the measured u_{p+1}:
//        minimise Σ_p |R_pᵀ·u_p − u_{p+1}|²   over M_g (9) [and o_g (3)]
//    Gauss–Newton/LM with the analytic Jacobian (one backward pass per segment).
//
// The result is reported in the canonical form of calibration-format.md:
// accelerometer M = U, b = −U·o; gyroscope M = M_g, b = −M_g·o_g (both into S).

#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/fit.hpp>  // Termination
#include <imucal/imu_series.hpp>

namespace imucal {

struct StaticDetectorOptions {
  double window_s = 1.0;      // variance window (imu_tk: 101 samples at 100 Hz)
  // The initial rest (threshold unit and gyro bias), s; 0: detected from the data.
  double init_rest_s = 0.0;
  // Threshold candidates as multiples of σ²_rest; the best accelerometer fit wins.
  std::vector<double> threshold_factors = {2, 3, 4, 5, 6, 7, 8, 9, 10};
  double min_pose_s = 1.0;  // shorter static intervals are not poses
  IMUCAL_EXPORT std::string validate() const;
};

// Sample indices [begin, end) of one static interval.
struct StaticInterval {
  std::size_t begin = 0, end = 0;
  std::size_t size() const noexcept { return end - begin; }
};

// The per-sample variance norm (|(var x, var y, var z)|) over a centred window of
// `window_samples` (made odd, ≥ 3); the first and last half-window get the value
// of the nearest full window. O(n) with running sums.
IMUCAL_EXPORT std::vector<double> moving_variance_norm(const std::vector<Eigen::Vector3d>& samples,
                                                       std::size_t window_samples);
// Runs of variance_norm < threshold at least `min_samples` long.
IMUCAL_EXPORT std::vector<StaticInterval> static_intervals(const std::vector<double>& variance_norm, double threshold,
                                                           std::size_t min_samples);

enum class GyroBias {
  initial_rest,  // mean over the initial rest (imu_tk's default)
  estimate,      // start there, then estimate it with the gyro's matrix
};
IMUCAL_EXPORT std::string_view to_string(GyroBias b) noexcept;
IMUCAL_EXPORT std::optional<GyroBias> parse_gyro_bias(std::string_view s) noexcept;

struct StaticCalibrationOptions {
  double gravity_m_s2 = 9.80665;  // local |g|
  StaticDetectorOptions detector;
  GyroBias gyro_bias = GyroBias::initial_rest;
  // Fewer detected poses: that threshold is not a candidate. 9 (the accelerometer's
  // unknowns) at least; below 12 the result carries a warning.
  std::size_t min_poses = 9;
  // 0: each pose contributes its mean (one residual); N > 0: its N central samples,
  // each its own residual (imu_tk's choice, 100); poses shorter than N are dropped.
  std::size_t samples_per_pose = 0;
  bool fit_gyro = true;  // false, or no gyro in the series: accelerometer only
  // Start of the gyro scale search, SI per count; 0: derived from the data.
  double gyro_scale_guess = 0.0;
  std::string accel_name = "acc1", gyro_name = "gyr1";  // sensor keys in the result
  int max_iterations = 50;
  std::function<void(std::string_view)> log;  // diagnostics; silent when empty
  IMUCAL_EXPORT std::string validate() const;
};

// imu_tk's parametrisation of an affine result: calibrated = T·K·(raw − b_raw),
// K = diag(M), T = M·K⁻¹ (unit diagonal), b_raw = −M⁻¹·b.
struct TriadForm {
  Eigen::Matrix3d T = Eigen::Matrix3d::Identity();  // misalignment, unit diagonal
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();  // K's diagonal, SI per count
  Eigen::Vector3d bias_counts = Eigen::Vector3d::Zero();
};
IMUCAL_EXPORT TriadForm triad_form(const AffineModel& m);

struct StaticPose {
  StaticInterval interval;
  Eigen::Vector3d accel_mean_counts = Eigen::Vector3d::Zero();
  double accel_residual_m_s2 = 0;  // g − |calibrated mean|
};

struct StaticCalibrationSummary {
  Termination termination = Termination::invalid_input;
  std::string message;
  std::vector<std::string> warnings;
  std::size_t samples = 0;
  double rate_hz = 0;
  double rest_variance_norm = 0;  // σ²_rest, (input unit)²
  double init_rest_s = 0;         // the initial rest used
  bool init_rest_detected = false;
  std::string options_used;       // one line: the options it ran with, detected values included
  double threshold_factor = 0;    // the chosen k
  std::vector<StaticPose> poses;  // at the chosen threshold
  double accel_rms_m_s2 = 0;      // over the poses
  int accel_iterations = 0;
  bool gyro_fitted = false;
  double gyro_rms_rad = 0;  // gravity-direction mismatch after integration, per segment
  int gyro_iterations = 0;
  std::size_t gyro_segments = 0;
  Calibration calibration;  // copy of the result, for the texts

  bool usable() const noexcept { return termination == Termination::converged; }
  IMUCAL_EXPORT std::string brief() const;
  IMUCAL_EXPORT std::string full() const;  // brief + parameters in both forms + per-pose residuals
};

struct StaticCalibrationResult {
  Calibration calibration;  // sensors accel_name [and gyro_name]; gravity; no tilt
  StaticCalibrationSummary summary;
};

// Identifiability: from each fit's covariance (residual variance, floored by the
// pose means' noise from the initial rest), a warning names every parameter the
// poses do not determine and the poses that would, e.g.
//   "acc1: x-y misalignment not determined (sigma 27 mrad): add poses with gravity
//    between +x and +y"
// (limits: misalignment 2 mrad, scale 0.2 %, offset 0.05 m/s^2; gyroscope: any
// matrix element of a column above 1 % of the scale: "turn about z between poses").
//
// Errors (Errc::invalid_data): too short for the initial rest, no initial rest found,
// no accelerometer.
// A fit that finds too few poses or does not converge is not an error: see usable().
IMUCAL_EXPORT Result<StaticCalibrationResult> calibrate_static(const ImuSeries& series,
                                                               const StaticCalibrationOptions& options = {});

}  // namespace imucal
