#pragma once
// The calibration fit: sensor parameters from one or several run logs and the
// gimbal's reference kinematics (docs/calibration-model.md has the equations).
//
// Residual of sensor s, sample k, log L (raw counts y, reference from the encoders):
//   e = M·y + b − ref(t_k + τ_L)
// gyro: ref = ω_S; accelerometer: ref = K(t)·r + g·C_SW(t)·up_W(tilt) (kinematics.hpp).
// Unknowns: per sensor the model's parameters (affine: M, b; seed1/seed2: Euler
// orientation, per-axis scale, offset — conventions.md), per accelerometer the lever
// arm r, the shared base tilt (2), and one time offset τ per log (the IMU stream
// against the encoder stream; all sensors of one IMU share it).
//
// Solver: Gauss–Newton on the reference's nonlinear parameters (τ, tilt) with the
// sensor parameters solved exactly in each step — in closed form for `affine`
// (normal equations, LDLT), with NLopt (L-BFGS, analytic gradients, several starts)
// for the seed models — and iteratively re-weighted for a robust loss. Standard
// deviations come from the sandwich covariance H⁻¹·S·H⁻¹ with S summed over time
// blocks, so the reference's correlated noise is accounted for.
//
// Thread safety: the functions are re-entrant; FitOptions::log is called from the
// calling thread only.

#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/reference.hpp>
#include <imucal/run_log.hpp>
#include <imucal/sensor_model.hpp>
#include <imucal/sensor_terms.hpp>

namespace imucal {

enum class Termination { converged, max_iterations, numerical_failure, invalid_input };
IMUCAL_EXPORT std::string_view to_string(Termination t) noexcept;

// Sensor model fitted to every gyroscope and accelerometer.
enum class FitModel {
  affine,  // x = M·y + b, 12 parameters
  seed1,   // x = diag(s)·(DCM(ϑ)·y + o), 9 parameters (o in counts)
  seed2,   // x = diag(s)·DCM(ϑ)·y + o,   9 parameters (o in SI)
  best,    // fit all three; per sensor keep the lowest BIC (see calibration-model.md)
};
IMUCAL_EXPORT std::string_view to_string(FitModel m) noexcept;
IMUCAL_EXPORT std::optional<FitModel> parse_fit_model(std::string_view s) noexcept;

// Loss on each residual component u = e / σ̂ (σ̂: robust scale of that sensor axis).
enum class RobustLoss { none, huber, cauchy };
IMUCAL_EXPORT std::string_view to_string(RobustLoss l) noexcept;
IMUCAL_EXPORT std::optional<RobustLoss> parse_robust_loss(std::string_view s) noexcept;

struct FitOptions {
  std::vector<std::string> sensors;  // empty: every gyro and accel in the log, and comp (below)
  FitModel model = FitModel::affine;
  double gravity_m_s2 = 9.80665;     // local g
  bool fit_base_tilt = true;
  bool fit_time_offset = true;
  double time_offset_s = 0.0;         // start value of τ (the fixed value when not fitted)
  double time_offset_bound_s = 0.02;  // search range |τ| ≤ bound
  RobustLoss loss = RobustLoss::none;
  // Loss threshold in robust standard deviations of each sensor axis;
  // 0: the loss's usual 95 %-efficiency constant (Huber 1.345, Cauchy 2.385).
  double loss_scale = 0.0;
  ReferenceOptions reference;
  bool drop_repeated_imu_samples = true;  // rows whose imu_data_index repeats carry no new sample
  bool exclude_saturated = true;          // samples with an axis at the sensor's integer limit
  double trim_start_s = 0.0;              // ignore the first/last seconds of each run
  double trim_end_s = 0.0;
  double settle_s = 0.0;  // ignore this long after each change of a commanded reference or mode
  // Compare like with like: filter each gyro (encoder rates) and accelerometer sample
  // with the smoothing the differentiator applies to the reference's rates and
  // accelerations (differentiator.hpp: effective_kernels), and the reference's
  // angle- and rate-terms with it too. Without it the window's blur of the servo's
  // acceleration ramps enters the lever-arm regressor α×r and biases the lever arm
  // (≈ 3 mm at 2000 °/s² ramps). Samples whose window meets a gap are left out.
  bool matched_filter = true;
  bool compute_stddev = true;
  // Time blocks of the autocorrelation-robust covariance; several times the
  // differentiator window (0.1 s) so the correlated reference noise stays inside a block.
  double correlation_block_s = 0.5;
  int max_iterations = 40;
  // Encoder self-calibration: harmonics 1..K of each encoder's periodic error (in the
  // reading, after reference.encoder_lut_x/y if given) as fit parameters, so a run
  // recorded with an uncompensated encoder still gives accurate sensor parameters.
  // kAutoEncoderHarmonics (default): on for the axes that turn through every 10° of
  // their revolution, K in 0..kMaxAutoEncoderHarmonics chosen from the data (robust
  // Wald statistics of each order against a BIC penalty; calibration-model.md); off
  // with reference.rate_source = servo. 0: off. 1..16: K forced (an axis that does not
  // turn a full revolution is then left out with a warning; needs rate_source encoder).
  static constexpr int kAutoEncoderHarmonics = -1;
  static constexpr int kMaxAutoEncoderHarmonics = 8;
  int encoder_harmonics = kAutoEncoderHarmonics;
  // Magnetometer (comp, when the log has it and `sensors` is empty or lists it): fitted
  // after the motion fit by fit_magnetometer() (mag_fit.hpp) on the fitted reference —
  // angles at t + τ, encoder self-calibration applied. field_uT: |m_W| (unit uT);
  // empty: normalised to 1.
  bool fit_magnetometer = true;
  std::optional<double> field_uT;
  bool mag_right_handed = true;
  TermOptions terms;  // g-sensitivity, size effect, temperature (sensor_terms.hpp)
  std::function<void(std::string_view)> log;  // diagnostics; silent when empty

