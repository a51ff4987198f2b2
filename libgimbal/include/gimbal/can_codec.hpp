#pragma once
// The CAN side (classic CAN, 11-bit ids, 1 Mbit/s) between gateway, servos and IMU
// (docs/protocol.md, "CAN side"). Payloads are big-endian, signed values
// offset-binary, in the same field order as the UART records, so the gateway only
// swaps bytes. Records longer than 8 bytes (servo state: 17 B, IMU sample: 52 B)
// travel as chunks on consecutive ids: byte 0 is the low byte of the record's
// sample counter, bytes 1…7 the next 7 record bytes; the assemblers below put them
// back together and reject mixed or incomplete samples.
//
// Pure code: no I/O, no allocation; decoders are safe on any frame.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <gimbal/can_frame.hpp>
#include <gimbal/export.hpp>
#include <gimbal/protocol.hpp>
#include <imucal/error.hpp>

namespace gimbal {

// ---- identifiers (lower id wins arbitration: references first, then samples) ----
inline constexpr std::uint32_t kCanServoReferenceBase = 0x010;  // + servo; gateway → servo
inline constexpr std::uint32_t kCanServoParamBase = 0x020;      // + servo; gateway → servo
inline constexpr std::uint32_t kCanServoCommandBase = 0x030;    // + servo; gateway → servo
inline constexpr std::uint32_t kCanServoStateBase = 0x100;      // + 0x10·servo + chunk; servo → gateway
inline constexpr std::uint32_t kCanDefaultImuBase = 0x200;
// Relative to an IMU's base id (one IMU owns base…base+0x0F):
inline constexpr std::uint32_t kCanImuSampleOffset = 0x0;       // + chunk 0…7; IMU → gateway
inline constexpr std::uint32_t kCanImuCalDataOffset = 0x8;      // gateway → IMU
inline constexpr std::uint32_t kCanImuCalCommitOffset = 0x9;    // gateway → IMU
inline constexpr std::uint32_t kCanImuCalAckOffset = 0xA;       // IMU → gateway
inline constexpr std::uint32_t kCanImuCalReadOffset = 0xB;      // gateway → IMU
inline constexpr std::uint32_t kCanImuCalInfoOffset = 0xC;      // IMU → gateway
inline constexpr std::uint32_t kCanImuCalReadDataOffset = 0xD;  // IMU → gateway

inline constexpr std::size_t kCanChunkDataBytes = 7;
inline constexpr std::size_t kServoStateChunks = 3;  // ⌈17 / 7⌉
inline constexpr std::size_t kImuSampleChunks = 8;   // ⌈52 / 7⌉
inline constexpr std::size_t kCanCalDataBytes = 6;   // blob bytes per calibration data frame

// Where the IMU sits on the bus. Several IMUs share a bus with distinct bases.
struct CanLayout {
  std::uint32_t imu_base_id = kCanDefaultImuBase;
  // Empty when usable: base is a multiple of 0x10 in 0x200…0x7F0.
  GIMBAL_EXPORT std::string validate() const;
};

// Servo parameter registers written by the gateway on a (re)start.
enum class ServoParam : std::uint8_t {
  angle_kp_q16 = 0,
  angle_ki_q16 = 1,
  angle_kd_q16 = 2,
  angle_output_limit_permille = 3,
  rate_kp_q16 = 4,
  rate_ki_q16 = 5,
  rate_kd_q16 = 6,
  rate_output_limit_permille = 7,
};
GIMBAL_EXPORT std::string_view to_string(ServoParam v) noexcept;
GIMBAL_EXPORT std::optional<ServoParam> parse_servo_param(std::string_view s) noexcept;

enum class ServoCommand : std::uint8_t {
  hold = 0,   // stop following references, hold rate 0
  start = 1,  // apply the parameters written so far, reset integrators, follow references
};
GIMBAL_EXPORT std::string_view to_string(ServoCommand v) noexcept;
GIMBAL_EXPORT std::optional<ServoCommand> parse_servo_command(std::string_view s) noexcept;

enum class CanMessageKind : std::uint8_t {
  servo_reference,
  servo_param,
  servo_command,
  servo_state_chunk,
  imu_sample_chunk,
  imu_calibration_data,
  imu_calibration_commit,
  imu_calibration_ack,
  imu_calibration_read,       // read request: offset u16, length u8
  imu_calibration_info,       // answer's first frame: stored u16, capacity u16, crc u16
  imu_calibration_read_data,  // then the bytes, as ImuCalibrationData
};
GIMBAL_EXPORT std::string_view to_string(CanMessageKind v) noexcept;
GIMBAL_EXPORT std::optional<CanMessageKind> parse_can_message_kind(std::string_view s) noexcept;

struct CanAddress {
  CanMessageKind kind = CanMessageKind::servo_reference;
  ServoId servo = ServoId::x;  // for servo_* kinds
  std::uint8_t chunk = 0;      // for *_chunk kinds
  friend bool operator==(const CanAddress&, const CanAddress&) = default;
};

// What a frame is, by its id alone; nullopt for extended, remote or foreign ids.
GIMBAL_EXPORT std::optional<CanAddress> classify(const CanFrame& f, const CanLayout& layout = {}) noexcept;

struct ServoParamWrite {
  ServoParam param = ServoParam::angle_kp_q16;
  std::int32_t value = 0;
  friend bool operator==(const ServoParamWrite&, const ServoParamWrite&) = default;
};

struct ImuCalibrationData {
  std::uint16_t offset = 0;
  std::uint8_t length = 0;  // 1…6
  std::array<std::uint8_t, kCanCalDataBytes> data{};
  friend bool operator==(const ImuCalibrationData& a, const ImuCalibrationData& b) noexcept {
    if (a.offset != b.offset || a.length != b.length) return false;
    for (std::size_t i = 0; i < a.length && i < kCanCalDataBytes; ++i)
      if (a.data[i] != b.data[i]) return false;
    return true;
  }
};

// A read request: the IMU answers with ImuCalibrationInfo, then the bytes
// [offset, offset + length) that it holds as imu_calibration_read_data frames.
struct ImuCalibrationReadRequest {
  std::uint16_t offset = 0;
  std::uint8_t length = 0;  // 0…64
  friend bool operator==(const ImuCalibrationReadRequest&, const ImuCalibrationReadRequest&) = default;
};
struct ImuCalibrationInfo {
  std::uint16_t stored_bytes = 0;
  std::uint16_t capacity_bytes = 0;
  std::uint16_t stored_crc16 = 0;
  friend bool operator==(const ImuCalibrationInfo&, const ImuCalibrationInfo&) = default;
};

struct ImuCalibrationAck {
  std::uint8_t transfer_id = 0;
  AckStatus status = AckStatus::ok;
  friend bool operator==(const ImuCalibrationAck&, const ImuCalibrationAck&) = default;
};

// ---- encoders (throw std::invalid_argument on out-of-range arguments) ----
GIMBAL_EXPORT CanFrame encode_servo_reference(ServoId servo, const ServoReference& r);
GIMBAL_EXPORT CanFrame encode_servo_param(ServoId servo, const ServoParamWrite& p);
// The four register writes of one loop's ControllerParams, in register order.
GIMBAL_EXPORT std::array<CanFrame, 4> encode_controller_params(const ControllerParams& p);
GIMBAL_EXPORT CanFrame encode_servo_command(ServoId servo, ServoCommand c);
GIMBAL_EXPORT std::array<CanFrame, kServoStateChunks> encode_servo_state(ServoId servo, const ServoState& s);
GIMBAL_EXPORT std::array<CanFrame, kImuSampleChunks> encode_imu_sample(const ImuSample& s,
                                                                       const CanLayout& layout = {});
GIMBAL_EXPORT CanFrame encode_imu_calibration_data(const ImuCalibrationData& d, const CanLayout& layout = {});
GIMBAL_EXPORT CanFrame encode_imu_calibration_commit(const ImuCalibrationCommit& c,
                                                     const CanLayout& layout = {});
GIMBAL_EXPORT CanFrame encode_imu_calibration_ack(const ImuCalibrationAck& a, const CanLayout& layout = {});
GIMBAL_EXPORT CanFrame encode_imu_calibration_read(const ImuCalibrationReadRequest& r, const CanLayout& layout = {});
GIMBAL_EXPORT CanFrame encode_imu_calibration_info(const ImuCalibrationInfo& i, const CanLayout& layout = {});
GIMBAL_EXPORT CanFrame encode_imu_calibration_read_data(const ImuCalibrationData& d, const CanLayout& layout = {});

// ---- decoders: check dlc and enum values, not the id (use classify() for that) ----
// Errc::invalid_data on a wrong dlc, a remote frame or an unknown enum byte.
GIMBAL_EXPORT imucal::Result<ServoReference> decode_servo_reference(const CanFrame& f);
GIMBAL_EXPORT imucal::Result<ServoParamWrite> decode_servo_param(const CanFrame& f);
GIMBAL_EXPORT imucal::Result<ServoCommand> decode_servo_command(const CanFrame& f);
GIMBAL_EXPORT imucal::Result<ImuCalibrationData> decode_imu_calibration_data(const CanFrame& f);
GIMBAL_EXPORT imucal::Result<ImuCalibrationCommit> decode_imu_calibration_commit(const CanFrame& f);
GIMBAL_EXPORT imucal::Result<ImuCalibrationAck> decode_imu_calibration_ack(const CanFrame& f);
GIMBAL_EXPORT imucal::Result<ImuCalibrationReadRequest> decode_imu_calibration_read(const CanFrame& f);
GIMBAL_EXPORT imucal::Result<ImuCalibrationInfo> decode_imu_calibration_info(const CanFrame& f);
// imu_calibration_read_data frames have the layout of calibration data frames:
// decode them with decode_imu_calibration_data().

// A reassembled record and the receive time of its first chunk (the gateway stamps
// samples with that: CAN latency is small and steady, unlike the FTDI's).
template <class T>
struct Assembled {
  T record{};
  std::int64_t t_first_ns = 0;
};

struct AssemblerStats {
  std::uint64_t complete = 0;
  std::uint64_t incomplete = 0;  // samples abandoned: a chunk missing, out of order or mixed
  std::uint64_t malformed = 0;   // chunk with a wrong dlc or a bad enum byte
  friend bool operator==(const AssemblerStats&, const AssemblerStats&) = default;
};

namespace detail {
// Chunk reassembly shared by the servo and IMU assemblers.
class GIMBAL_EXPORT ChunkAssembler {
 public:
  ChunkAssembler(std::size_t record_bytes, std::size_t chunks) noexcept
      : record_bytes_(record_bytes), chunks_(chunks) {}
  // true when `chunk` completed the record in record().
  bool push(std::uint8_t chunk, const CanFrame& f) noexcept;
  std::span<const std::uint8_t> record() const noexcept { return {buf_.data(), record_bytes_}; }
  std::int64_t t_first_ns() const noexcept { return t_first_ns_; }
  const AssemblerStats& stats() const noexcept { return stats_; }
  void count_malformed() noexcept { ++stats_.malformed; }

