#pragma once
// The messages of the PC ⇄ gateway UART link and the device records they carry,
// as plain values in raw wire units (docs/protocol.md has the byte tables).
// Pure vocabulary: no I/O, no allocation. Framing lives in <gimbal/frame_codec.hpp>,
// the CAN side in <gimbal/can_codec.hpp>, conversion to SI in <gimbal/units.hpp>.
//
// Units used in names: `_ticks` encoder counts (4096 per revolution, single turn),
// `_mdeg` millidegrees, `_mdeg_s` millidegrees per second, `_ddeg_s` decidegrees
// per second, `_ma` milliamperes, `_permille` PWM duty in 1/1000 (sign = direction),
// `_lsb` the sensor's own integer counts, `_cpa` 0.01 Pa, `_cdeg_c` 0.01 °C,
// `_us` microseconds of the named clock (32-bit, wraps every 71.6 min), `_q16`
// signed Q16.16 fixed point in the servo firmware's own gain units, `_bps` bit/s.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>
#include <variant>

#include <gimbal/export.hpp>

namespace gimbal {

// Major version of the byte layout; a frame with another version is rejected.
inline constexpr std::uint8_t kProtocolVersion = 1;

enum class ServoId : std::uint8_t {
  x = 0,  // outer axis (θ_out)
  y = 1,  // inner axis (θ_in)
};

// Numbering is the run log's `x_control_mode` column (0 none, 1 angle, 2 rate, 3 PWM).
enum class ControlMode : std::uint8_t {
  none = 0,   // not driven; reference value ignored (0 on the wire)
  angle = 1,  // value in mdeg, target angle in [0, 360000)
  rate = 2,   // value in mdeg/s
  pwm = 3,    // value in permille, −1000…1000
};

// What the gateway streams up (docs/protocol.md, "Telemetry modes").
enum class TelemetryMode : std::uint8_t {
  full = 0,     // every servo and IMU sample at the device rate; needs ≥ 500 kbaud
  reduced = 1,  // ReducedSample at half the device rate + full frames at 5 Hz; fits 115200
  off = 2,      // GatewayStatus only
};

enum class ControllerLoop : std::uint8_t { angle = 0, rate = 1 };

// The gateway's reference watchdog (docs/protocol.md, "Reference watchdog").
enum class WatchdogState : std::uint8_t {
  off = 0,      // timeout 0: nothing is watched
  idle = 1,     // no control session since power-up, or none started since the last trip
  armed = 2,    // references (or keep-alives of their session) arrive within the timeout
  tripped = 3,  // none came for the timeout: the servos were stopped (rate 0) and hold
};

// The IMU's calibrated output (docs/protocol.md, "Calibrated IMU output").
enum class ImuOutputState : std::uint8_t {
  off = 0,                  // not asked for
  streaming = 1,            // imu_calibrated follows every imu_data
  no_calibration = 2,       // asked for, but the IMU stores no blob
  invalid_calibration = 3,  // the stored blob fails its own check (CRC, layout, version)
  not_full_telemetry = 4,   // asked for, blob valid, but the link is not in full telemetry
};

enum class AckStatus : std::uint8_t {
  ok = 0,
  bad_length = 1,   // payload length does not match the type
  bad_value = 2,    // a field is out of range (unknown enum, baud not supported)
  unsupported = 3,  // unknown message type
  busy = 4,         // the gateway cannot take it now (upload in progress, CAN bus-off)
};

// Type byte of a UART frame. Bit 7 gives the direction: clear PC → gateway, set gateway → PC.
// Each type is its own sequence stream (servo X and Y telemetry are distinct types for that).
enum class MessageType : std::uint8_t {
  hello = 0x01,
  link_config = 0x02,
  watchdog_config = 0x03,
  keep_alive = 0x04,
  reference = 0x10,
  controller_params = 0x11,
  imu_calibration_chunk = 0x12,
  imu_calibration_commit = 0x13,
  square_wave_test = 0x14,
  imu_calibration_read = 0x15,
  imu_output_config = 0x16,
  gateway_info = 0x81,
  ack = 0x82,
  gateway_status = 0x83,
  watchdog_status = 0x84,
  imu_calibration_readback = 0x85,
  imu_output_status = 0x86,
  servo_x_telemetry = 0x90,
  servo_y_telemetry = 0x91,
  imu_data = 0x92,
  reduced_sample = 0x93,
  imu_calibrated = 0x94,
};

GIMBAL_EXPORT std::string_view to_string(ServoId v) noexcept;
GIMBAL_EXPORT std::string_view to_string(ControlMode v) noexcept;
GIMBAL_EXPORT std::string_view to_string(TelemetryMode v) noexcept;
GIMBAL_EXPORT std::string_view to_string(ControllerLoop v) noexcept;
GIMBAL_EXPORT std::string_view to_string(AckStatus v) noexcept;
GIMBAL_EXPORT std::string_view to_string(WatchdogState v) noexcept;
GIMBAL_EXPORT std::string_view to_string(ImuOutputState v) noexcept;
GIMBAL_EXPORT std::string_view to_string(MessageType v) noexcept;
GIMBAL_EXPORT std::optional<ServoId> parse_servo_id(std::string_view s) noexcept;
GIMBAL_EXPORT std::optional<ControlMode> parse_control_mode(std::string_view s) noexcept;
GIMBAL_EXPORT std::optional<TelemetryMode> parse_telemetry_mode(std::string_view s) noexcept;
GIMBAL_EXPORT std::optional<ControllerLoop> parse_controller_loop(std::string_view s) noexcept;
GIMBAL_EXPORT std::optional<AckStatus> parse_ack_status(std::string_view s) noexcept;
GIMBAL_EXPORT std::optional<WatchdogState> parse_watchdog_state(std::string_view s) noexcept;
GIMBAL_EXPORT std::optional<MessageType> parse_message_type(std::string_view s) noexcept;

// Wire byte → enum; nullopt for values this version does not define.
GIMBAL_EXPORT std::optional<MessageType> message_type_from_byte(std::uint8_t b) noexcept;

// ---- Device records (what a servo / the IMU produce; the CAN side carries them) ----

// One servo reference. `value` unit depends on `mode` (see ControlMode).
struct ServoReference {
  ControlMode mode = ControlMode::none;
  std::int32_t value = 0;
  friend bool operator==(const ServoReference&, const ServoReference&) = default;
};

// One servo sample, as the servo measures it at its control rate (250 Hz).
struct ServoState {
  std::uint16_t sample_seq = 0;      // the servo's own sample counter (wraps)
  std::uint16_t position_ticks = 0;  // encoder, 0…4095, single turn
  std::int32_t rate_mdeg_s = 0;
  std::int16_t current_ma = 0;
  std::int16_t pwm_permille = 0;
  ServoReference reference;  // echo of the reference the controller used for this sample
  friend bool operator==(const ServoState&, const ServoState&) = default;
};

using Vec3Lsb = std::array<std::int16_t, 3>;  // x, y, z in the sensor's counts

// One IMU sample. Sensor names are the run log's (gyr1 L3G4200D, gyr2 MPU-6050 gyro,
// acc1 MPU-6050 accel, acc2 LIS331DLH, comp HMC5883L).
struct ImuSample {
  std::uint16_t data_index = 0;  // the IMU's own sample counter (log column imu_data_index)
  std::uint32_t t_imu_us = 0;    // the IMU's clock at sampling
  Vec3Lsb gyr1_lsb{};
  Vec3Lsb gyr2_lsb{};
  Vec3Lsb acc1_lsb{};
  Vec3Lsb acc2_lsb{};
  Vec3Lsb comp_lsb{};
  std::int16_t temp_l3g4200d_lsb = 0;  // −1 °C per LSB, offset set by the chip
  std::int16_t temp_mpu6050_lsb = 0;   // T = lsb/340 + 36.53 °C
  std::int16_t abs_p_temp_cdeg_c = 0;
  std::int16_t diff_p_temp_cdeg_c = 0;
  std::int32_t abs_p_cpa = 0;
  std::int32_t diff_p_cpa = 0;
  friend bool operator==(const ImuSample&, const ImuSample&) = default;
};

// ---- PC → gateway ----

// Asks the gateway for GatewayInfo. Empty payload.
struct Hello {
  friend bool operator==(const Hello&, const Hello&) = default;
};

// Switches baud and telemetry. The gateway acks at the old baud, then switches
// after its TX buffer drained; the PC reopens the port at the new baud.
struct LinkConfig {
  std::uint32_t baud_bps = 115200;
  TelemetryMode telemetry = TelemetryMode::reduced;
  friend bool operator==(const LinkConfig&, const LinkConfig&) = default;
};

// Sets the gateway's reference watchdog (or, with kWatchdogQuery, only asks for
// its state); sent by the host at connect, answered by Ack and then a WatchdogStatus. When no Reference (nor a KeepAlive of the same
// control session) arrives for `reference_timeout_ms` while the servos are driven,
// the gateway commands rate 0, then hold. 0 turns the watchdog off. The gateway
// acks bad_value outside 0 or kMinReferenceTimeoutMs…kMaxReferenceTimeoutMs.
inline constexpr std::uint16_t kDefaultReferenceTimeoutMs = 250;
inline constexpr std::uint16_t kMinReferenceTimeoutMs = 20;
inline constexpr std::uint16_t kMaxReferenceTimeoutMs = 10000;
// As reference_timeout_ms: change nothing, only report (Ack, then WatchdogStatus).
inline constexpr std::uint16_t kWatchdogQuery = 0xFFFF;
struct WatchdogConfig {
  std::uint16_t reference_timeout_ms = kDefaultReferenceTimeoutMs;
  friend bool operator==(const WatchdogConfig&, const WatchdogConfig&) = default;
};

// "The controller of this session is alive": re-arms the watchdog like a Reference
// when `config_counter` is the one of the gateway's current control session, and is
// ignored otherwise (a new host cannot keep a dead controller's motion going). It
// never restarts tripped servos: only a Reference does. Not answered.
struct KeepAlive {
  std::uint8_t config_counter = 0;
  friend bool operator==(const KeepAlive&, const KeepAlive&) = default;
};

// Sent every control tick. `config_counter` is the seed's config pulse made robust:
// the PC picks a new value at every (re)start of a control session; when the
// gateway sees it change (or after its own power-up), it (re)configures the servos
// with the last ControllerParams before forwarding references. A counter rather than
// a one-frame pulse, so losing the first frame of a session cannot hide the restart.
struct Reference {
  std::uint8_t config_counter = 0;
  ServoReference x;
  ServoReference y;
  friend bool operator==(const Reference&, const Reference&) = default;
};

struct ControllerParams {
  ServoId servo = ServoId::x;
  ControllerLoop loop = ControllerLoop::angle;
  std::int32_t kp_q16 = 0;
  std::int32_t ki_q16 = 0;
  std::int32_t kd_q16 = 0;
  std::uint16_t output_limit_permille = 1000;
  friend bool operator==(const ControllerParams&, const ControllerParams&) = default;
};

inline constexpr std::size_t kMaxCalibrationChunkBytes = 64;
// Largest calibration blob a transfer may carry (offset and total are 16-bit).
inline constexpr std::size_t kMaxCalibrationBlobBytes = 4096;

// One piece of an opaque calibration blob for the IMU (its layout is the IMU
// firmware's). Chunks may come in any order and be repeated; Commit ends the transfer.
struct ImuCalibrationChunk {
  std::uint8_t transfer_id = 0;
  std::uint16_t total_bytes = 0;
  std::uint16_t offset = 0;
  std::uint8_t length = 0;  // bytes used in `data`, 1…kMaxCalibrationChunkBytes
  std::array<std::uint8_t, kMaxCalibrationChunkBytes> data{};
  friend bool operator==(const ImuCalibrationChunk& a, const ImuCalibrationChunk& b) noexcept {
    if (a.transfer_id != b.transfer_id || a.total_bytes != b.total_bytes || a.offset != b.offset ||
        a.length != b.length)
      return false;
    for (std::size_t i = 0; i < a.length && i < kMaxCalibrationChunkBytes; ++i)
      if (a.data[i] != b.data[i]) return false;
    return true;
  }
};

// Ends a transfer: the IMU checks total and CRC-16/CCITT-FALSE of the whole blob,
// then stores it; the gateway answers with Ack (ok, or bad_value on mismatch).
struct ImuCalibrationCommit {
  std::uint8_t transfer_id = 0;
  std::uint16_t total_bytes = 0;
  std::uint16_t blob_crc16 = 0;
  friend bool operator==(const ImuCalibrationCommit&, const ImuCalibrationCommit&) = default;
};

// Asks for part of the blob the IMU stores (and its size, capacity and CRC):
// answered by ImuCalibrationReadback. length 0 asks for the header only.
struct ImuCalibrationRead {
  std::uint8_t transfer_id = 0;
  std::uint16_t offset = 0;
  std::uint8_t length = 0;  // 0…kMaxCalibrationChunkBytes
  friend bool operator==(const ImuCalibrationRead&, const ImuCalibrationRead&) = default;
};

// What the IMU stores: its size (0: no calibration), the storage's capacity, the
// CRC-16/CCITT-FALSE of the stored blob, and the bytes [offset, offset + length) asked
// for (fewer past its end).
struct ImuCalibrationReadback {
  std::uint8_t transfer_id = 0;
  std::uint16_t stored_bytes = 0;
  std::uint16_t capacity_bytes = 0;
  std::uint16_t stored_crc16 = 0;
  std::uint16_t offset = 0;
  std::uint8_t length = 0;  // bytes used in `data`, 0…kMaxCalibrationChunkBytes
  std::array<std::uint8_t, kMaxCalibrationChunkBytes> data{};
  friend bool operator==(const ImuCalibrationReadback& a, const ImuCalibrationReadback& b) noexcept {
    if (a.transfer_id != b.transfer_id || a.stored_bytes != b.stored_bytes || a.capacity_bytes != b.capacity_bytes ||
        a.stored_crc16 != b.stored_crc16 || a.offset != b.offset || a.length != b.length)
      return false;
    for (std::size_t i = 0; i < a.length && i < kMaxCalibrationChunkBytes; ++i)
      if (a.data[i] != b.data[i]) return false;
    return true;
  }
};

// Sensor indices of the calibration blob (imucal::known_sensors(): 0 acc1, 1 acc2,
// 2 gyr1, 3 gyr2, 4 comp) as the calibrated output names them; kNoSensor: the
// selected sensor is not in the stored blob, its values are NaN.
inline constexpr std::uint8_t kImuSensorAcc1 = 0;
inline constexpr std::uint8_t kImuSensorAcc2 = 1;
inline constexpr std::uint8_t kImuSensorGyr1 = 2;
inline constexpr std::uint8_t kImuSensorGyr2 = 3;
inline constexpr std::uint8_t kNoSensor = 0xF;

// Switches the IMU's calibrated output on or off and selects which gyroscope and
// which accelerometer it carries (one of each: what fits the link budget at
// 500 kbaud). Answered by Ack (bad_value for other values), then ImuOutputStatus.
struct ImuOutputConfig {
  bool calibrated = false;
  std::uint8_t gyro_sensor = kImuSensorGyr1;   // kImuSensorGyr1 or kImuSensorGyr2
  std::uint8_t accel_sensor = kImuSensorAcc1;  // kImuSensorAcc1 or kImuSensorAcc2
  friend bool operator==(const ImuOutputConfig&, const ImuOutputConfig&) = default;
};

// The gateway's built-in test reference (seed): a square wave between min and max
// whose period shrinks linearly from `period_start_ms` to `period_end_ms` over
// `total_ms`, the first period 2 s longer so the servo settles; run `repeats` times.
struct SquareWaveTest {
  std::uint8_t servo_mask = 0;  // bit 0 servo X, bit 1 servo Y
  ControlMode mode = ControlMode::angle;
  std::int32_t min_value = 0;  // unit per `mode`
  std::int32_t max_value = 0;
  std::uint16_t period_start_ms = 0;
  std::uint16_t period_end_ms = 0;
  std::uint32_t total_ms = 0;
  std::uint8_t repeats = 1;
  friend bool operator==(const SquareWaveTest&, const SquareWaveTest&) = default;
};

// ---- gateway → PC ----

struct GatewayInfo {
  std::uint8_t protocol_version = kProtocolVersion;
  std::uint8_t firmware_major = 0;
  std::uint8_t firmware_minor = 0;
  std::uint8_t firmware_patch = 0;
  std::uint32_t baud_bps = 115200;
  TelemetryMode telemetry = TelemetryMode::reduced;
  std::uint16_t rx_buffer_bytes = 0;  // sizes of the gateway's UART ring buffers
  std::uint16_t tx_buffer_bytes = 0;
  friend bool operator==(const GatewayInfo&, const GatewayInfo&) = default;
};

struct Ack {
  MessageType acked_type = MessageType::hello;
  std::uint8_t acked_seq = 0;
  AckStatus status = AckStatus::ok;
  friend bool operator==(const Ack&, const Ack&) = default;
};

// Sent at 1 Hz in every mode. Counters are cumulative since gateway power-up and wrap.
struct GatewayStatus {
  std::uint32_t t_gateway_us = 0;
  std::uint8_t config_counter = 0;   // last value seen in Reference
  std::uint16_t restarts_seen = 0;   // config_counter changes (servo reconfigurations)
  std::uint16_t uart_rx_corrupt = 0;  // downlink frames failing version/length/CRC
  std::uint16_t uart_rx_overruns = 0;  // bytes lost to a full RX ring
  std::uint16_t uart_tx_dropped = 0;   // uplink frames dropped for a full TX buffer
  std::uint8_t can_rx_error_count = 0;  // the controller's REC
  std::uint8_t can_tx_error_count = 0;  // TEC
  std::uint8_t can_bus_off_count = 0;
  std::uint16_t can_lost_x = 0;    // gaps in servo X sample_seq seen on CAN
  std::uint16_t can_lost_y = 0;
  std::uint16_t can_lost_imu = 0;  // gaps in the IMU data_index, incomplete samples
  friend bool operator==(const GatewayStatus&, const GatewayStatus&) = default;
};

// The watchdog's state: after the Ack of every WatchdogConfig, at once when it
// trips, and when a Reference re-arms it after a trip. Not periodic.
struct WatchdogStatus {
  std::uint32_t t_gateway_us = 0;
  std::uint16_t reference_timeout_ms = 0;  // in force; 0: off
  WatchdogState state = WatchdogState::idle;
  std::uint16_t trips = 0;                 // since power-up, wrapping
  // Gateway time since the last Reference or accepted KeepAlive, saturated;
  // 0xFFFF: none since power-up.
  std::uint16_t since_contact_ms = 0xFFFF;
  friend bool operator==(const WatchdogStatus&, const WatchdogStatus&) = default;
};

// What the IMU's calibrated output does: after the Ack of every ImuOutputConfig,
// after the Ack of every imu_calibration_commit, and when the telemetry mode changes.
struct ImuOutputStatus {
  bool calibrated = false;  // asked for
  ImuOutputState state = ImuOutputState::off;
  std::uint8_t gyro_sensor = kNoSensor;  // as streamed: kNoSensor when not in the blob
  std::uint8_t accel_sensor = kNoSensor;
  std::uint16_t blob_crc16 = 0;  // CRC of the stored blob the values come from (0: none stored)
  friend bool operator==(const ImuOutputStatus&, const ImuOutputStatus&) = default;
};

// Calibrated values of one IMU sample (the imu_data frame with the same
// data_index), computed by the IMU in float32 with its stored blob
// (CalibrationBlob::apply). Full telemetry only.
struct ImuCalibrated {
  std::uint16_t data_index = 0;
  std::uint8_t gyro_sensor = kNoSensor;  // kNoSensor: not in the blob, values NaN
  std::uint8_t accel_sensor = kNoSensor;
  std::array<float, 3> gyro_rad_s{};
  std::array<float, 3> accel_m_s2{};
  friend bool operator==(const ImuCalibrated&, const ImuCalibrated&) = default;
};

// One servo sample as forwarded up: type servo_x_telemetry or servo_y_telemetry.
struct ServoTelemetry {
  ServoId servo = ServoId::x;  // not in the payload: selects the type byte
  std::uint32_t t_gateway_us = 0;  // gateway clock when the sample's first CAN frame arrived
  ServoState state;
  friend bool operator==(const ServoTelemetry&, const ServoTelemetry&) = default;
};

struct ImuData {
  std::uint32_t t_gateway_us = 0;  // gateway clock when the sample's first CAN frame arrived
  std::uint16_t sent_data_set_num = 0;  // complete IMU samples counted by the gateway
  ImuSample sample;
  friend bool operator==(const ImuData&, const ImuData&) = default;
};

// Reduced mode: both servos and every IMU triad in one frame at half the device
// rate (the gateway forwards servo X samples with even sample_seq, each with the
// latest servo Y and IMU sample). Times are relative to `t_gateway_us` (servo X),
// saturated to ±32.767 ms; rates saturated to ±3276.7 deg/s.
struct ReducedSample {
  std::uint32_t t_gateway_us = 0;  // servo X sample time
  std::uint16_t x_sample_seq = 0;
  std::uint16_t y_sample_seq = 0;
  std::int16_t y_dt_us = 0;  // servo Y sample time − t_gateway_us
  std::uint16_t x_position_ticks = 0;
  std::uint16_t y_position_ticks = 0;
  std::int16_t x_rate_ddeg_s = 0;
  std::int16_t y_rate_ddeg_s = 0;
  std::uint16_t imu_data_index = 0;
  std::int16_t imu_dt_us = 0;  // IMU sample time (gateway clock) − t_gateway_us
  Vec3Lsb gyr1_lsb{};
  Vec3Lsb gyr2_lsb{};
  Vec3Lsb acc1_lsb{};
  Vec3Lsb acc2_lsb{};
  Vec3Lsb comp_lsb{};
  friend bool operator==(const ReducedSample&, const ReducedSample&) = default;
};

using Message = std::variant<Hello, LinkConfig, Reference, ControllerParams, ImuCalibrationChunk, ImuCalibrationCommit,
                             SquareWaveTest, GatewayInfo, Ack, GatewayStatus, ServoTelemetry, ImuData, ReducedSample,
                             WatchdogConfig, KeepAlive, WatchdogStatus, ImuCalibrationRead, ImuCalibrationReadback,
                             ImuOutputConfig, ImuOutputStatus, ImuCalibrated>;

// The type byte a message is sent with.
GIMBAL_EXPORT MessageType message_type(const Message& m) noexcept;

// true for types the PC sends (bit 7 clear).
constexpr bool is_downlink(MessageType t) noexcept { return (static_cast<std::uint8_t>(t) & 0x80u) == 0; }

// Payload size on the UART for a type; for imu_calibration_chunk and _readback the largest one.
// nullopt for bytes that are no type of this version.
constexpr std::optional<std::size_t> payload_size(MessageType t) noexcept {
  switch (t) {
    case MessageType::hello: return 0;
    case MessageType::link_config: return 5;
    case MessageType::watchdog_config: return 2;
    case MessageType::keep_alive: return 1;
    case MessageType::reference: return 11;
    case MessageType::controller_params: return 16;
    case MessageType::imu_calibration_chunk: return 5 + kMaxCalibrationChunkBytes;
    case MessageType::imu_calibration_commit: return 5;
    case MessageType::square_wave_test: return 19;
    case MessageType::imu_calibration_read: return 4;
    case MessageType::imu_calibration_readback: return 9 + kMaxCalibrationChunkBytes;
    case MessageType::imu_output_config:
      return 3;
    case MessageType::imu_output_status:
      return 6;
    case MessageType::imu_calibrated:
      return 27;
    case MessageType::gateway_info: return 13;
    case MessageType::ack: return 3;
    case MessageType::gateway_status: return 22;
    case MessageType::watchdog_status: return 11;
    case MessageType::servo_x_telemetry:
    case MessageType::servo_y_telemetry: return 21;
    case MessageType::imu_data: return 58;
    case MessageType::reduced_sample: return 52;
  }
  return std::nullopt;
}

// The gateway's reduced-mode rule in one place: servo X's sample as the time base,
// the latest Y and IMU samples beside it; rates rounded to 0.1 deg/s and times
// saturated to the int16 range (see ReducedSample).
GIMBAL_EXPORT ReducedSample make_reduced_sample(const ServoTelemetry& x, const ServoTelemetry& y,
                                                const ImuData& imu) noexcept;

}  // namespace gimbal
