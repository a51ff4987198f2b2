#pragma once
// The virtual gimbal: a gateway emulator with two servo models and the IMU, serving
// the gateway side of the UART protocol (docs/protocol.md) byte for byte, so every
// client meets it exactly as it meets the real device. Models, equations and
// defaults: docs/virtual-gimbal.md.
//
// Physics comes from libimucal (kinematics.hpp, encoder.hpp, encoder_lut.hpp,
// synthetic.hpp's SensorTruth and simulate_raw); nothing here re-implements it.
// Inside, the gateway talks to the servos and the IMU through the CAN codec
// (can_codec.hpp) as the real one does, on an ideal bus (no latency, no loss).
//
// Units: SI inside, degrees only in option names that say `_deg`. Time is the
// options' Clock; the gateway's own clock (`t_gateway_us`) starts at 0 at
// construction and advances only while serving.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <gimbal/byte_stream.hpp>
#include <gimbal/clock.hpp>
#include <gimbal/export.hpp>
#include <gimbal/fault_injection.hpp>
#include <gimbal/protocol.hpp>
#include <imucal/calibration.hpp>
#include <imucal/encoder.hpp>
#include <imucal/encoder_lut.hpp>
#include <imucal/error.hpp>
#include <imucal/synthetic.hpp>

namespace gimbal {

// Gains in the servo firmware's units; ControllerParams carry them as Q16.16
// (value = q16 / 65536), so these defaults are what the firmware holds at power-up.
//   rate loop:  kp permille PWM per deg/s of rate error, ki permille per (deg/s·s),
//               kd permille per deg/s²; output limit = PWM limit, permille.
//   angle loop: kp (deg/s) per deg of angle error, ki (deg/s) per (deg·s),
//               kd (deg/s) per (deg/s) of measured rate (derivative on measurement);
//               output limit = rate limit in permille of max_rate_deg_s.
struct ServoGains {
  double kp = 0.0;
  double ki = 0.0;
  double kd = 0.0;
  double output_limit_permille = 1000.0;
};

// One servo: a DC motor and gearbox at the output shaft, its firmware's rate (PI)
// and angle (P/PD on the rate loop) controllers, the encoder and the measured rate.
//   θ̈ = a_drive − β·θ̇ − c·sign(θ̇) + a_cog·sin(n·θ + φ)
//   a_drive = clamp((ω_nl·u − θ̇)/τ_m, ±a_max)   (u = PWM duty; 0 and no drive when coasting)
struct ServoModelOptions {
  double no_load_rate_deg_s = 900.0;      // ω_nl: steady rate at 100 % PWM
  double motor_time_constant_s = 0.05;    // τ_m: back-EMF time constant at the output
  double max_accel_deg_s2 = 2000.0;       // a_max: the current (torque) limit
  double current_at_max_accel_a = 1.5;    // motor current at a_max (current ∝ a_drive)
  double viscous_friction_per_s = 0.5;    // β = b/J, also when coasting
  double coulomb_friction_deg_s2 = 20.0;  // c: dry friction, holds the shaft below it
  double cogging_accel_deg_s2 = 120.0;    // a_cog: ≈ 1 % speed ripple (peak) at 90 °/s with the default gains
  int cogging_cycles_per_rev = 12;        // n
  double cogging_phase_rad = 0.0;         // φ
  double max_rate_deg_s = 600.0;          // firmware rate limit (slip rings: ≤ 100 rpm)
  double control_rate_hz = 1000.0;        // controller rate; the plant integrates at 4 kHz
  ServoGains rate_gains{5.0, 100.0, 0.0, 1000.0};
  ServoGains angle_gains{8.0, 0.0, 0.0, 1000.0};
  imucal::EncoderModel encoder = imucal::realistic_encoder(0.15, 0.3);
  // With a table loaded the servo reports lut.correct_counts_firmware(reading) and
  // its angle loop uses that.
  std::optional<imucal::EncoderLut> firmware_lut;
  // Measured rate = true shaft rate + white noise (per control step): it comes from
  // the motor side, so the output encoder's error does not enter the rate loop.
  double rate_noise_deg_s = 0.3;
  double current_noise_ma = 5.0;
  double start_angle_deg = 0.0;   // true shaft angle at power-up

  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

struct VirtualGimbalOptions {
  ServoModelOptions servo_x;  // outer axis (θ_out)
  ServoModelOptions servo_y = [] {
    ServoModelOptions o;
    o.encoder = imucal::realistic_encoder(0.15, 1.7);
    o.cogging_phase_rad = 1.1;
    return o;
  }();

