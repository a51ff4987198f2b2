#include "sim/imu_model.hpp"

#include <algorithm>
#include <cmath>
#include <string_view>

#include <gimbal/units.hpp>
#include <imucal/synthetic.hpp>

namespace gimbal::sim {
namespace {

std::int64_t offset_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

}  // namespace

ImuModel::ImuModel(const VirtualGimbalOptions& o)
    : o_(o), rng_(o.seed * 0x9E3779B97F4A7C15ull + 3), up_W_(imucal::up_base<double>(o.base_tilt_rad)) {
  for (const auto& [name, s] : o.sensors) {
    const std::int64_t d = offset_ns(o.imu_time_offset_s + s.time_offset_s);
    max_lead_ns_ = std::max(max_lead_ns_, d);
    max_lag_ns_ = std::max(max_lag_ns_, -d);
  }
}

ImuSample ImuModel::sample(std::int64_t t_ns, const StateAt& state_at) {
  ImuSample out;
  out.data_index = data_index_++;
  const double t_s = static_cast<double>(t_ns) * 1e-9;
  const double t_sample_s = t_s + o_.imu_time_offset_s;
  out.t_imu_us = static_cast<std::uint32_t>(
      static_cast<std::int64_t>(std::floor(std::max(t_sample_s, 0.0) * (1.0 + o_.imu_clock_ppm * 1e-6) * 1e6)));

  // Die temperatures (the columns below read them with noise); the LIS331DLH has no
  // sensor of its own and sits at the MPU-6050's temperature.
  const double board_c = o_.ambient_temp_c +
                         o_.self_heating_c * (1.0 - std::exp(-std::max(t_s, 0.0) / o_.self_heating_time_constant_s));
  const auto die_c = [&](std::string_view column) {
    return column == "temp_l3g4200d" ? board_c + 0.5 : board_c + o_.mpu6050_die_offset_c;
  };
  const auto triad = [&](const char* name) -> Vec3Lsb {
    const auto it = o_.sensors.find(name);
    if (it == o_.sensors.end()) return {};
    const imucal::SensorTruth& s = it->second;
    const imucal::GimbalState<double> st = state_at(t_ns + offset_ns(o_.imu_time_offset_s + s.time_offset_s));
    const Eigen::Vector3d value = imucal::sensed_value(s, st, up_W_, o_.gravity_m_s2, o_.field_base_uT);
    const std::string_view column =
        s.temperature.column.empty() ? imucal::default_temperature_column(name) : std::string_view(s.temperature.column);
    const Eigen::Vector3d raw = s.temperature.offset.empty() ? imucal::simulate_raw(s, value, rng_)
                                                             : imucal::simulate_raw(s, value, rng_, die_c(column));
    Vec3Lsb v;
    for (int i = 0; i < 3; ++i) v[i] = units::round_saturate<std::int16_t>(raw[i]);
    return v;
  };
  out.gyr1_lsb = triad("gyr1");
  out.gyr2_lsb = triad("gyr2");
  out.acc1_lsb = triad("acc1");
  out.acc2_lsb = triad("acc2");
  out.comp_lsb = triad("comp");

  const auto noisy = [&](double c) { return c + o_.temp_noise_c * unit_(rng_); };
  out.temp_l3g4200d_lsb = units::round_saturate<std::int16_t>(kL3gTempZeroC - noisy(board_c + 0.5));
  out.temp_mpu6050_lsb = units::round_saturate<std::int16_t>((noisy(board_c + o_.mpu6050_die_offset_c) - 36.53) * 340.0);
  out.abs_p_temp_cdeg_c = units::round_saturate<std::int16_t>(noisy(board_c + 0.3) * 100.0);
  out.diff_p_temp_cdeg_c = units::round_saturate<std::int16_t>(noisy(board_c + 0.2) * 100.0);
  out.abs_p_cpa = units::round_saturate<std::int32_t>((o_.abs_pressure_pa + o_.abs_pressure_noise_pa * unit_(rng_)) * 100.0);
  out.diff_p_cpa = units::round_saturate<std::int32_t>(o_.diff_pressure_noise_pa * unit_(rng_) * 100.0);
  return out;
}

}  // namespace gimbal::sim
