#include <gimbal/frame_codec.hpp>

#include <bit>
#include <cstring>
#include <stdexcept>

#include "codec/records.hpp"
#include "codec/wire.hpp"

namespace gimbal {

namespace {

using detail::LeReader;
using detail::LeWriter;
using imucal::Errc;
using imucal::fail;

constexpr std::array<std::uint16_t, 256> make_crc_table() {
  std::array<std::uint16_t, 256> t{};
  for (unsigned i = 0; i < 256; ++i) {
    auto c = static_cast<std::uint16_t>(i << 8);
    for (int b = 0; b < 8; ++b)
      c = static_cast<std::uint16_t>((c & 0x8000u) ? (c << 1) ^ 0x1021u : c << 1);
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_crc_table();

constexpr std::uint16_t kNoSeq = 0x100;

// A known type must have its own length, so a false sync in noise is usually
// rejected at once instead of holding back the frames behind it until `len`
// bytes have arrived. Unknown types may have any length up to the maximum.
constexpr std::array<std::uint8_t, 256> make_length_table() {
  std::array<std::uint8_t, 256> t{};
  for (unsigned b = 0; b < 256; ++b) {
    t[b] = 0xFF;  // any length
    for (auto type : {MessageType::hello, MessageType::link_config, MessageType::watchdog_config,
                      MessageType::keep_alive, MessageType::watchdog_status, MessageType::reference,
                      MessageType::controller_params, MessageType::imu_calibration_commit,
                      MessageType::square_wave_test, MessageType::gateway_info, MessageType::ack,
                      MessageType::gateway_status, MessageType::servo_x_telemetry,
                      MessageType::servo_y_telemetry, MessageType::imu_data, MessageType::reduced_sample,
                      MessageType::imu_calibration_read})
      if (static_cast<std::uint8_t>(type) == b) t[b] = static_cast<std::uint8_t>(*payload_size(type));
    for (auto type : {MessageType::imu_output_config, MessageType::imu_output_status, MessageType::imu_calibrated})
      if (static_cast<std::uint8_t>(type) == b) t[b] = static_cast<std::uint8_t>(*payload_size(type));
  }
  return t;
}
constexpr auto kLengthOfType = make_length_table();

constexpr bool length_plausible(std::uint8_t type, std::size_t len) noexcept {
  if (len > kMaxPayloadBytes) return false;
  if (type == static_cast<std::uint8_t>(MessageType::imu_calibration_chunk))
    return len > 5 && len <= *payload_size(MessageType::imu_calibration_chunk);
  if (type == static_cast<std::uint8_t>(MessageType::imu_calibration_readback))
    return len >= 9 && len <= *payload_size(MessageType::imu_calibration_readback);
  return kLengthOfType[type] == 0xFF || kLengthOfType[type] == len;
}

// The gyroscope and accelerometer a calibrated output may carry; kNoSensor only as
// an answer (the blob lacks the selected one).
constexpr bool valid_output_sensors(std::uint8_t gyro, std::uint8_t accel, bool allow_none) noexcept {
  const bool g = gyro == kImuSensorGyr1 || gyro == kImuSensorGyr2 || (allow_none && gyro == kNoSensor);
  const bool a = accel == kImuSensorAcc1 || accel == kImuSensorAcc2 || (allow_none && accel == kNoSensor);
  return g && a;
}

struct PayloadWriter {
  LeWriter& w;
  void operator()(const Hello&) const {}
  void operator()(const LinkConfig& m) const {
    w.u32(m.baud_bps);
    w.u8(static_cast<std::uint8_t>(m.telemetry));
  }
  void operator()(const Reference& m) const {
    w.u8(m.config_counter);
    detail::write_reference(w, m.x);
    detail::write_reference(w, m.y);
  }
  void operator()(const ControllerParams& m) const {
    w.u8(static_cast<std::uint8_t>(m.servo));
    w.u8(static_cast<std::uint8_t>(m.loop));
    w.i32(m.kp_q16);
    w.i32(m.ki_q16);
    w.i32(m.kd_q16);
    w.u16(m.output_limit_permille);
  }
  void operator()(const ImuCalibrationChunk& m) const {
    if (m.length == 0 || m.length > kMaxCalibrationChunkBytes)
      throw std::invalid_argument("ImuCalibrationChunk: length must be 1..64");
    if (std::size_t{m.offset} + m.length > m.total_bytes || m.total_bytes > kMaxCalibrationBlobBytes)
      throw std::invalid_argument("ImuCalibrationChunk: offset + length must be <= total_bytes <= 4096");
    w.u8(m.transfer_id);
    w.u16(m.total_bytes);
    w.u16(m.offset);
    w.bytes(std::span<const std::uint8_t>(m.data.data(), m.length));
  }
  void operator()(const ImuCalibrationCommit& m) const {
    w.u8(m.transfer_id);
    w.u16(m.total_bytes);
    w.u16(m.blob_crc16);
  }
  void operator()(const ImuCalibrationRead& m) const {
    if (m.length > kMaxCalibrationChunkBytes) throw std::invalid_argument("ImuCalibrationRead: length must be 0..64");
    w.u8(m.transfer_id);
    w.u16(m.offset);
    w.u8(m.length);
  }
  void operator()(const ImuCalibrationReadback& m) const {
    if (m.length > kMaxCalibrationChunkBytes)
      throw std::invalid_argument("ImuCalibrationReadback: length must be 0..64");
    w.u8(m.transfer_id);
    w.u16(m.stored_bytes);
    w.u16(m.capacity_bytes);
    w.u16(m.stored_crc16);
    w.u16(m.offset);
    w.bytes(std::span<const std::uint8_t>(m.data.data(), m.length));
  }
  void operator()(const SquareWaveTest& m) const {
    w.u8(m.servo_mask);
    w.u8(static_cast<std::uint8_t>(m.mode));
    w.i32(m.min_value);
    w.i32(m.max_value);
    w.u16(m.period_start_ms);
    w.u16(m.period_end_ms);
    w.u32(m.total_ms);
    w.u8(m.repeats);
  }
  void operator()(const GatewayInfo& m) const {
    w.u8(m.protocol_version);
    w.u8(m.firmware_major);
    w.u8(m.firmware_minor);
    w.u8(m.firmware_patch);
    w.u32(m.baud_bps);
    w.u8(static_cast<std::uint8_t>(m.telemetry));
    w.u16(m.rx_buffer_bytes);
    w.u16(m.tx_buffer_bytes);
  }
  void operator()(const Ack& m) const {
    w.u8(static_cast<std::uint8_t>(m.acked_type));
    w.u8(m.acked_seq);
    w.u8(static_cast<std::uint8_t>(m.status));
  }
  void operator()(const GatewayStatus& m) const {
    w.u32(m.t_gateway_us);
    w.u8(m.config_counter);
    w.u16(m.restarts_seen);
    w.u16(m.uart_rx_corrupt);
    w.u16(m.uart_rx_overruns);
    w.u16(m.uart_tx_dropped);
    w.u8(m.can_rx_error_count);
    w.u8(m.can_tx_error_count);
    w.u8(m.can_bus_off_count);
    w.u16(m.can_lost_x);
    w.u16(m.can_lost_y);
    w.u16(m.can_lost_imu);
  }
  void operator()(const WatchdogConfig& m) const { w.u16(m.reference_timeout_ms); }
  void operator()(const KeepAlive& m) const { w.u8(m.config_counter); }
  void operator()(const WatchdogStatus& m) const {
    w.u32(m.t_gateway_us);
    w.u16(m.reference_timeout_ms);
    w.u8(static_cast<std::uint8_t>(m.state));
    w.u16(m.trips);
    w.u16(m.since_contact_ms);
  }
  void operator()(const ImuOutputConfig& m) const {
    if (!valid_output_sensors(m.gyro_sensor, m.accel_sensor, false))
      throw std::invalid_argument("ImuOutputConfig: gyro_sensor must be 2 or 3, accel_sensor 0 or 1");
    w.u8(m.calibrated ? 1 : 0);
    w.u8(m.gyro_sensor);
    w.u8(m.accel_sensor);
  }
  void operator()(const ImuOutputStatus& m) const {
    w.u8(m.calibrated ? 1 : 0);
    w.u8(static_cast<std::uint8_t>(m.state));
    w.u8(m.gyro_sensor);
    w.u8(m.accel_sensor);
    w.u16(m.blob_crc16);
  }
  void operator()(const ImuCalibrated& m) const {
    if (!valid_output_sensors(m.gyro_sensor, m.accel_sensor, true))
      throw std::invalid_argument("ImuCalibrated: gyro_sensor must be 2, 3 or 15, accel_sensor 0, 1 or 15");
    w.u16(m.data_index);
    w.u8(static_cast<std::uint8_t>(m.gyro_sensor | (m.accel_sensor << 4)));
    for (float v : m.gyro_rad_s) w.u32(std::bit_cast<std::uint32_t>(v));
    for (float v : m.accel_m_s2) w.u32(std::bit_cast<std::uint32_t>(v));
  }
  void operator()(const ServoTelemetry& m) const {
    w.u32(m.t_gateway_us);
    detail::write_servo_state(w, m.state);
  }
  void operator()(const ImuData& m) const {
    w.u32(m.t_gateway_us);
    w.u16(m.sent_data_set_num);
    detail::write_imu_sample(w, m.sample);
  }
  void operator()(const ReducedSample& m) const {
    w.u32(m.t_gateway_us);
    w.u16(m.x_sample_seq);
    w.u16(m.y_sample_seq);
    w.i16(m.y_dt_us);
    w.u16(m.x_position_ticks);
    w.u16(m.y_position_ticks);
    w.i16(m.x_rate_ddeg_s);
    w.i16(m.y_rate_ddeg_s);
    w.u16(m.imu_data_index);
    w.i16(m.imu_dt_us);
    detail::write_vec3(w, m.gyr1_lsb);
    detail::write_vec3(w, m.gyr2_lsb);
    detail::write_vec3(w, m.acc1_lsb);
    detail::write_vec3(w, m.acc2_lsb);
    detail::write_vec3(w, m.comp_lsb);
  }
};

imucal::Result<Message> bad_value(MessageType t, const char* what) {
  return fail(Errc::invalid_data, std::string(to_string(t)) + ": " + what);
}

imucal::Result<Message> decode_known(MessageType t, LeReader& r) {
  switch (t) {
    case MessageType::hello:
      return Hello{};
    case MessageType::link_config: {
      LinkConfig m;
      m.baud_bps = r.u32();
      const std::uint8_t mode = r.u8();
      if (mode > 2) return bad_value(t, "unknown telemetry mode");
      m.telemetry = static_cast<TelemetryMode>(mode);
      return m;
    }
    case MessageType::watchdog_config: {
      WatchdogConfig m;
      m.reference_timeout_ms = r.u16();
      return m;
    }
    case MessageType::keep_alive: {
      KeepAlive m;
      m.config_counter = r.u8();
      return m;
    }
    case MessageType::watchdog_status: {
      WatchdogStatus m;
      m.t_gateway_us = r.u32();
      m.reference_timeout_ms = r.u16();
      const std::uint8_t state = r.u8();
      if (state > 3) return bad_value(t, "unknown watchdog state");
      m.state = static_cast<WatchdogState>(state);
      m.trips = r.u16();
      m.since_contact_ms = r.u16();
      return m;
    }
    case MessageType::imu_output_config: {
      ImuOutputConfig m;
      const std::uint8_t on = r.u8();
      if (on > 1) return bad_value(t, "calibrated not 0 or 1");
      m.calibrated = on == 1;
      m.gyro_sensor = r.u8();
      m.accel_sensor = r.u8();
      if (!valid_output_sensors(m.gyro_sensor, m.accel_sensor, false))
        return bad_value(t, "gyro_sensor not 2 or 3, or accel_sensor not 0 or 1");
      return m;
    }
    case MessageType::imu_output_status: {
      ImuOutputStatus m;
      const std::uint8_t on = r.u8(), state = r.u8();
      if (on > 1) return bad_value(t, "calibrated not 0 or 1");
      if (state > 4) return bad_value(t, "unknown output state");
      m.calibrated = on == 1;
      m.state = static_cast<ImuOutputState>(state);
      m.gyro_sensor = r.u8();
      m.accel_sensor = r.u8();
      m.blob_crc16 = r.u16();
      if (!valid_output_sensors(m.gyro_sensor, m.accel_sensor, true)) return bad_value(t, "unknown sensor index");
      return m;
    }
    case MessageType::imu_calibrated: {
      ImuCalibrated m;
      m.data_index = r.u16();
      const std::uint8_t sensors = r.u8();
      m.gyro_sensor = sensors & 0x0F;
      m.accel_sensor = static_cast<std::uint8_t>(sensors >> 4);
      if (!valid_output_sensors(m.gyro_sensor, m.accel_sensor, true)) return bad_value(t, "unknown sensor index");
      for (float& v : m.gyro_rad_s) v = std::bit_cast<float>(r.u32());
      for (float& v : m.accel_m_s2) v = std::bit_cast<float>(r.u32());
      return m;
    }
    case MessageType::reference: {
      Reference m;
      m.config_counter = r.u8();
      if (!detail::read_reference(r, m.x) || !detail::read_reference(r, m.y))
        return bad_value(t, "unknown control mode");
      return m;
    }
    case MessageType::controller_params: {
      ControllerParams m;
      const std::uint8_t servo = r.u8();
      const std::uint8_t loop = r.u8();
      if (servo > 1) return bad_value(t, "unknown servo");
      if (loop > 1) return bad_value(t, "unknown controller loop");
      m.servo = static_cast<ServoId>(servo);
      m.loop = static_cast<ControllerLoop>(loop);
      m.kp_q16 = r.i32();
      m.ki_q16 = r.i32();
      m.kd_q16 = r.i32();
      m.output_limit_permille = r.u16();
      return m;
    }
    case MessageType::imu_calibration_chunk: {
      ImuCalibrationChunk m;
      m.transfer_id = r.u8();
      m.total_bytes = r.u16();
      m.offset = r.u16();
      const std::size_t n = r.remaining();
      if (n == 0 || n > kMaxCalibrationChunkBytes) return bad_value(t, "chunk length not 1..64");
      if (std::size_t{m.offset} + n > m.total_bytes || m.total_bytes > kMaxCalibrationBlobBytes)
        return bad_value(t, "chunk outside the blob");
      m.length = static_cast<std::uint8_t>(n);
      const auto data = r.bytes(n);
      std::memcpy(m.data.data(), data.data(), n);
      return m;
    }
    case MessageType::imu_calibration_commit: {
      ImuCalibrationCommit m;
      m.transfer_id = r.u8();
      m.total_bytes = r.u16();
      m.blob_crc16 = r.u16();
      if (m.total_bytes > kMaxCalibrationBlobBytes) return bad_value(t, "blob too large");
      return m;
    }
    case MessageType::imu_calibration_read: {
      ImuCalibrationRead m;
      m.transfer_id = r.u8();
      m.offset = r.u16();
      m.length = r.u8();
      if (m.length > kMaxCalibrationChunkBytes) return bad_value(t, "read length not 0..64");
      return m;
    }
    case MessageType::imu_calibration_readback: {
      ImuCalibrationReadback m;
      m.transfer_id = r.u8();
      m.stored_bytes = r.u16();
      m.capacity_bytes = r.u16();
      m.stored_crc16 = r.u16();
      m.offset = r.u16();
      const std::size_t n = r.remaining();
      if (n > kMaxCalibrationChunkBytes) return bad_value(t, "readback length not 0..64");
      m.length = static_cast<std::uint8_t>(n);
      const auto data = r.bytes(n);
      if (n) std::memcpy(m.data.data(), data.data(), n);
      return m;
    }
    case MessageType::square_wave_test: {
      SquareWaveTest m;
      m.servo_mask = r.u8();
      const std::uint8_t mode = r.u8();
      if (!detail::valid_control_mode(mode)) return bad_value(t, "unknown control mode");
      m.mode = static_cast<ControlMode>(mode);
      m.min_value = r.i32();
      m.max_value = r.i32();
      m.period_start_ms = r.u16();
      m.period_end_ms = r.u16();
      m.total_ms = r.u32();
      m.repeats = r.u8();
      return m;
    }
    case MessageType::gateway_info: {
      GatewayInfo m;
      m.protocol_version = r.u8();
      m.firmware_major = r.u8();
      m.firmware_minor = r.u8();
      m.firmware_patch = r.u8();
      m.baud_bps = r.u32();
      const std::uint8_t mode = r.u8();
      if (mode > 2) return bad_value(t, "unknown telemetry mode");
      m.telemetry = static_cast<TelemetryMode>(mode);
      m.rx_buffer_bytes = r.u16();
      m.tx_buffer_bytes = r.u16();
      return m;
    }
    case MessageType::ack: {
      Ack m;
      // The acked type is kept raw-checked only: a gateway may ack a type it knows and we do not.
      m.acked_type = static_cast<MessageType>(r.u8());
      m.acked_seq = r.u8();
      const std::uint8_t status = r.u8();
      if (status > 4) return bad_value(t, "unknown ack status");
      m.status = static_cast<AckStatus>(status);
      return m;
    }
    case MessageType::gateway_status: {
      GatewayStatus m;
      m.t_gateway_us = r.u32();
      m.config_counter = r.u8();
      m.restarts_seen = r.u16();
      m.uart_rx_corrupt = r.u16();
      m.uart_rx_overruns = r.u16();
      m.uart_tx_dropped = r.u16();
      m.can_rx_error_count = r.u8();
      m.can_tx_error_count = r.u8();
      m.can_bus_off_count = r.u8();
      m.can_lost_x = r.u16();
      m.can_lost_y = r.u16();
      m.can_lost_imu = r.u16();
      return m;
    }
    case MessageType::servo_x_telemetry:
    case MessageType::servo_y_telemetry: {
      ServoTelemetry m;
      m.servo = t == MessageType::servo_y_telemetry ? ServoId::y : ServoId::x;
      m.t_gateway_us = r.u32();
      if (!detail::read_servo_state(r, m.state)) return bad_value(t, "unknown control mode");
      return m;
    }
    case MessageType::imu_data: {
      ImuData m;
      m.t_gateway_us = r.u32();
      m.sent_data_set_num = r.u16();
      detail::read_imu_sample(r, m.sample);
      return m;
    }
    case MessageType::reduced_sample: {
      ReducedSample m;
      m.t_gateway_us = r.u32();
      m.x_sample_seq = r.u16();
      m.y_sample_seq = r.u16();
      m.y_dt_us = r.i16();
      m.x_position_ticks = r.u16();
      m.y_position_ticks = r.u16();
      m.x_rate_ddeg_s = r.i16();
      m.y_rate_ddeg_s = r.i16();
      m.imu_data_index = r.u16();
      m.imu_dt_us = r.i16();
      m.gyr1_lsb = detail::read_vec3(r);
      m.gyr2_lsb = detail::read_vec3(r);
      m.acc1_lsb = detail::read_vec3(r);
      m.acc2_lsb = detail::read_vec3(r);
      m.comp_lsb = detail::read_vec3(r);
      return m;
    }
  }
  return fail(Errc::unsupported, "unknown message type");
}

}  // namespace

std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> bytes, std::uint16_t crc) noexcept {
  for (std::uint8_t b : bytes)
    crc = static_cast<std::uint16_t>((crc << 8) ^ kCrcTable[static_cast<std::uint8_t>((crc >> 8) ^ b)]);
  return crc;
}

std::size_t encode_frame(std::uint8_t type, std::uint8_t seq, std::span<const std::uint8_t> payload,
                         std::span<std::uint8_t> out) {
  if (payload.size() > kMaxPayloadBytes) throw std::invalid_argument("encode_frame: payload too large");
  const std::size_t total = kFrameOverheadBytes + payload.size();
  if (out.size() < total) throw std::invalid_argument("encode_frame: output buffer too small");
  out[0] = kSync0;
  out[1] = kSync1;
  out[2] = kProtocolVersion;
  out[3] = type;
  out[4] = seq;
  out[5] = static_cast<std::uint8_t>(payload.size());
  // memmove: callers may build the payload in place at out[6].
  if (!payload.empty()) std::memmove(out.data() + kFrameHeaderBytes, payload.data(), payload.size());
  const std::uint16_t crc = crc16_ccitt_false(out.subspan(2, 4 + payload.size()));
  out[total - 2] = static_cast<std::uint8_t>(crc);
  out[total - 1] = static_cast<std::uint8_t>(crc >> 8);
  return total;
}

std::size_t encode_payload(const Message& m, std::span<std::uint8_t> out) {
  LeWriter w(out);
  std::visit(PayloadWriter{w}, m);
  return w.size();
}

std::size_t encode_message(const Message& m, std::uint8_t seq, std::span<std::uint8_t> out) {
  if (out.size() < kFrameOverheadBytes) throw std::invalid_argument("encode_message: output buffer too small");
  const std::size_t n = encode_payload(m, out.subspan(kFrameHeaderBytes, out.size() - kFrameOverheadBytes));
  return encode_frame(static_cast<std::uint8_t>(message_type(m)), seq,
                      std::span<const std::uint8_t>(out.data() + kFrameHeaderBytes, n), out);
}

imucal::Result<Message> decode_message(const FrameView& frame) {
  const auto type = message_type_from_byte(frame.type);
  if (!type) return fail(Errc::unsupported, "unknown message type " + std::to_string(frame.type));
  const auto expected = payload_size(*type);
  const bool variable = *type == MessageType::imu_calibration_chunk || *type == MessageType::imu_calibration_readback;
  if (variable ? frame.payload.size() > *expected : frame.payload.size() != *expected)
    return fail(Errc::invalid_data, std::string(to_string(*type)) + ": payload of " +
                                        std::to_string(frame.payload.size()) + " bytes, expected " +
                                        std::to_string(*expected));
  LeReader r(frame.payload);
  auto m = decode_known(*type, r);
  if (m && !r.ok()) return bad_value(*type, "payload too short");
  return m;
}

std::size_t FrameEncoder::encode(const Message& m, std::span<std::uint8_t> out) {
  auto& seq = seq_[static_cast<std::uint8_t>(message_type(m))];
  const std::size_t n = encode_message(m, seq, out);
  ++seq;
  return n;
}

FrameDecoder::FrameDecoder() noexcept { last_seq_.fill(kNoSeq); }

void FrameDecoder::reset() noexcept {
  n_ = 0;
  last_seq_.fill(kNoSeq);
}

void FrameDecoder::reset_stats() noexcept {
  stats_ = {};
  dropped_by_type_.fill(0);
}

void FrameDecoder::count_seq(std::uint8_t type, std::uint8_t seq) noexcept {
  const std::uint16_t last = last_seq_[type];
  last_seq_[type] = seq;
  if (last == kNoSeq) return;
  const auto step = static_cast<std::uint8_t>(seq - last);
  if (step == 0) {
    ++stats_.duplicates;
  } else if (step > 1) {
    stats_.dropped += step - 1u;
    dropped_by_type_[type] += step - 1u;
  }
}

// Consumes everything in p[0, n) that can be decided: delivered frames and discarded
// bytes. What is left is a prefix of a possible frame, shorter than kMaxFrameBytes.
std::size_t FrameDecoder::scan(const std::uint8_t* p, std::size_t n, Thunk thunk, void* ctx) {
  std::size_t i = 0;
  while (i < n) {
    if (p[i] != kSync0) {
      const void* hit = std::memchr(p + i + 1, kSync0, n - i - 1);
      const std::size_t j = hit ? static_cast<std::size_t>(static_cast<const std::uint8_t*>(hit) - p) : n;
      stats_.bytes_discarded += j - i;
      i = j;
      continue;
    }
    const std::size_t avail = n - i;
    if (avail < 2) break;
    if (p[i + 1] != kSync1) {
      ++stats_.bytes_discarded;
      ++i;
      continue;
    }
    if (avail < kFrameHeaderBytes) break;
    const std::size_t len = p[i + 5];
    if (p[i + 2] != kProtocolVersion || !length_plausible(p[i + 3], len)) {
      ++stats_.header_errors;
      ++stats_.corrupt;
      ++stats_.bytes_discarded;
      ++i;
      continue;
    }
    const std::size_t total = kFrameOverheadBytes + len;
    if (avail < total) break;
    const std::uint16_t crc = crc16_ccitt_false(std::span<const std::uint8_t>(p + i + 2, 4 + len));
    const auto wire_crc = static_cast<std::uint16_t>(p[i + total - 2] | (p[i + total - 1] << 8));
    if (crc != wire_crc) {
      ++stats_.crc_errors;
      ++stats_.corrupt;
      ++stats_.bytes_discarded;
      ++i;
      continue;
    }
    ++stats_.good;
    count_seq(p[i + 3], p[i + 4]);
    const FrameView view{p[i + 3], p[i + 4], std::span<const std::uint8_t>(p + i + kFrameHeaderBytes, len)};
    i += total;
    thunk(ctx, view);
  }
  return i;
}

void FrameDecoder::feed_impl(std::span<const std::uint8_t> bytes, Thunk thunk, void* ctx) {
  if (in_feed_) throw std::logic_error("FrameDecoder::feed called from its own frame handler");
  in_feed_ = true;
  struct Guard {
    bool& flag;
    ~Guard() { flag = false; }
  } guard{in_feed_};
  stats_.bytes_fed += bytes.size();
  try {
    while (!bytes.empty()) {
      if (n_ == 0) {
        // Fast path: parse straight from the caller's bytes, keep only the undecided tail.
        const std::size_t used = scan(bytes.data(), bytes.size(), thunk, ctx);
        const std::size_t rest = bytes.size() - used;
        std::memcpy(buf_.data(), bytes.data() + used, rest);
        n_ = rest;
        return;
      }
      const std::size_t old_n = n_;
      const std::size_t take = std::min(buf_.size() - n_, bytes.size());
      std::memcpy(buf_.data() + n_, bytes.data(), take);
      n_ += take;
      bytes = bytes.subspan(take);
      const std::size_t used = scan(buf_.data(), n_, thunk, ctx);
      const std::size_t left = n_ - used;
      if (used >= old_n) {
        // The undecided tail came from this input: hand it back and return to the fast path.
        bytes = std::span<const std::uint8_t>(bytes.data() - left, bytes.size() + left);
        n_ = 0;
      } else {
        std::memmove(buf_.data(), buf_.data() + used, left);
        n_ = left;
      }
    }
  } catch (...) {
    n_ = 0;  // a throwing handler must not see its frame again
    throw;
  }
}

}  // namespace gimbal