  // IMU on the inner rotor. Keys are the log's sensor names (gyr1, gyr2, acc1,
  // acc2, comp); a missing sensor reads zeros. Default: imucal::default_imu_truth(1);
  // use defaults(seed) for another seed's truth.
  std::map<std::string, imucal::SensorTruth> sensors = imucal::default_imu_truth(1);
  Eigen::Vector3d field_base_uT = Eigen::Vector3d(20.0, 0.0, -44.0);  // Earth field in W
  double gravity_m_s2 = 9.80665;
  Eigen::Vector2d base_tilt_rad = Eigen::Vector2d::Zero();  // [about x, about y], kinematics.hpp
  // τ: the IMU sample stamped t is taken at t + τ (+ each sensor's own time_offset_s).
  double imu_time_offset_s = 0.0;
  double imu_clock_ppm = 20.0;        // the IMU's crystal against the gateway's (t_imu_us)
  double ambient_temp_c = 25.0;
  double self_heating_c = 3.0;        // board warm-up after power-up …
  double self_heating_time_constant_s = 600.0;  // … with this time constant
  double mpu6050_die_offset_c = 1.5;  // MPU-6050 die above the board
  double temp_noise_c = 0.05;
  double abs_pressure_pa = 101325.0;
  double abs_pressure_noise_pa = 3.0;
  double diff_pressure_noise_pa = 0.5;

  // Link (gateway UART) at power-up; LinkConfig changes baud and telemetry later.
  std::uint32_t baud_bps = 1'000'000;
  TelemetryMode telemetry = TelemetryMode::full;
  std::uint16_t tx_buffer_bytes = 512;  // gateway TX ring; a frame that does not fit is dropped
  std::uint16_t rx_buffer_bytes = 256;  // reported in GatewayInfo
  // The IMU's calibration storage (EEPROM page): a commit of a larger blob is refused.
  std::uint16_t imu_calibration_capacity_bytes = 1024;  // 1…4096
  // The reference watchdog at power-up (docs/protocol.md): no Reference (nor a
  // KeepAlive of its session) for this long while driven → rate 0, then hold the
  // angle. 0 disables, else 20…10000; a host's WatchdogConfig changes it.
  std::uint32_t reference_timeout_ms = kDefaultReferenceTimeoutMs;

  std::uint64_t seed = 1;  // noise streams (and the default truth via defaults())
  Clock* clock = nullptr;  // not owned, must outlive the gimbal; nullptr: steady_clock()

  // Every default, with default_imu_truth(seed) as the sensors.
  GIMBAL_EXPORT static VirtualGimbalOptions defaults(std::uint64_t seed);

  GIMBAL_EXPORT std::optional<std::string> validate() const;

