#pragma once
// Messages for codec tests: one fixed example per type, and seeded random ones.

#include <cstdint>
#include <random>
#include <vector>

#include <gimbal/protocol.hpp>

namespace gimbal::test {

inline ServoState sample_servo_state() {
  ServoState s;
  s.sample_seq = 513;
  s.position_ticks = 2048;
  s.rate_mdeg_s = 80'000;
  s.current_ma = -250;
  s.pwm_permille = 125;
  s.reference = {ControlMode::angle, 180'000};
  return s;
}

inline ImuSample sample_imu_sample() {
  ImuSample s;
  s.data_index = 0xBEEF;
  s.t_imu_us = 0x01020304;
  s.gyr1_lsb = {-1, 2, -32768};
  s.gyr2_lsb = {32767, 0, -300};
  s.acc1_lsb = {8192, -8192, 16};
  s.acc2_lsb = {-16, 1000, -1000};
  s.comp_lsb = {-4096, 2047, -2048};
  s.temp_l3g4200d_lsb = -5;
  s.temp_mpu6050_lsb = -1234;
  s.abs_p_temp_cdeg_c = 2550;
  s.diff_p_temp_cdeg_c = -650;
  s.abs_p_cpa = 10'132'500;
  s.diff_p_cpa = -12'345;
  return s;
}

// One message of every type, each field away from zero so a misplaced byte shows.
inline std::vector<Message> one_of_each() {
  std::vector<Message> v;
  v.emplace_back(Hello{});
  v.emplace_back(LinkConfig{1'000'000, TelemetryMode::full});
  v.emplace_back(Reference{7, {ControlMode::angle, 90'000}, {ControlMode::rate, -100'000}});
  v.emplace_back(ControllerParams{ServoId::y, ControllerLoop::rate, 65536 * 3, -7, 123456, 900});
  ImuCalibrationChunk chunk;
  chunk.transfer_id = 9;
  chunk.total_bytes = 245;
  chunk.offset = 192;
  chunk.length = 53;
  for (std::size_t i = 0; i < chunk.length; ++i) chunk.data[i] = static_cast<std::uint8_t>(i * 7 + 1);
  v.emplace_back(chunk);
  v.emplace_back(ImuCalibrationCommit{9, 245, 0xC0DE});
  v.emplace_back(SquareWaveTest{0x3, ControlMode::angle, 350'000, 450'000, 1000, 100, 10'000, 3});
  v.emplace_back(GatewayInfo{kProtocolVersion, 2, 1, 0, 115200, TelemetryMode::reduced, 256, 512});
  v.emplace_back(Ack{MessageType::link_config, 17, AckStatus::bad_value});
  v.emplace_back(GatewayStatus{4'000'000'000u, 7, 3, 11, 2, 40, 96, 8, 1, 5, 6, 70});
  v.emplace_back(ServoTelemetry{ServoId::x, 1'000'000, sample_servo_state()});
  ServoState y = sample_servo_state();
  y.reference = {ControlMode::pwm, -1000};
  v.emplace_back(ServoTelemetry{ServoId::y, 1'000'321, y});
  v.emplace_back(ImuData{1'000'500, 4242, sample_imu_sample()});
  ReducedSample r;
  r.t_gateway_us = 77;
  r.x_sample_seq = 1000;
  r.y_sample_seq = 65535;
  r.y_dt_us = -321;
  r.x_position_ticks = 4095;
  r.y_position_ticks = 1;
  r.x_rate_ddeg_s = 800;
  r.y_rate_ddeg_s = -1000;
  r.imu_data_index = 12;
  r.imu_dt_us = 1500;
  r.gyr1_lsb = {1, -2, 3};
  r.gyr2_lsb = {-4, 5, -6};
  r.acc1_lsb = {7, -8, 9};
  r.acc2_lsb = {-10, 11, -12};
  r.comp_lsb = {13, -14, 15};
  v.emplace_back(r);
  v.emplace_back(WatchdogConfig{300});
  v.emplace_back(KeepAlive{0x2B});
  v.emplace_back(WatchdogStatus{3'000'000'000u, 250, WatchdogState::tripped, 513, 1200});
  v.emplace_back(ImuCalibrationRead{4, 256, 30});
  ImuCalibrationReadback back;
  back.transfer_id = 4;
  back.stored_bytes = 286;
  back.capacity_bytes = 1024;
  back.stored_crc16 = 0x1686;
  back.offset = 256;
  back.length = 30;  // the rest of a 286-byte blob
  for (std::size_t i = 0; i < back.length; ++i) back.data[i] = static_cast<std::uint8_t>(0xF0 - i);
  v.emplace_back(back);
  v.emplace_back(ImuOutputConfig{true, kImuSensorGyr2, kImuSensorAcc2});
  v.emplace_back(ImuOutputStatus{true, ImuOutputState::streaming, kImuSensorGyr1, kImuSensorAcc2, 0x1686});
  // Values of every magnitude a calibrated sensor gives, and a negative zero.
  v.emplace_back(ImuCalibrated{
      0xBEEF, kImuSensorGyr1, kImuSensorAcc1, {1.5e-3f, -0.0f, 10.471976f}, {-9.80665f, 0.125f, 3.4e38f}});
  return v;
}

// A random message of a random type with random field values.
inline Message random_message(std::mt19937& rng) {
  auto u8 = [&] { return static_cast<std::uint8_t>(rng()); };
  auto u16 = [&] { return static_cast<std::uint16_t>(rng()); };
  auto i16 = [&] { return static_cast<std::int16_t>(rng()); };
  auto i32 = [&] { return static_cast<std::int32_t>(rng()); };
  auto vec = [&] { return Vec3Lsb{i16(), i16(), i16()}; };
  auto mode = [&] { return static_cast<ControlMode>(rng() % 4); };
  switch (rng() % 6) {
    case 0: return Reference{u8(), {mode(), i32()}, {mode(), i32()}};
    case 1: {
      ServoState s{u16(), static_cast<std::uint16_t>(rng() % 4096), i32(), i16(), i16(), {mode(), i32()}};
      return ServoTelemetry{rng() % 2 ? ServoId::y : ServoId::x, static_cast<std::uint32_t>(rng()), s};
    }
    case 2: {
      ImuSample s{u16(), static_cast<std::uint32_t>(rng()), vec(), vec(), vec(), vec(), vec(),
                  i16(),  i16(),  i16(), i16(), i32(), i32()};
      return ImuData{static_cast<std::uint32_t>(rng()), u16(), s};
    }
    case 3: {
      ReducedSample r{static_cast<std::uint32_t>(rng()), u16(), u16(), i16(), u16(), u16(), i16(), i16(),
                      u16(), i16(), vec(), vec(), vec(), vec(), vec()};
      return r;
    }
    case 4: {
      ImuCalibrationChunk c;
      c.transfer_id = u8();
      c.length = static_cast<std::uint8_t>(1 + rng() % kMaxCalibrationChunkBytes);
      c.offset = static_cast<std::uint16_t>(rng() % 1000);
      c.total_bytes = static_cast<std::uint16_t>(c.offset + c.length + rng() % 100);
      for (std::size_t i = 0; i < c.length; ++i) c.data[i] = u8();
      return c;
    }
    default:
      return GatewayStatus{static_cast<std::uint32_t>(rng()), u8(), u16(), u16(), u16(), u16(), u8(), u8(), u8(),
                           u16(), u16(), u16()};
  }
}

}  // namespace gimbal::test
