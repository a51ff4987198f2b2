#pragma once
// Device records (servo sample, IMU sample) in one field order for both links: the
// UART carries them little-endian inside telemetry, the CAN side big-endian in
// chunks. Keeping one order is what lets the gateway forward by swapping bytes.

#include <gimbal/protocol.hpp>

#include "codec/wire.hpp"

namespace gimbal::detail {

inline constexpr std::size_t kServoStateRecordBytes = 17;
inline constexpr std::size_t kImuSampleRecordBytes = 52;

inline bool valid_control_mode(std::uint8_t b) noexcept { return b <= 3; }

template <class W>
void write_reference(W& w, const ServoReference& r) {
  w.u8(static_cast<std::uint8_t>(r.mode));
  w.i32(r.value);
}

template <class R>
bool read_reference(R& r, ServoReference& out) noexcept {
  const std::uint8_t mode = r.u8();
  out.value = r.i32();
  out.mode = static_cast<ControlMode>(mode);
  return valid_control_mode(mode);
}

template <class W>
void write_vec3(W& w, const Vec3Lsb& v) {
  for (std::int16_t c : v) w.i16(c);
}

template <class R>
Vec3Lsb read_vec3(R& r) noexcept {
  Vec3Lsb v{};
  for (auto& c : v) c = r.i16();
  return v;
}

template <class W>
void write_servo_state(W& w, const ServoState& s) {
  w.u16(s.sample_seq);
  w.u16(s.position_ticks);
  w.i32(s.rate_mdeg_s);
  w.i16(s.current_ma);
  w.i16(s.pwm_permille);
  write_reference(w, s.reference);
}

template <class R>
bool read_servo_state(R& r, ServoState& s) noexcept {
  s.sample_seq = r.u16();
  s.position_ticks = r.u16();
  s.rate_mdeg_s = r.i32();
  s.current_ma = r.i16();
  s.pwm_permille = r.i16();
  return read_reference(r, s.reference);
}

template <class W>
void write_imu_sample(W& w, const ImuSample& s) {
  w.u16(s.data_index);
  w.u32(s.t_imu_us);
  write_vec3(w, s.gyr1_lsb);
  write_vec3(w, s.gyr2_lsb);
  write_vec3(w, s.acc1_lsb);
  write_vec3(w, s.acc2_lsb);
  write_vec3(w, s.comp_lsb);
  w.i16(s.temp_l3g4200d_lsb);
  w.i16(s.temp_mpu6050_lsb);
  w.i16(s.abs_p_temp_cdeg_c);
  w.i16(s.diff_p_temp_cdeg_c);
  w.i32(s.abs_p_cpa);
  w.i32(s.diff_p_cpa);
}

template <class R>
void read_imu_sample(R& r, ImuSample& s) noexcept {
  s.data_index = r.u16();
  s.t_imu_us = r.u32();
  s.gyr1_lsb = read_vec3(r);
  s.gyr2_lsb = read_vec3(r);
  s.acc1_lsb = read_vec3(r);
  s.acc2_lsb = read_vec3(r);
  s.comp_lsb = read_vec3(r);
  s.temp_l3g4200d_lsb = r.i16();
  s.temp_mpu6050_lsb = r.i16();
  s.abs_p_temp_cdeg_c = r.i16();
  s.diff_p_temp_cdeg_c = r.i16();
  s.abs_p_cpa = r.i32();
  s.diff_p_cpa = r.i32();
}

}  // namespace gimbal::detail