  // JSON config (docs/virtual-gimbal.md): every key optional, layered over
  // defaults(seed) (seed read first); unknown keys are errors. Relative LUT file
  // paths are resolved against `base_dir` (from_file: the config's folder).
  // Errors: parse_error (bad JSON, wrong type; the message names the key),
  // invalid_data (validate() failed), io_error (a LUT file).
  GIMBAL_EXPORT static imucal::Result<VirtualGimbalOptions> from_json(std::string_view text, std::string_view name,
                                                                      const std::filesystem::path& base_dir = {});
  GIMBAL_EXPORT static imucal::Result<VirtualGimbalOptions> from_file(const std::filesystem::path& path);
  // Every knob as JSON (LUTs as "firmware_lut": "loaded"/null, not their tables).
  GIMBAL_EXPORT std::string to_json() const;
};

struct VirtualGimbalStats {
  std::uint64_t ticks = 0;                     // 4 ms device ticks simulated
  double sim_time_s = 0.0;                     // gateway time
  std::uint64_t frames_sent = 0;               // uplink frames accepted into the TX buffer
  std::uint64_t frames_dropped_tx_buffer = 0;  // generated (seq assigned) but did not fit
  std::uint64_t bytes_sent = 0;                // bytes the UART put on the link
  std::uint64_t bytes_dropped_tx_buffer = 0;   // bytes of the dropped frames
  std::uint64_t bytes_lost_link_full = 0;      // the link took no bytes for a 16 KiB backlog (nobody reading the PTY)
  std::uint64_t bytes_received = 0;
  std::uint64_t commands_received = 0;         // intact downlink frames
  std::uint64_t corrupt_frames_received = 0;   // downlink frames failing version/length/CRC
  std::uint64_t rejected_commands = 0;         // intact but nacked (unknown type, bad value, …)
  std::uint64_t config_pulses_seen = 0;        // config_counter changes → servo (re)configurations
  std::uint64_t references_received = 0;
  std::uint64_t acks_sent = 0;                 // Ack frames generated (ok or not)
  std::uint64_t imu_samples = 0;
  std::uint64_t late_ticks = 0;                // ticks run more than one tick behind their deadline
  std::uint64_t gateway_resets = 0;            // injected resets played (schedule_faults)
  std::uint64_t servos_silenced = 0;           // injected silent servos
  std::uint64_t watchdog_trips = 0;            // reference watchdog trips (rate 0, then hold)
  std::uint64_t keep_alives_accepted = 0;      // KeepAlives that re-armed the watchdog
  std::uint64_t keep_alives_ignored = 0;       // KeepAlives of another (or no) control session
  std::uint32_t baud_bps = 0;                  // in use
  TelemetryMode telemetry = TelemetryMode::full;
};

// The true state of the virtual gimbal at its last device tick: what the shafts do,
// not what the telemetry says. For tests and traces (gimbal-sim --trace-out).
struct VirtualGimbalMotion {
  double t_s = 0.0;  // gateway time of the tick
  double x_angle_rad = 0.0, x_rate_rad_s = 0.0;  // servo X (outer) shaft
  double y_angle_rad = 0.0, y_rate_rad_s = 0.0;  // servo Y (inner) shaft
  std::uint64_t references_received = 0;
  double last_contact_s = -1.0;  // gateway time of the last Reference or accepted KeepAlive; −1: none
  WatchdogState watchdog = WatchdogState::idle;
  std::uint64_t watchdog_trips = 0;
};

// Thread safety: start()/stop()/stats()/truth()/imu_calibration_blob() may be called
// from any thread; serve() runs on one thread at a time (std::logic_error otherwise).
class GIMBAL_EXPORT VirtualGimbal {
 public:
  // Throws std::invalid_argument when options.validate() fails.
  explicit VirtualGimbal(VirtualGimbalOptions options);
  ~VirtualGimbal();  // stops; never throws
  VirtualGimbal(const VirtualGimbal&) = delete;
  VirtualGimbal& operator=(const VirtualGimbal&) = delete;

  // Serves the gateway side of `link` at 250 Hz on options.clock until stop() or
  // link loss. Blocking. Ok after stop(); Errc::link_lost (or io_error) when the
  // link fails. The device state persists across calls: a second serve() goes on
  // where the first stopped (the gateway clock does not run in between).
  imucal::Result<void> serve(ByteStream& link);
  // The same for at most `duration_ns` of gateway time (ok when it elapsed). With a
  // FakeClock in auto-advance mode this runs as fast as the CPU allows.
  imucal::Result<void> serve_for(ByteStream& link, std::int64_t duration_ns);

  // serve() on a background thread that owns the link; stop() joins it.
  // std::logic_error when already running.
  void start(std::unique_ptr<ByteStream> link);
  void stop();
  bool running() const;
  // How the background serve() ended (ok while running or after stop()).
  imucal::Result<void> last_result() const;

  // True sensor parameters in the calibration-file form; time_offset_s per sensor
  // = imu_time_offset_s + the sensor's own; model "truth"; extra fields
  // noise_sigma (per sensor) and field_base_uT (top level).
  imucal::Calibration truth() const;
  VirtualGimbalStats stats() const;
  VirtualGimbalMotion motion() const;  // any thread
  // Device faults of `plan` (reset, silent; link faults are the FaultInjectingStream's)
  // at their gateway times; replaces a plan given before. Any thread.
  void schedule_faults(const FaultPlan& plan);
  // The blob the IMU stored at its last successful ImuCalibrationCommit (empty before).
  std::vector<std::uint8_t> imu_calibration_blob() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gimbal
