#include <gimbal/protocol.hpp>

#include "enum_names.hpp"

#include <array>
#include <utility>

#include <gimbal/units.hpp>

namespace gimbal {

namespace {

using detail::name_of;
using detail::value_of;

constexpr std::array<std::pair<ServoId, std::string_view>, 2> kServoIds{{
    {ServoId::x, "x"},
    {ServoId::y, "y"},
}};
constexpr std::array<std::pair<ControlMode, std::string_view>, 4> kControlModes{{
    {ControlMode::none, "none"},
    {ControlMode::angle, "angle"},
    {ControlMode::rate, "rate"},
    {ControlMode::pwm, "pwm"},
}};
constexpr std::array<std::pair<TelemetryMode, std::string_view>, 3> kTelemetryModes{{
    {TelemetryMode::full, "full"},
    {TelemetryMode::reduced, "reduced"},
    {TelemetryMode::off, "off"},
}};
constexpr std::array<std::pair<ControllerLoop, std::string_view>, 2> kLoops{{
    {ControllerLoop::angle, "angle"},
    {ControllerLoop::rate, "rate"},
}};
constexpr std::array<std::pair<AckStatus, std::string_view>, 5> kAckStatuses{{
    {AckStatus::ok, "ok"},
    {AckStatus::bad_length, "bad_length"},
    {AckStatus::bad_value, "bad_value"},
    {AckStatus::unsupported, "unsupported"},
    {AckStatus::busy, "busy"},
}};
constexpr std::array<std::pair<WatchdogState, std::string_view>, 4> kWatchdogStates{{
    {WatchdogState::off, "off"},
    {WatchdogState::idle, "idle"},
    {WatchdogState::armed, "armed"},
    {WatchdogState::tripped, "tripped"},
}};
constexpr std::array<std::pair<ImuOutputState, std::string_view>, 5> kImuOutputStates{{
    {ImuOutputState::off, "off"},
    {ImuOutputState::streaming, "streaming"},
    {ImuOutputState::no_calibration, "no_calibration"},
    {ImuOutputState::invalid_calibration, "invalid_calibration"},
    {ImuOutputState::not_full_telemetry, "not_full_telemetry"},
}};
constexpr std::array<std::pair<MessageType, std::string_view>, 22> kMessageTypes{{
    {MessageType::hello, "hello"},
    {MessageType::link_config, "link_config"},
    {MessageType::watchdog_config, "watchdog_config"},
    {MessageType::keep_alive, "keep_alive"},
    {MessageType::reference, "reference"},
    {MessageType::controller_params, "controller_params"},
    {MessageType::imu_calibration_chunk, "imu_calibration_chunk"},
    {MessageType::imu_calibration_commit, "imu_calibration_commit"},
    {MessageType::square_wave_test, "square_wave_test"},
    {MessageType::imu_calibration_read, "imu_calibration_read"},
    {MessageType::imu_calibration_readback, "imu_calibration_readback"},
    {MessageType::imu_output_config, "imu_output_config"},
    {MessageType::imu_output_status, "imu_output_status"},
    {MessageType::gateway_info, "gateway_info"},
    {MessageType::ack, "ack"},
    {MessageType::gateway_status, "gateway_status"},
    {MessageType::watchdog_status, "watchdog_status"},
    {MessageType::servo_x_telemetry, "servo_x_telemetry"},
    {MessageType::servo_y_telemetry, "servo_y_telemetry"},
    {MessageType::imu_data, "imu_data"},
    {MessageType::reduced_sample, "reduced_sample"},
    {MessageType::imu_calibrated, "imu_calibrated"},
}};

}  // namespace

std::string_view to_string(ServoId v) noexcept { return name_of(kServoIds, v); }
std::string_view to_string(ControlMode v) noexcept { return name_of(kControlModes, v); }
std::string_view to_string(TelemetryMode v) noexcept { return name_of(kTelemetryModes, v); }
std::string_view to_string(ControllerLoop v) noexcept { return name_of(kLoops, v); }
std::string_view to_string(AckStatus v) noexcept { return name_of(kAckStatuses, v); }
std::string_view to_string(MessageType v) noexcept { return name_of(kMessageTypes, v); }
std::string_view to_string(WatchdogState v) noexcept { return name_of(kWatchdogStates, v); }
std::string_view to_string(ImuOutputState v) noexcept { return name_of(kImuOutputStates, v); }
std::optional<WatchdogState> parse_watchdog_state(std::string_view s) noexcept {
  return value_of(kWatchdogStates, s);
}

std::optional<ServoId> parse_servo_id(std::string_view s) noexcept { return value_of(kServoIds, s); }
std::optional<ControlMode> parse_control_mode(std::string_view s) noexcept { return value_of(kControlModes, s); }
std::optional<TelemetryMode> parse_telemetry_mode(std::string_view s) noexcept {
  return value_of(kTelemetryModes, s);
}
std::optional<ControllerLoop> parse_controller_loop(std::string_view s) noexcept { return value_of(kLoops, s); }
std::optional<AckStatus> parse_ack_status(std::string_view s) noexcept { return value_of(kAckStatuses, s); }
std::optional<MessageType> parse_message_type(std::string_view s) noexcept {
  return value_of(kMessageTypes, s);
}

std::optional<MessageType> message_type_from_byte(std::uint8_t b) noexcept {
  for (const auto& [e, name] : kMessageTypes)
    if (static_cast<std::uint8_t>(e) == b) return e;
  return std::nullopt;
}

MessageType message_type(const Message& m) noexcept {
  struct Visitor {
    MessageType operator()(const Hello&) const noexcept { return MessageType::hello; }
    MessageType operator()(const LinkConfig&) const noexcept { return MessageType::link_config; }
    MessageType operator()(const Reference&) const noexcept { return MessageType::reference; }
    MessageType operator()(const ControllerParams&) const noexcept { return MessageType::controller_params; }
    MessageType operator()(const ImuCalibrationChunk&) const noexcept {
      return MessageType::imu_calibration_chunk;
    }
    MessageType operator()(const ImuCalibrationCommit&) const noexcept {
      return MessageType::imu_calibration_commit;
    }
    MessageType operator()(const SquareWaveTest&) const noexcept { return MessageType::square_wave_test; }
    MessageType operator()(const GatewayInfo&) const noexcept { return MessageType::gateway_info; }
    MessageType operator()(const Ack&) const noexcept { return MessageType::ack; }
    MessageType operator()(const GatewayStatus&) const noexcept { return MessageType::gateway_status; }
    MessageType operator()(const ServoTelemetry& t) const noexcept {
      return t.servo == ServoId::y ? MessageType::servo_y_telemetry : MessageType::servo_x_telemetry;
    }
    MessageType operator()(const ImuData&) const noexcept { return MessageType::imu_data; }
    MessageType operator()(const ReducedSample&) const noexcept { return MessageType::reduced_sample; }
    MessageType operator()(const WatchdogConfig&) const noexcept { return MessageType::watchdog_config; }
    MessageType operator()(const KeepAlive&) const noexcept { return MessageType::keep_alive; }
    MessageType operator()(const WatchdogStatus&) const noexcept { return MessageType::watchdog_status; }
    MessageType operator()(const ImuCalibrationRead&) const noexcept { return MessageType::imu_calibration_read; }
    MessageType operator()(const ImuCalibrationReadback&) const noexcept {
      return MessageType::imu_calibration_readback;
    }
    MessageType operator()(const ImuOutputConfig&) const noexcept { return MessageType::imu_output_config; }
    MessageType operator()(const ImuOutputStatus&) const noexcept { return MessageType::imu_output_status; }
    MessageType operator()(const ImuCalibrated&) const noexcept { return MessageType::imu_calibrated; }
  };
  return std::visit(Visitor{}, m);
}

ReducedSample make_reduced_sample(const ServoTelemetry& x, const ServoTelemetry& y,
                                  const ImuData& imu) noexcept {
  auto dt_us = [&](std::uint32_t t) {
    // Modular difference, so a clock wrap between the two samples is harmless.
    const auto d = static_cast<std::int32_t>(t - x.t_gateway_us);
    return units::round_saturate<std::int16_t>(static_cast<double>(d));
  };
  ReducedSample r;
  r.t_gateway_us = x.t_gateway_us;
  r.x_sample_seq = x.state.sample_seq;
  r.y_sample_seq = y.state.sample_seq;
  r.y_dt_us = dt_us(y.t_gateway_us);
  r.x_position_ticks = x.state.position_ticks;
  r.y_position_ticks = y.state.position_ticks;
  r.x_rate_ddeg_s = units::mdeg_s_to_ddeg_s(x.state.rate_mdeg_s);
  r.y_rate_ddeg_s = units::mdeg_s_to_ddeg_s(y.state.rate_mdeg_s);
  r.imu_data_index = imu.sample.data_index;
  r.imu_dt_us = dt_us(imu.t_gateway_us);
  r.gyr1_lsb = imu.sample.gyr1_lsb;
  r.gyr2_lsb = imu.sample.gyr2_lsb;
  r.acc1_lsb = imu.sample.acc1_lsb;
  r.acc2_lsb = imu.sample.acc2_lsb;
  r.comp_lsb = imu.sample.comp_lsb;
  return r;
}

}  // namespace gimbal
