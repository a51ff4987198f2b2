#pragma once
// Telemetry in SI, and the assembler that turns the gateway's separate frames
// (servo X, servo Y, IMU; or reduced samples) into one sample per servo tick.
// Session layer: this is where raw wire units become SI (docs/protocol.md).
// Pure and single-threaded: no I/O, no clock.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include <gimbal/export.hpp>
#include <gimbal/protocol.hpp>
#include <gimbal/units.hpp>

namespace gimbal {

// One servo at one sample, SI. NaN where the frame did not carry the value (in
// reduced mode the mode, reference, current and PWM come from the last full frame,
// at 5 Hz; `detail_age_s` says how old they are).
struct ServoSampleSi {
  bool valid = false;             // false: no sample of this servo paired with the tick
  double t_device_s = NAN;        // gateway clock at the sample, unwrapped
  std::uint16_t sample_seq = 0;
  ControlMode mode = ControlMode::none;  // echoed reference mode
  double angle_ref_rad = NAN;     // echoed reference when mode is angle (encoder angle)
  double rate_ref_rad_s = NAN;    // echoed reference when mode is rate
  double angle_meas_rad = NAN;    // encoder angle, [0, 2π)
  double rate_meas_rad_s = NAN;
  double current_a = NAN;
  double pwm_duty = NAN;          // −1…1
  double detail_age_s = 0.0;
};

// One IMU sample: raw counts (the log's unit), temperatures in °C, pressures in Pa.
struct ImuSampleSi {
  bool valid = false;
  double t_device_s = NAN;          // gateway clock at the sample, unwrapped
  std::uint16_t data_index = 0;
  bool fresh = false;               // false: repeats the previous tick's sample (none newer arrived)
  Vec3Lsb gyr1_lsb{}, gyr2_lsb{}, acc1_lsb{}, acc2_lsb{}, comp_lsb{};
  double temp_l3g4200d_c = NAN;     // see l3g4200d_temp_c()
  double temp_mpu6050_c = NAN;
  double abs_p_temp_c = NAN, diff_p_temp_c = NAN;
  double abs_p_pa = NAN, diff_p_pa = NAN;
  double sent_data_set_num = NAN;   // gateway's count of complete IMU samples (wraps at 65536)
  // The IMU's own calibrated values of this sample (imu_calibrated, full telemetry
  // only), in float32 as it computed them; kNoSensor and NaN when none came.
  std::uint8_t cal_gyro_sensor = kNoSensor;
  std::uint8_t cal_accel_sensor = kNoSensor;
  std::array<float, 3> gyro_cal_rad_s{NAN, NAN, NAN};
  std::array<float, 3> accel_cal_m_s2{NAN, NAN, NAN};
};

// One servo tick: servo X is the time base (as in the gateway's reduced mode), with
// servo Y's sample of the same tick and the IMU sample nearest in device time.
struct TelemetrySample {
  double t_device_s = NAN;  // servo X sample time on the gateway clock
  ServoSampleSi x, y;
  ImuSampleSi imu;
};

// MPU-6050 datasheet: T = raw/340 + 36.53 °C.
constexpr double mpu6050_temp_c(std::int16_t lsb) noexcept { return lsb / 340.0 + 36.53; }
// L3G4200D OUT_TEMP is −1 °C per LSB from a chip-set offset that the datasheet does
// not give; the project reads raw 0 as 25 °C (the sim encodes the same way).
inline constexpr double kL3g4200dTempAtZeroC = 25.0;
constexpr double l3g4200d_temp_c(std::int16_t lsb) noexcept { return kL3g4200dTempAtZeroC - lsb; }

struct TelemetryAssemblerOptions {
  // A pending servo X sample is completed once the stream has moved this far past
  // it, so its servo Y partner and the IMU sample around it have arrived.
  double completion_horizon_s = 0.006;
  // Servo Y pairs with X when their sample times differ by at most this.
  double pair_window_s = 0.002;
  // An IMU sample is "around" the tick within this window; otherwise the last one repeats.
  double imu_window_s = 0.004;
};

struct AssemblerStats {
  std::uint64_t samples = 0;         // ticks emitted
  std::uint64_t unpaired_y = 0;      // ticks without a servo Y sample
  std::uint64_t imu_repeats = 0;     // ticks whose IMU sample was not fresh
  std::uint64_t imu_samples = 0;     // distinct IMU samples seen
  std::uint64_t servo_x_lost = 0;    // gaps in servo X sample_seq
  std::uint64_t imu_lost = 0;        // gaps in the IMU data_index
  std::uint64_t imu_calibrated = 0;  // imu_calibrated frames joined to their IMU sample
  std::uint64_t imu_calibrated_unmatched = 0;  // no pending IMU sample with their data_index
};

// Feed decoded telemetry in arrival order; take completed samples with take().
// Not thread-safe.
class GIMBAL_EXPORT TelemetryAssembler {
 public:
  explicit TelemetryAssembler(TelemetryAssemblerOptions options = {});

  void feed(const ServoTelemetry& m);
  void feed(const ImuData& m);
  void feed(const ReducedSample& m);
  // Joins the calibrated values to the pending IMU sample with the same data_index
  // (the gateway sends them right after its imu_data frame).
  void feed(const ImuCalibrated& m);
  // Completes every pending tick (end of stream).
  void finish();

  // Moves the completed samples (in device-time order) to the end of `out`; returns how many.
  std::size_t take(std::vector<TelemetrySample>& out);
  // The most recent completed sample.
  const std::optional<TelemetrySample>& latest() const noexcept { return latest_; }
  const AssemblerStats& stats() const noexcept { return stats_; }

  // Converts one frame to SI with the assembler's clock unwrapping (for tests and status).
  double device_time_s(std::uint32_t t_gateway_us);

 private:
  void advance(double t_now_s);
  void complete(ServoSampleSi x);
  ImuSampleSi imu_near(double t_s);

  TelemetryAssemblerOptions o_;
  units::Unwrapper<std::uint32_t> clock_;
  bool reduced_ = false;
  std::deque<ServoSampleSi> pending_x_, ys_;
  std::deque<ImuSampleSi> imus_;
  ImuSampleSi last_imu_;
  std::optional<std::uint16_t> last_emitted_imu_index_;
  std::optional<std::uint16_t> last_x_seq_, last_imu_index_seen_;
  // Reduced mode: detail from the last full frames.
  ServoSampleSi detail_x_, detail_y_;
  ImuSampleSi detail_imu_;
  std::vector<TelemetrySample> done_;
  std::optional<TelemetrySample> latest_;
  AssemblerStats stats_;
};

// Wire → SI for one servo frame (no pairing); `t_device_s` as given.
GIMBAL_EXPORT ServoSampleSi to_si(const ServoState& s, double t_device_s) noexcept;
GIMBAL_EXPORT ImuSampleSi to_si(const ImuData& m, double t_device_s) noexcept;

}  // namespace gimbal