 private:
  void abandon() noexcept;
  AssemblerStats stats_{};
  std::array<std::uint8_t, 8 * 7> buf_{};
  std::size_t record_bytes_;
  std::size_t chunks_;
  std::size_t next_ = 0;  // next chunk expected; 0 = idle
  std::uint8_t seq_lo_ = 0;
  std::int64_t t_first_ns_ = 0;
  bool orphan_ = false;  // chunks of a sample whose start was missed are counted once
  std::uint8_t orphan_seq_lo_ = 0;
};
}  // namespace detail

// Reassembles one servo's state chunks. Feed it every frame classify() maps to this
// servo's servo_state_chunk (others are ignored). Not thread-safe.
class GIMBAL_EXPORT ServoStateAssembler {
 public:
  explicit ServoStateAssembler(ServoId servo) noexcept : servo_(servo) {}
  std::optional<Assembled<ServoState>> push(const CanFrame& f) noexcept;
  const AssemblerStats& stats() const noexcept { return chunks_.stats(); }

 private:
  ServoId servo_;
  detail::ChunkAssembler chunks_{17, kServoStateChunks};
};

class GIMBAL_EXPORT ImuSampleAssembler {
 public:
  explicit ImuSampleAssembler(const CanLayout& layout = {}) noexcept : layout_(layout) {}
  std::optional<Assembled<ImuSample>> push(const CanFrame& f) noexcept;
  const AssemblerStats& stats() const noexcept { return chunks_.stats(); }

 private:
  CanLayout layout_;
  detail::ChunkAssembler chunks_{52, kImuSampleChunks};
};

}  // namespace gimbal
