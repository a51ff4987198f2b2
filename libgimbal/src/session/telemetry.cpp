#include <algorithm>
#include <cmath>

#include <gimbal/telemetry.hpp>

namespace gimbal {

ServoSampleSi to_si(const ServoState& s, double t_device_s) noexcept {
  ServoSampleSi o;
  o.valid = true;
  o.t_device_s = t_device_s;
  o.sample_seq = s.sample_seq;
  o.mode = s.reference.mode;
  if (s.reference.mode == ControlMode::angle) o.angle_ref_rad = units::mdeg_to_rad(s.reference.value);
  if (s.reference.mode == ControlMode::rate) o.rate_ref_rad_s = units::mdeg_s_to_rad_s(s.reference.value);
  o.angle_meas_rad = units::ticks_to_rad(s.position_ticks);
  o.rate_meas_rad_s = units::mdeg_s_to_rad_s(s.rate_mdeg_s);
  o.current_a = units::ma_to_a(s.current_ma);
  o.pwm_duty = units::permille_to_duty(s.pwm_permille);
  return o;
}

ImuSampleSi to_si(const ImuData& m, double t_device_s) noexcept {
  ImuSampleSi o;
  const ImuSample& s = m.sample;
  o.valid = true;
  o.fresh = true;
  o.t_device_s = t_device_s;
  o.data_index = s.data_index;
  o.gyr1_lsb = s.gyr1_lsb;
  o.gyr2_lsb = s.gyr2_lsb;
  o.acc1_lsb = s.acc1_lsb;
  o.acc2_lsb = s.acc2_lsb;
  o.comp_lsb = s.comp_lsb;
  o.temp_l3g4200d_c = l3g4200d_temp_c(s.temp_l3g4200d_lsb);
  o.temp_mpu6050_c = mpu6050_temp_c(s.temp_mpu6050_lsb);
  o.abs_p_temp_c = units::cdeg_c_to_deg_c(s.abs_p_temp_cdeg_c);
  o.diff_p_temp_c = units::cdeg_c_to_deg_c(s.diff_p_temp_cdeg_c);
  o.abs_p_pa = units::cpa_to_pa(s.abs_p_cpa);
  o.diff_p_pa = units::cpa_to_pa(s.diff_p_cpa);
  o.sent_data_set_num = m.sent_data_set_num;
  return o;
}

TelemetryAssembler::TelemetryAssembler(TelemetryAssemblerOptions options) : o_(options) {}

double TelemetryAssembler::device_time_s(std::uint32_t t_gateway_us) {
  return static_cast<double>(clock_(t_gateway_us)) * 1e-6;
}

void TelemetryAssembler::feed(const ServoTelemetry& m) {
  const double t = device_time_s(m.t_gateway_us);
  ServoSampleSi s = to_si(m.state, t);
  if (reduced_) {
    (m.servo == ServoId::x ? detail_x_ : detail_y_) = s;
    return;
  }
  if (m.servo == ServoId::x) {
    if (last_x_seq_) {
      const auto step = static_cast<std::uint16_t>(s.sample_seq - *last_x_seq_);
      if (step > 1 && step < 0x8000) stats_.servo_x_lost += step - 1u;
    }
    last_x_seq_ = s.sample_seq;
    pending_x_.push_back(s);
  } else {
    ys_.push_back(s);
    if (ys_.size() > 64) ys_.pop_front();
  }
  advance(t);
}

void TelemetryAssembler::feed(const ImuData& m) {
  const double t = device_time_s(m.t_gateway_us);
  ImuSampleSi s = to_si(m, t);
  if (reduced_) {
    detail_imu_ = s;
    return;
  }
  if (last_imu_index_seen_) {
    const auto step = static_cast<std::uint16_t>(s.data_index - *last_imu_index_seen_);
    if (step == 0) return;  // the same sample again
    if (step > 1 && step < 0x8000) stats_.imu_lost += step - 1u;
  }
  last_imu_index_seen_ = s.data_index;
  ++stats_.imu_samples;
  imus_.push_back(s);
  if (imus_.size() > 64) imus_.pop_front();
  advance(t);
}

void TelemetryAssembler::feed(const ImuCalibrated& m) {
  for (auto it = imus_.rbegin(); it != imus_.rend(); ++it) {
    if (it->data_index != m.data_index) continue;
    it->cal_gyro_sensor = m.gyro_sensor;
    it->cal_accel_sensor = m.accel_sensor;
    it->gyro_cal_rad_s = m.gyro_rad_s;
    it->accel_cal_m_s2 = m.accel_m_s2;
    ++stats_.imu_calibrated;
    return;
  }
  ++stats_.imu_calibrated_unmatched;  // its sample was emitted already, lost, or reduced mode
}

void TelemetryAssembler::feed(const ReducedSample& r) {
  if (!reduced_) {
    // Switching modes: what was pending belongs to the full-mode stream.
    finish();
    reduced_ = true;
  }
  const double t = device_time_s(r.t_gateway_us);
  TelemetrySample out;
  out.t_device_s = t;
  auto servo = [&](const ServoSampleSi& detail, double ts, std::uint16_t seq, std::uint16_t ticks, std::int16_t rate) {
    ServoSampleSi s;
    if (detail.valid) {
      s = detail;
      s.detail_age_s = ts - detail.t_device_s;
    }
    s.valid = true;
    s.t_device_s = ts;
    s.sample_seq = seq;
    s.angle_meas_rad = units::ticks_to_rad(ticks);
    s.rate_meas_rad_s = units::ddeg_s_to_rad_s(rate);
    return s;
  };
  if (last_x_seq_) {
    // The gateway forwards every second X sample: a step of 2 is complete.
    const auto step = static_cast<std::uint16_t>(r.x_sample_seq - *last_x_seq_);
    if (step > 2 && step < 0x8000) stats_.servo_x_lost += (step - 2u) / 2u;
  }
  last_x_seq_ = r.x_sample_seq;
  out.x = servo(detail_x_, t, r.x_sample_seq, r.x_position_ticks, r.x_rate_ddeg_s);
  out.y = servo(detail_y_, t + r.y_dt_us * 1e-6, r.y_sample_seq, r.y_position_ticks, r.y_rate_ddeg_s);
  ImuSampleSi imu = detail_imu_;
  imu.valid = true;
  imu.t_device_s = t + r.imu_dt_us * 1e-6;
  imu.data_index = r.imu_data_index;
  imu.gyr1_lsb = r.gyr1_lsb;
  imu.gyr2_lsb = r.gyr2_lsb;
  imu.acc1_lsb = r.acc1_lsb;
  imu.acc2_lsb = r.acc2_lsb;
  imu.comp_lsb = r.comp_lsb;
  imu.fresh = !last_emitted_imu_index_ || *last_emitted_imu_index_ != r.imu_data_index;
  if (imu.fresh) {
    if (last_emitted_imu_index_) {
      const auto step = static_cast<std::uint16_t>(r.imu_data_index - *last_emitted_imu_index_);
      // Half-rate forwarding skips one sample in two by design; more is loss.
      if (step > 2 && step < 0x8000) stats_.imu_lost += step - 2u;
    }
    ++stats_.imu_samples;
  } else {
    ++stats_.imu_repeats;
  }
  last_emitted_imu_index_ = r.imu_data_index;
  out.imu = imu;
  ++stats_.samples;
  latest_ = out;
  done_.push_back(std::move(out));
}

void TelemetryAssembler::advance(double t_now_s) {
  while (!pending_x_.empty() && pending_x_.front().t_device_s <= t_now_s - o_.completion_horizon_s) {
    ServoSampleSi x = pending_x_.front();
    pending_x_.pop_front();
    complete(x);
  }
}

void TelemetryAssembler::finish() {
  while (!pending_x_.empty()) {
    ServoSampleSi x = pending_x_.front();
    pending_x_.pop_front();
    complete(x);
  }
}

ImuSampleSi TelemetryAssembler::imu_near(double t_s) {
  std::size_t best = imus_.size();
  double best_d = o_.imu_window_s;
  for (std::size_t i = 0; i < imus_.size(); ++i) {
    const double d = std::abs(imus_[i].t_device_s - t_s);
    if (d <= best_d) {
      best_d = d;
      best = i;
    }
  }
  ImuSampleSi s;
  if (best < imus_.size()) {
    s = imus_[best];
    // Older samples can no longer be nearest to a later tick.
    imus_.erase(imus_.begin(), imus_.begin() + static_cast<std::ptrdiff_t>(best));
  } else {
    while (!imus_.empty() && imus_.front().t_device_s < t_s - o_.imu_window_s) {
      last_imu_ = imus_.front();  // skipped over: keep it as the one to repeat
      imus_.pop_front();
    }
    s = last_imu_;
  }
  s.fresh = s.valid && (!last_emitted_imu_index_ || *last_emitted_imu_index_ != s.data_index);
  if (s.valid) last_emitted_imu_index_ = s.data_index;
  last_imu_ = s;
  return s;
}

void TelemetryAssembler::complete(ServoSampleSi x) {
  TelemetrySample out;
  out.t_device_s = x.t_device_s;
  out.x = x;
  std::size_t best = ys_.size();
  double best_d = o_.pair_window_s;
  for (std::size_t i = 0; i < ys_.size(); ++i) {
    const double d = std::abs(ys_[i].t_device_s - x.t_device_s);
    if (d <= best_d) {
      best_d = d;
      best = i;
    }
  }
  if (best < ys_.size()) {
    out.y = ys_[best];
    ys_.erase(ys_.begin(), ys_.begin() + static_cast<std::ptrdiff_t>(best) + 1);
  } else {
    ++stats_.unpaired_y;
    while (!ys_.empty() && ys_.front().t_device_s < x.t_device_s - o_.pair_window_s) ys_.pop_front();
  }
  out.imu = imu_near(x.t_device_s);
  if (out.imu.valid && !out.imu.fresh) ++stats_.imu_repeats;
  ++stats_.samples;
  latest_ = out;
  done_.push_back(std::move(out));
}

std::size_t TelemetryAssembler::take(std::vector<TelemetrySample>& out) {
  const std::size_t n = done_.size();
  out.insert(out.end(), std::make_move_iterator(done_.begin()), std::make_move_iterator(done_.end()));
  done_.clear();
  return n;
}

}  // namespace gimbal
