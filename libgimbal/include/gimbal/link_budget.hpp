#pragma once
// Byte budget of the UART link and the CAN bus, computed from the frame layouts so
// docs/protocol.md's table and the code cannot drift apart. All constexpr.

#include <array>
#include <cstddef>
#include <cstdint>

#include <gimbal/frame_codec.hpp>
#include <gimbal/protocol.hpp>

namespace gimbal {

inline constexpr double kDeviceSampleRateHz = 250.0;   // servos and IMU
inline constexpr double kSlowTelemetryRateHz = 5.0;    // reduced mode: full frames per stream
inline constexpr double kStatusRateHz = 1.0;           // GatewayStatus, every mode
inline constexpr double kUartBitsPerByte = 10.0;       // 8N1: start + 8 data + stop
inline constexpr double kMaxLinkUtilisation = 0.8;     // design limit, leaves room for jitter
inline constexpr std::uint32_t kDefaultCanBitrateBps = 1'000'000;

// Bytes of one frame of type `t` on the UART (a full calibration chunk for that type).
constexpr std::size_t frame_bytes(MessageType t) noexcept {
  const auto p = payload_size(t);
  return kFrameOverheadBytes + (p ? *p : 0);
}

struct UplinkStream {
  MessageType type = MessageType::gateway_status;
  double rate_hz = 0.0;
};

// What the gateway sends per second in `mode` when the devices sample at `sample_rate_hz`.
constexpr std::array<UplinkStream, 5> uplink_streams(TelemetryMode mode, double sample_rate_hz) noexcept {
  switch (mode) {
    case TelemetryMode::full:
      return {{{MessageType::servo_x_telemetry, sample_rate_hz},
               {MessageType::servo_y_telemetry, sample_rate_hz},
               {MessageType::imu_data, sample_rate_hz},
               {MessageType::gateway_status, kStatusRateHz},
               {MessageType::reduced_sample, 0.0}}};
    case TelemetryMode::reduced:
      return {{{MessageType::reduced_sample, sample_rate_hz / 2},
               {MessageType::servo_x_telemetry, kSlowTelemetryRateHz},
               {MessageType::servo_y_telemetry, kSlowTelemetryRateHz},
               {MessageType::imu_data, kSlowTelemetryRateHz},
               {MessageType::gateway_status, kStatusRateHz}}};
    case TelemetryMode::off:
      break;
  }
  return {{{MessageType::gateway_status, kStatusRateHz}, {}, {}, {}, {}}};
}

// The IMU's calibrated output (imu_calibrated after every imu_data) when switched
// on: full telemetry only, so nothing in the other modes.
constexpr double calibrated_bytes_per_s(TelemetryMode mode, double sample_rate_hz = kDeviceSampleRateHz) noexcept {
  return mode == TelemetryMode::full ? static_cast<double>(frame_bytes(MessageType::imu_calibrated)) * sample_rate_hz
                                     : 0.0;
}

constexpr double uplink_bytes_per_s(TelemetryMode mode, double sample_rate_hz = kDeviceSampleRateHz,
                                    bool calibrated = false) noexcept {
  double sum = 0.0;
  for (const auto& s : uplink_streams(mode, sample_rate_hz))
    if (s.rate_hz > 0) sum += static_cast<double>(frame_bytes(s.type)) * s.rate_hz;
  return sum + (calibrated ? calibrated_bytes_per_s(mode, sample_rate_hz) : 0.0);
}

// One Reference per control tick.
constexpr double downlink_bytes_per_s(double reference_rate_hz = kDeviceSampleRateHz) noexcept {
  return static_cast<double>(frame_bytes(MessageType::reference)) * reference_rate_hz;
}

constexpr double uart_capacity_bytes_per_s(std::uint32_t baud_bps) noexcept {
  return static_cast<double>(baud_bps) / kUartBitsPerByte;
}

// Uplink bytes per second / capacity at `baud_bps` (1.0 = the wire is full).
// `calibrated`: with the IMU's calibrated output switched on.
constexpr double link_utilisation(std::uint32_t baud_bps, TelemetryMode mode,
                                  double sample_rate_hz = kDeviceSampleRateHz, bool calibrated = false) noexcept {
  return baud_bps == 0 ? 0.0
                       : uplink_bytes_per_s(mode, sample_rate_hz, calibrated) / uart_capacity_bytes_per_s(baud_bps);
}

constexpr double downlink_utilisation(std::uint32_t baud_bps,
                                      double reference_rate_hz = kDeviceSampleRateHz) noexcept {
  return baud_bps == 0 ? 0.0 : downlink_bytes_per_s(reference_rate_hz) / uart_capacity_bytes_per_s(baud_bps);
}

// The baud an AVR USART really produces for a requested one: UBRR = f/(8·baud) − 1
// with U2X (or f/(16·baud) − 1 without), rounded; the setting with the smaller error wins.
struct AvrBaud {
  std::uint16_t ubrr = 0;
  bool u2x = false;
  double actual_bps = 0.0;
  double relative_error = 0.0;  // (actual − requested) / requested
};

constexpr AvrBaud avr_uart_baud(std::uint32_t baud_bps, double f_cpu_hz = 16e6) noexcept {
  AvrBaud best{};
  bool have = false;
  for (const bool u2x : {false, true}) {
    const double div = u2x ? 8.0 : 16.0;
    const double exact = f_cpu_hz / (div * static_cast<double>(baud_bps)) - 1.0;
    if (exact < -0.5) continue;
    auto ubrr = static_cast<long>(exact + 0.5);
    if (ubrr > 4095) ubrr = 4095;
    const double actual = f_cpu_hz / (div * static_cast<double>(ubrr + 1));
    const double err = (actual - baud_bps) / baud_bps;
    const double mag = err < 0 ? -err : err;
    const double best_mag = best.relative_error < 0 ? -best.relative_error : best.relative_error;
    if (!have || mag < best_mag) best = {static_cast<std::uint16_t>(ubrr), u2x, actual, err};
    have = true;
  }
  return best;
}

// Worst-case bits of a classic base-format CAN data frame with `dlc` bytes: 47 fixed
// bits (SOF…IFS) + data + stuff bits over the 34 + 8·dlc stuffed bits.
constexpr double can_frame_bits_worst(int dlc) noexcept {
  return 47.0 + 8.0 * dlc + static_cast<double>((34 + 8 * dlc - 1) / 4);
}

// CAN bus load per device tick: 2 references, 2 servo states (3 chunks), 1 IMU sample (8 chunks).
constexpr double can_bits_per_tick(int imus = 1) noexcept {
  const double refs = 2 * can_frame_bits_worst(5);
  const double servo = 2 * (2 * can_frame_bits_worst(8) + can_frame_bits_worst(4));
  const double imu = 7 * can_frame_bits_worst(8) + can_frame_bits_worst(4);
  return refs + servo + imus * imu;
}

constexpr double can_bus_load(std::uint32_t bitrate_bps = kDefaultCanBitrateBps,
                              double sample_rate_hz = kDeviceSampleRateHz, int imus = 1) noexcept {
  return bitrate_bps == 0 ? 0.0 : can_bits_per_tick(imus) * sample_rate_hz / bitrate_bps;
}

}  // namespace gimbal
