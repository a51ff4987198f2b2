#pragma once
// The IMU board of the virtual gimbal: five 3-axis sensors sampled through
// imucal::simulate_raw at the true inner-rotor kinematics, temperatures, pressures
// and the IMU's own clock (docs/virtual-gimbal.md, "IMU").

#include <cstdint>
#include <functional>
#include <random>

#include <gimbal/protocol.hpp>
#include <gimbal/virtual_gimbal.hpp>
#include <imucal/kinematics.hpp>

namespace gimbal::sim {

// L3G4200D OUT_TEMP: −1 LSB per °C; this virtual chip reads 0 at 25 °C.
inline constexpr double kL3gTempZeroC = 25.0;

class ImuModel {
 public:
  using StateAt = std::function<imucal::GimbalState<double>(std::int64_t t_ns)>;
  explicit ImuModel(const VirtualGimbalOptions& options);

  // The sample the gateway stamps t_ns: each sensor sees the motion at
  // t_ns + τ + its own time offset. Bumps data_index.
  ImuSample sample(std::int64_t t_ns, const StateAt& state_at);

  // The latest and earliest instants sample() asks state_at() for, relative to t_ns.
  std::int64_t max_lead_ns() const noexcept { return max_lead_ns_; }
  std::int64_t max_lag_ns() const noexcept { return max_lag_ns_; }

 private:
  const VirtualGimbalOptions& o_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_{0.0, 1.0};
  Eigen::Vector3d up_W_;
  std::uint16_t data_index_ = 0;
  std::int64_t max_lead_ns_ = 0, max_lag_ns_ = 0;
};

}  // namespace gimbal::sim
