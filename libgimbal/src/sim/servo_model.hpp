#pragma once
// One smart servo of the virtual gimbal: plant, firmware controllers, encoder and
// measured rate (docs/virtual-gimbal.md, "Servo"). Times are integer nanoseconds of
// the gateway clock; the plant state is SI (rad, rad/s, rad/s²).

#include <array>
#include <cstdint>
#include <deque>
#include <random>

#include <gimbal/can_codec.hpp>
#include <gimbal/protocol.hpp>
#include <gimbal/virtual_gimbal.hpp>

namespace gimbal::sim {

inline constexpr std::int64_t kPlantStepNs = 250'000;  // 4 kHz

// The true motion of the shaft at one instant.
struct AxisState {
  std::int64_t t_ns = 0;
  double angle_rad = 0, rate_rad_s = 0, accel_rad_s2 = 0;
};

class ServoModel {
 public:
  ServoModel(const ServoModelOptions& options, std::uint64_t seed);

  // CAN side (the gateway decodes frames and calls these).
  void write_param(const ServoParamWrite& p);
  void command(ServoCommand c);
  void set_reference(const ServoReference& r) { reference_ = r; }

  // Integrates to t_ns (≥ the current time), running every controller step whose
  // instant is ≤ t_ns on the way.
  void advance_to(std::int64_t t_ns);
  // The 250 Hz sample: the controller step at or before t_ns (already run by advance_to);
  // bumps sample_seq.
  ServoState take_sample(std::int64_t t_ns);

  // True motion at t (linear between plant steps, from a short history; clamps to it).
  AxisState state_at(std::int64_t t_ns) const;
  AxisState state() const { return history_.back(); }
  bool started() const { return started_; }

 private:
  struct Gains {
    double kp = 0, ki = 0, kd = 0, limit = 1;
  };
  struct Snapshot {
    std::int64_t t_ns = 0;
    ServoState state;
  };
  void control_step();
  void plant_step(double h_s);
  Gains from_registers(int base) const;

  ServoModelOptions o_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_{0.0, 1.0};
  // Plant, SI.
  double omega_nl_, tau_m_, a_max_, beta_, coulomb_, cog_a_, max_rate_;
  std::int64_t control_period_ns_;
  std::int64_t t_ns_ = 0;
  std::int64_t next_control_ns_ = 0;
  double angle_ = 0, rate_ = 0, accel_ = 0;
  // Firmware.
  std::array<std::int32_t, 8> registers_{};        // written over CAN, applied on start
  Gains rate_gains_, angle_gains_;                 // in use
  bool started_ = false;
  ServoReference reference_{};
  double duty_ = 0;     // −1…1, held between controller steps
  bool drive_ = true;   // false: coasting (mode none)
  double rate_int_ = 0, angle_int_ = 0, last_rate_err_ = 0;
  double a_drive_ = 0;  // for the current estimate
  std::uint16_t sample_seq_ = 0;
  std::deque<Snapshot> snapshots_;
  std::deque<AxisState> history_;
};

}  // namespace gimbal::sim
