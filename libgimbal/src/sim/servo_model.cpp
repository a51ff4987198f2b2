#include "sim/servo_model.hpp"

#include <algorithm>
#include <cmath>

#include <gimbal/units.hpp>
#include <imucal/kinematics.hpp>

namespace gimbal::sim {
namespace {

constexpr double kQ16 = 65536.0;
constexpr std::size_t kHistorySteps = 2048;  // 0.5 s of plant steps: covers |τ| and a tick
constexpr std::size_t kSnapshots = 64;
// The angle loop brakes along √(2·a·|e|) with this share of a_max, so a long move
// arrives without overshoot on the current limit.
constexpr double kBrakeShare = 0.8;

double wrap180(double deg) {
  double r = std::fmod(deg + 180.0, 360.0);
  if (r < 0) r += 360.0;
  return r - 180.0;
}

std::int32_t to_q16(double v) { return units::round_saturate<std::int32_t>(v * kQ16); }

}  // namespace

ServoModel::ServoModel(const ServoModelOptions& o, std::uint64_t seed)
    : o_(o),
      rng_(seed),
      omega_nl_(o.no_load_rate_deg_s * imucal::kDegToRad),
      tau_m_(o.motor_time_constant_s),
      a_max_(o.max_accel_deg_s2 * imucal::kDegToRad),
      beta_(o.viscous_friction_per_s),
      coulomb_(o.coulomb_friction_deg_s2 * imucal::kDegToRad),
      cog_a_(o.cogging_accel_deg_s2 * imucal::kDegToRad),
      max_rate_(o.max_rate_deg_s),
      control_period_ns_(static_cast<std::int64_t>(std::llround(1e9 / o.control_rate_hz))),
      angle_(o.start_angle_deg * imucal::kDegToRad) {
  const auto put = [&](int base, const ServoGains& g) {
    registers_[base + 0] = to_q16(g.kp);
    registers_[base + 1] = to_q16(g.ki);
    registers_[base + 2] = to_q16(g.kd);
    registers_[base + 3] = static_cast<std::int32_t>(std::lround(g.output_limit_permille));
  };
  put(0, o.angle_gains);
  put(4, o.rate_gains);
  angle_gains_ = from_registers(0);
  rate_gains_ = from_registers(4);
  history_.push_back({0, angle_, 0.0, 0.0});
}

ServoModel::Gains ServoModel::from_registers(int base) const {
  Gains g;
  g.kp = registers_[base + 0] / kQ16;
  g.ki = registers_[base + 1] / kQ16;
  g.kd = registers_[base + 2] / kQ16;
  g.limit = std::clamp(registers_[base + 3], 0, 1000) / 1000.0;
  return g;
}

void ServoModel::write_param(const ServoParamWrite& p) { registers_[static_cast<std::size_t>(p.param)] = p.value; }

void ServoModel::command(ServoCommand c) {
  if (c == ServoCommand::start) {
    angle_gains_ = from_registers(0);
    rate_gains_ = from_registers(4);
    started_ = true;
  } else {
    started_ = false;
  }
  rate_int_ = angle_int_ = last_rate_err_ = 0;
}

void ServoModel::advance_to(std::int64_t t_ns) {
  while (true) {
    if (t_ns_ >= next_control_ns_) {
      control_step();
      next_control_ns_ += control_period_ns_;
    }
    if (t_ns_ >= t_ns) break;
    const std::int64_t step = std::min({kPlantStepNs, t_ns - t_ns_, next_control_ns_ - t_ns_});
    plant_step(static_cast<double>(step) * 1e-9);
    t_ns_ += step;
    history_.push_back({t_ns_, angle_, rate_, accel_});
    if (history_.size() > kHistorySteps) history_.pop_front();
  }
}

void ServoModel::plant_step(double h) {
  a_drive_ = drive_ ? std::clamp((omega_nl_ * duty_ - rate_) / tau_m_, -a_max_, a_max_) : 0.0;
  const double a0 = a_drive_ - beta_ * rate_ + cog_a_ * std::sin(o_.cogging_cycles_per_rev * angle_ + o_.cogging_phase_rad);
  double w = rate_;
  if (w != 0.0) {
    w += h * (a0 - std::copysign(coulomb_, w));
    if (w * rate_ < 0.0) w = 0.0;  // dry friction stops the shaft; it cannot reverse it
  } else if (std::abs(a0) > coulomb_) {
    w += h * (a0 - std::copysign(coulomb_, a0));
  }
  accel_ = (w - rate_) / h;
  angle_ += 0.5 * h * (rate_ + w);
  rate_ = w;
}

void ServoModel::control_step() {
  const double dt = static_cast<double>(control_period_ns_) * 1e-9;
  const imucal::EncoderModel& enc = o_.encoder;
  const std::int32_t raw = enc.read_counts(angle_, enc.noise_rms_rad > 0 ? &rng_ : nullptr);
  std::int32_t pos = raw;
  if (o_.firmware_lut) pos = o_.firmware_lut->correct_counts_firmware(raw);
  pos %= enc.counts_per_rev;
  if (pos < 0) pos += enc.counts_per_rev;
  const double meas_deg = pos * (360.0 / enc.counts_per_rev);
  // The rate comes from the motor side (through the gearbox), not from the output
  // encoder: its periodic error never enters the rate loop, which is why a
  // constant-rate run shows that error in the angle (the seed's LUT procedure).
  const double meas_dps = rate_ * imucal::kRadToDeg + o_.rate_noise_deg_s * unit_(rng_);

  ServoReference used = started_ ? reference_ : ServoReference{ControlMode::rate, 0};
  drive_ = used.mode != ControlMode::none;
  const auto rate_loop = [&](double ref_dps) {
    const Gains& g = rate_gains_;
    const double e = std::clamp(ref_dps, -max_rate_, max_rate_) - meas_dps;
    const double lim = g.limit * 1000.0;
    const double de = (e - last_rate_err_) / dt;
    last_rate_err_ = e;
    double u = g.kp * e + g.ki * rate_int_ + g.kd * de;
    // Anti-windup: integrate only while the output is not pushed further into its limit.
    if (!((u >= lim && e > 0) || (u <= -lim && e < 0))) {
      rate_int_ += e * dt;
      u = g.kp * e + g.ki * rate_int_ + g.kd * de;
    }
    return std::clamp(u, -lim, lim) / 1000.0;
  };
  switch (used.mode) {
    case ControlMode::none:
      duty_ = 0.0;
      rate_int_ = angle_int_ = 0.0;
      break;
    case ControlMode::pwm:
      duty_ = std::clamp(used.value, -1000, 1000) / 1000.0;
      break;
    case ControlMode::rate:
      duty_ = rate_loop(used.value / 1000.0);
      break;
    case ControlMode::angle: {
      const Gains& g = angle_gains_;
      const double e = wrap180(used.value / 1000.0 - meas_deg);
      const double lim = std::min(g.limit * max_rate_, std::sqrt(2.0 * kBrakeShare * o_.max_accel_deg_s2 * std::abs(e)));
      double w = g.kp * e + g.ki * angle_int_ - g.kd * meas_dps;
      if (std::abs(w) < lim) {
        angle_int_ += e * dt;
        w = g.kp * e + g.ki * angle_int_ - g.kd * meas_dps;
      }
      duty_ = rate_loop(std::clamp(w, -lim, lim));
      break;
    }
  }

  ServoState s;
  s.position_ticks = static_cast<std::uint16_t>(pos);
  s.rate_mdeg_s = units::round_saturate<std::int32_t>(meas_dps * 1000.0);
  const double amps = drive_ ? a_drive_ / a_max_ * o_.current_at_max_accel_a : 0.0;
  s.current_ma = units::round_saturate<std::int16_t>(amps * 1000.0 + o_.current_noise_ma * unit_(rng_));
  s.pwm_permille = units::duty_to_permille(duty_);
  s.reference = used;
  snapshots_.push_back({t_ns_, s});
  if (snapshots_.size() > kSnapshots) snapshots_.pop_front();
}

ServoState ServoModel::take_sample(std::int64_t t_ns) {
  ServoState s{};
  for (auto it = snapshots_.rbegin(); it != snapshots_.rend(); ++it)
    if (it->t_ns <= t_ns) {
      s = it->state;
      break;
    }
  s.sample_seq = sample_seq_++;
  return s;
}

AxisState ServoModel::state_at(std::int64_t t_ns) const {
  if (t_ns <= history_.front().t_ns) return history_.front();
  if (t_ns >= history_.back().t_ns) return history_.back();
  // Plant steps are uniform except around controller instants: search from the back.
  auto hi = std::lower_bound(history_.begin(), history_.end(), t_ns,
                             [](const AxisState& a, std::int64_t t) { return a.t_ns < t; });
  const AxisState& b = *hi;
  if (b.t_ns == t_ns) return b;
  const AxisState& a = *(hi - 1);
  const double f = static_cast<double>(t_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
  // The acceleration is constant over a step (b.accel), the angle follows the rate's integral.
  const double h = static_cast<double>(t_ns - a.t_ns) * 1e-9;
  AxisState r;
  r.t_ns = t_ns;
  r.rate_rad_s = a.rate_rad_s + f * (b.rate_rad_s - a.rate_rad_s);
  r.angle_rad = a.angle_rad + 0.5 * h * (a.rate_rad_s + r.rate_rad_s);
  r.accel_rad_s2 = b.accel_rad_s2;
  return r;
}

}  // namespace gimbal::sim