  IMUCAL_EXPORT std::string validate() const;  // empty when valid
};

// One sensor's result in the terms people read, with 1σ standard deviations
// (zero when FitOptions::compute_stddev is off).
struct SensorReport {
  SensorKind kind = SensorKind::gyro;
  FitModel model = FitModel::affine;
  AffineDecomposition physical;  // scale per axis, non-orthogonality, mounting rotation
  Eigen::Matrix3d matrix_stddev = Eigen::Matrix3d::Zero();
  Eigen::Vector3d offset_stddev = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector3d> lever_arm_stddev_m;
  Eigen::Vector3d scale_stddev = Eigen::Vector3d::Zero();  // SI per count
  Eigen::Vector3d nonorthogonality_stddev_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d mount_euler_stddev_rad = Eigen::Vector3d::Zero();
  // Seed models only: their own parameters (orientation ϑ, scale s, offset o in the
  // model's units: counts for seed1, SI for seed2) and standard deviations.
  std::optional<Eigen::Vector3d> seed_euler_xyz_rad, seed_scale, seed_offset;
  std::optional<Eigen::Vector3d> seed_euler_stddev_rad, seed_scale_stddev, seed_offset_stddev;
  // Parameters the motion does not determine ("scale_y", "offset_y", "lever_arm_z",
  // "misalignment", "g_sensitivity", "size_effect_y", "temperature",
  // "temperature_offset_x", "temperature_scale_x"); their values are not to be trusted.
  std::vector<std::string> unidentified;
  double cost = 0;  // Σ loss over this sensor's residual components, unit²
  SensorTerms terms, terms_stddev;  // the optional terms fitted (FitOptions::terms) and their 1σ
};

// A row of the `best` comparison: one model's result for one sensor.
struct ModelScore {
  std::string sensor;
  FitModel model = FitModel::affine;
  int parameters = 0;        // per sensor (lever arm included)
  double cost = 0;           // Σ loss, unit²
  Eigen::Vector3d rms = Eigen::Vector3d::Zero();
  double bic = 0;
  bool chosen = false;
};

// Encoder self-calibration: one encoder's fitted periodic error in the reading φ,
// e(φ) = Σ_k cos_deg·cos kφ + sin_deg·sin kφ (sign of encoder_lut.hpp: corrected =
// reading − e), with 1σ.
struct EncoderAxisReport {
  char axis = 'x';                          // 'x': servo X (outer), 'y': servo Y (inner)
  std::vector<HarmonicEstimate> harmonics;  // orders 1 … K
  std::vector<double> cos_stddev_deg, sin_stddev_deg, amplitude_stddev_deg;
  double coverage = 0;                      // share of 10° bins of the reading visited
  // The table for this encoder: the one the reference applied (if any) plus the fit.
  std::shared_ptr<const EncoderLut> lut;
};

struct MagFitSummary;  // mag_fit.hpp

struct FitSummary {
  Termination termination = Termination::invalid_input;
  std::string message;
  std::vector<std::string> warnings;
  FitModel model = FitModel::affine;
  std::size_t logs = 0;
  std::size_t rows = 0;            // rows in the logs
  std::size_t repeated_rows = 0;   // dropped: repeated imu_data_index
  std::size_t index_jumps = 0;     // imu_data_index jumps by more than 1 (lost samples)
  std::size_t saturated = 0;       // samples dropped for saturation, all sensors
  std::size_t settling = 0;        // rows dropped after reference changes (settle_s)
  std::size_t downweighted = 0;    // residual components the robust loss weighted below 0.5
  int iterations = 0;              // Gauss–Newton iterations
  int tilt_iterations = 0;         // same as iterations (kept for callers)
  std::vector<double> time_offsets_s;        // τ per log
  std::vector<double> time_offset_stddev_s;  // its 1σ per log
  Eigen::Vector2d base_tilt_stddev_rad = Eigen::Vector2d::Zero();
  std::map<std::string, SensorReport> sensors;
  std::vector<ModelScore> comparison;  // FitModel::best only
  std::vector<EncoderAxisReport> encoder;  // self-calibrated axes (none when K = 0)
  // Encoder self-calibration's K and how it was chosen: one line for people
  // ("encoder self-calibration: K = 3 chosen automatically ..."); empty when off by option.
  int encoder_orders = 0;
  std::string encoder_choice;
  // The magnetometer's fit when comp was calibrated (include mag_fit.hpp to read it);
  // its result is calibration.sensors["comp"].
  std::shared_ptr<const MagFitSummary> magnetometer;
  Calibration calibration;             // a copy of the result, for the texts

