#include <gimbal/units.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include <gimbal/protocol.hpp>

namespace gimbal {
namespace {

TEST(Units, ConvertsRawWireUnitsToSi) {
  EXPECT_DOUBLE_EQ(units::ticks_to_rad(1024), std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(units::mdeg_to_rad(180'000), std::numbers::pi);
  EXPECT_DOUBLE_EQ(units::ddeg_s_to_rad_s(-1800), -std::numbers::pi);
  EXPECT_DOUBLE_EQ(units::cpa_to_pa(10'132'500), 101325.0);
}

TEST(Units, RoundsAndSaturatesTowardsWireUnits) {
  EXPECT_EQ(units::rad_to_mdeg(std::numbers::pi), 180'000);
  EXPECT_EQ(units::rad_s_to_mdeg_s(-1e9), std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ(units::mdeg_s_to_ddeg_s(80'049), 800);
  EXPECT_EQ(units::mdeg_s_to_ddeg_s(-80'050), -801);
  EXPECT_EQ(units::mdeg_s_to_ddeg_s(4'000'000), 32767);
  EXPECT_EQ(units::duty_to_permille(std::nan("")), 0);
}

TEST(Units, UnwrapperExtendsAWrappingClock) {
  units::Unwrapper<std::uint32_t> t;
  EXPECT_EQ(t(0xFFFFFF00u), 0xFFFFFF00ll);
  EXPECT_EQ(t(0x00000010u), 0x100000010ll);
  EXPECT_EQ(t(0x00000008u), 0x100000008ll);  // small steps back are allowed
}

TEST(ReducedSample, IsBuiltFromTheLatestSamplesWithSaturatedOffsets) {
  ServoTelemetry x{ServoId::x, 0xFFFFFFF0u, {}};
  x.state.sample_seq = 10;
  x.state.rate_mdeg_s = 80'000;
  ServoTelemetry y{ServoId::y, 0x00000010u, {}};  // 32 µs later, across the wrap
  y.state.rate_mdeg_s = -100'040;
  ImuData imu{0xFFFFFFF0u - 100'000, 0, {}};     // 100 ms earlier: saturates
  imu.sample.data_index = 77;
  imu.sample.comp_lsb = {1, 2, 3};
  const ReducedSample r = make_reduced_sample(x, y, imu);
  EXPECT_EQ(r.y_dt_us, 32);
  EXPECT_EQ(r.imu_dt_us, -32768);
  EXPECT_EQ(r.x_rate_ddeg_s, 800);
  EXPECT_EQ(r.y_rate_ddeg_s, -1000);
  EXPECT_EQ(r.imu_data_index, 77);
  EXPECT_EQ(r.comp_lsb, (Vec3Lsb{1, 2, 3}));
}

TEST(ProtocolEnums, ToStringAndParseRoundTrip) {
  for (auto m : {ControlMode::none, ControlMode::angle, ControlMode::rate, ControlMode::pwm})
    EXPECT_EQ(parse_control_mode(to_string(m)), m);
  for (auto m : {TelemetryMode::full, TelemetryMode::reduced, TelemetryMode::off})
    EXPECT_EQ(parse_telemetry_mode(to_string(m)), m);
  EXPECT_EQ(parse_message_type("imu_data"), MessageType::imu_data);
  EXPECT_EQ(message_type_from_byte(0x93), MessageType::reduced_sample);
  EXPECT_EQ(message_type_from_byte(0x94), MessageType::imu_calibrated);
  EXPECT_FALSE(message_type_from_byte(0x95).has_value());
  EXPECT_EQ(parse_message_type("imu_output_config"), MessageType::imu_output_config);
  EXPECT_EQ(to_string(ImuOutputState::not_full_telemetry), "not_full_telemetry");
  EXPECT_FALSE(parse_servo_id("z").has_value());
  EXPECT_EQ(parse_ack_status(to_string(AckStatus::busy)), AckStatus::busy);
  EXPECT_EQ(parse_controller_loop("rate"), ControllerLoop::rate);
}

}  // namespace
}  // namespace gimbal
