#pragma once
// Synthetic runs: a known IMU on a simulated gimbal, for tests, benchmarks and
// the demo. The one generator of the project: the virtual gimbal uses the same
// sensor truth (SensorTruth) and forward model (simulate_raw).
//
// Truth motion: each axis follows a commanded rate schedule with an acceleration
// limit (trapezoidal ramps, as a rate-controlled servo does), plus optional speed
// ripples (one in time, one fixed to the shaft angle). The encoders (EncoderModel) quantise the true angles; the IMU
// samples the true kinematics at t + τ through each sensor's inverse affine map,
// adds white noise and rounds and saturates to int16 counts.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/encoder.hpp>
#include <imucal/export.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/run_log.hpp>
#include <imucal/sensor_terms.hpp>
#include <imucal/sensors.hpp>

namespace imucal {

// A sensor's true parameters and noise, in the canonical form `true = M·raw + b`
// (with the optional terms of sensor_terms.hpp, in the calibration's form; all zero
// or empty by default).
struct SensorTruth {
  SensorKind kind = SensorKind::gyro;
  AffineModel map;                                      // counts → SI at temperature.reference_c
  // Accelerometers: position in S; gyros: the point whose specific force G acts on.
  Eigen::Vector3d lever_arm_m = Eigen::Vector3d::Zero();
  double noise_sigma = 0.0;                             // white noise per sample, SI
  double time_offset_s = 0.0;                           // τ
  std::int32_t raw_min = -32768, raw_max = 32767;       // saturation, counts
  Eigen::Matrix3d g_sensitivity = Eigen::Matrix3d::Zero();  // gyros: ω = M·raw + b + G·f, rad/s per m/s²
  Eigen::Matrix3d size_effect_m = Eigen::Matrix3d::Zero();  // accelerometers: row i = δ_i (row x zero)
  TemperatureModel temperature;                         // no coefficients: no temperature dependence
};

// Forward model: true SI value → raw counts (inverse map, noise, round, saturate).
// `true_value` is what the sensing elements see (sensed_value()); the map is taken
// at temperature_c when the sensor has a temperature model.
IMUCAL_EXPORT Eigen::Vector3d simulate_raw(const SensorTruth& s, const Eigen::Vector3d& true_value,
                                           std::mt19937_64& rng);
IMUCAL_EXPORT Eigen::Vector3d simulate_raw(const SensorTruth& s, const Eigen::Vector3d& true_value,
                                           std::mt19937_64& rng, double temperature_c);

// What a sensor's elements see in the state `st` (SI, frame S): gyro ω − G·f (f the
// specific force at lever_arm_m), accelerometer axis i the specific force at
// lever_arm_m + δ_i, magnetometer the field (field_W in the base frame).
IMUCAL_EXPORT Eigen::Vector3d sensed_value(const SensorTruth& s, const GimbalState<double>& st,
                                           const Eigen::Vector3d& up_W, double gravity_m_s2,
                                           const Eigen::Vector3d& field_W);

// The truth's calibration-file form (map, lever arm, τ and the optional terms).
IMUCAL_EXPORT SensorCalibration truth_calibration(const SensorTruth& s, std::string_view sensor);

// Datasheet-class truths (docs/spec/sensor-defaults.md), randomised per seed:
// scale ±3 %, cross-axis ±2 %, mounting ±2°, offsets within the datasheets' spread,
// accelerometers 4–5 cm from the gimbal centre.
IMUCAL_EXPORT std::map<std::string, SensorTruth> default_imu_truth(std::uint64_t seed);

// Optional terms for a default_imu_truth(), randomised per seed (imucal-synth, tests):
// each gyro a g-sensitivity with elements up to gsens_deg_s_g (°/s per g); each
// accelerometer's y and z axes up to size_effect_m (per coordinate) from its x axis;
// with temperature, datasheet-class coefficients of degree 1 around reference_c:
// gyro offset up to 0.03 °/s/°C and scale 200 ppm/°C, accelerometer 0.5 mg/°C and
// 150 ppm/°C (their signs random).
struct ExampleTerms {
  double gsens_deg_s_g = 0.0;
  double size_effect_m = 0.0;
  bool temperature = false;
  double reference_c = 25.0;
};
IMUCAL_EXPORT void add_example_terms(std::map<std::string, SensorTruth>& sensors, const ExampleTerms& terms,
                                     std::uint64_t seed);

// One segment of a rate schedule: both axes' commanded rates, held for duration_s.
struct RateSegment {
  double duration_s = 1.0;
  double outer_rate_deg_s = 0.0;  // servo X
  double inner_rate_deg_s = 0.0;  // servo Y
};

// A schedule whose rates reverse and change level on both axes, so every
// parameter of the affine+lever-arm+tilt fit is excited. About `duration_s` long.
IMUCAL_EXPORT std::vector<RateSegment> multi_rate_schedule(double duration_s = 90.0);

struct SyntheticOptions {
  double rate_hz = 250.0;
  std::vector<RateSegment> schedule = multi_rate_schedule();
  double max_accel_deg_s2 = 600.0;        // servo acceleration limit
  double start_outer_deg = 0.0, start_inner_deg = 0.0;
  double ripple_rel = 0.0;                // servo speed ripple, fraction of the rate
  double ripple_hz = 3.7;
  // A speed ripple fixed to the shaft (cogging, an eccentric load): the true angle
  // runs ahead of and behind the smooth motion θs once per revolution,
  //   θ = θs + speed_ripple_deg·sin(θs + φ)   (φ 0.9 rad for X, 2.3 rad for Y),
  // so an encoder table made without a rate reference takes it for encoder error.
  double speed_ripple_deg = 0.0;
  EncoderModel encoder_x, encoder_y;       // default: perfect 4096-count encoders
  double servo_rate_noise_deg_s = 0.3;    // noise on x_w_meas / y_w_meas
  std::map<std::string, SensorTruth> sensors = default_imu_truth(1);
  Eigen::Vector2d base_tilt_rad = Eigen::Vector2d::Zero();
  double gravity_m_s2 = 9.80665;
  Eigen::Vector3d field_base_uT = Eigen::Vector3d(20.0, 0.0, -44.0);  // Earth field in W
  double temperature_c = 25.0;            // board temperature at the start
  double temperature_rise_c = 0.0;         // self-heating: T = T0 + rise·(1 − exp(−t/time_constant))
  double temperature_time_constant_s = 60.0;
  double imu_repeat_prob = 0.0;            // probability a row repeats the previous IMU sample
  // Outliers (a corrupted CAN frame, a bump): with this probability per row and
  // sensor, every axis gets a uniform error in ±glitch_counts (then saturates).
  double glitch_prob = 0.0;
  double glitch_counts = 3000.0;
  std::uint64_t seed = 1;

  IMUCAL_EXPORT std::string validate() const;
};

struct SyntheticRun {
  RunLog log;          // the run as gimbal-ctl would record it
  Calibration truth;   // the true parameters, in the calibration-file form
};

// Throws std::invalid_argument when options.validate() fails.
IMUCAL_EXPORT SyntheticRun generate_synthetic_run(const SyntheticOptions& options);

// Encoder with a periodic error of `peak_deg` (once per revolution) and the spec's
// 0.06° rms transition noise.
IMUCAL_EXPORT EncoderModel realistic_encoder(double peak_deg, double phase_rad = 0.3);

}  // namespace imucal