  bool usable() const noexcept { return termination == Termination::converged; }
  IMUCAL_EXPORT std::string brief() const;
  IMUCAL_EXPORT std::string full() const;  // brief, warnings, the parameter table with ±1σ
};

struct FitResult {
  Calibration calibration;
  FitSummary summary;
};

// Errors (Errc::invalid_data): missing columns, no sensor to fit, too few samples.
// A fit that runs but cannot be trusted is not an error: see summary.usable().
// The calibration's sensors carry the model-specific JSON fields in `extra`:
// "scale", "nonorthogonality_rad", "orientation_euler_rad", "offset_model" (seed),
// "stddev" (object with the fields above), "unidentified", "warnings"; the top
// level "base_tilt_stddev_rad" and, for several logs, "time_offset_per_log_s".
// With FitOptions::terms also "g_sensitivity", "size_effect_m", "temperature"
// (sensor_terms.hpp; docs/calibration-json.md).
IMUCAL_EXPORT Result<FitResult> fit_calibration(const RunLog& log, const FitOptions& options = {});
// Several runs of the same IMU: shared sensor parameters and base tilt, one τ per log.
IMUCAL_EXPORT Result<FitResult> fit_calibration(std::span<const RunLog> logs, const FitOptions& options = {});

// The seed's Table 4.1 layout: per sensor and axis, lever arm (mm), mounting
// orientation (deg), offset, scale (SI per count), mean absolute error.
IMUCAL_EXPORT std::string calibration_table(const Calibration& c);
// The fit's physical table with ±1σ: scale (and its σ in ppm), non-orthogonality
// and mounting (deg), offset, lever arm (mm), τ (ms), tilt (mrad); unidentified
// parameters are printed as such, not as numbers.
IMUCAL_EXPORT std::string fit_table(const FitSummary& s);
// Encoder self-calibration: per axis and harmonic, amplitude, phase and cos/sin
// terms with ±1σ (deg); empty when it was off.
IMUCAL_EXPORT std::string encoder_harmonics_table(const FitSummary& s);
// FitModel::best: one row per sensor and model.
IMUCAL_EXPORT std::string model_comparison_table(const FitSummary& s);
// Errors of `estimate` against `truth` per sensor: scale (ppm), misalignment (mrad),
// offset, lever arm (mm), tilt (mrad). A sensor whose unit differs from the truth's (a
// magnetometer fitted "normalised", a truth in uT) is not compared: one line under the
// table says so.
IMUCAL_EXPORT std::string truth_comparison_table(const Calibration& estimate, const Calibration& truth);

}  // namespace imucal
