#pragma once
// Raw wire units ⇄ SI for the session layer (see <gimbal/protocol.hpp> for the units).
// Header-only, constexpr, no allocation. Conversions to wire units round to nearest
// and saturate at the field's range.

#include <cstdint>
#include <limits>
#include <numbers>
#include <type_traits>

namespace gimbal::units {

inline constexpr double kTicksPerRev = 4096.0;
inline constexpr double kRadPerTick = 2.0 * std::numbers::pi / kTicksPerRev;
inline constexpr double kRadPerMdeg = std::numbers::pi / 180'000.0;
inline constexpr double kRadPerDdeg = std::numbers::pi / 1'800.0;

constexpr double ticks_to_rad(std::uint16_t position_ticks) noexcept { return position_ticks * kRadPerTick; }
constexpr double mdeg_to_rad(std::int32_t v_mdeg) noexcept { return v_mdeg * kRadPerMdeg; }
constexpr double mdeg_s_to_rad_s(std::int32_t v_mdeg_s) noexcept { return v_mdeg_s * kRadPerMdeg; }
constexpr double ddeg_s_to_rad_s(std::int16_t v_ddeg_s) noexcept { return v_ddeg_s * kRadPerDdeg; }
constexpr double ma_to_a(std::int16_t current_ma) noexcept { return current_ma * 1e-3; }
constexpr double permille_to_duty(std::int16_t pwm_permille) noexcept { return pwm_permille * 1e-3; }
constexpr double cpa_to_pa(std::int32_t p_cpa) noexcept { return p_cpa * 1e-2; }
constexpr double cdeg_c_to_deg_c(std::int16_t t_cdeg_c) noexcept { return t_cdeg_c * 1e-2; }

template <class Int>
constexpr Int round_saturate(double v) noexcept {
  constexpr double lo = static_cast<double>(std::numeric_limits<Int>::min());
  constexpr double hi = static_cast<double>(std::numeric_limits<Int>::max());
  if (!(v == v)) return 0;  // NaN
  const double r = v < 0 ? v - 0.5 : v + 0.5;
  if (r <= lo) return std::numeric_limits<Int>::min();
  if (r >= hi) return std::numeric_limits<Int>::max();
  return static_cast<Int>(r);
}

constexpr std::int32_t rad_to_mdeg(double angle_rad) noexcept {
  return round_saturate<std::int32_t>(angle_rad / kRadPerMdeg);
}
constexpr std::int32_t rad_s_to_mdeg_s(double rate_rad_s) noexcept {
  return round_saturate<std::int32_t>(rate_rad_s / kRadPerMdeg);
}
// The reduced mode's rate field, from a full-resolution rate.
constexpr std::int16_t mdeg_s_to_ddeg_s(std::int32_t rate_mdeg_s) noexcept {
  return round_saturate<std::int16_t>(rate_mdeg_s / 100.0);
}
constexpr std::int16_t duty_to_permille(double duty) noexcept {
  return round_saturate<std::int16_t>(duty * 1000.0);
}

// Extends a wrapping counter (the 32-bit µs clocks, 16-bit sample counters) to 64
// bits, assuming consecutive values are less than half the range apart.
template <class UInt>
class Unwrapper {
 public:
  constexpr std::int64_t operator()(UInt v) noexcept {
    if (!have_) {
      have_ = true;
      last_ = v;
      total_ = v;
      return total_;
    }
    using S = std::make_signed_t<UInt>;
    total_ += static_cast<S>(static_cast<UInt>(v - last_));
    last_ = v;
    return total_;
  }

 private:
  bool have_ = false;
  UInt last_ = 0;
  std::int64_t total_ = 0;
};

}  // namespace gimbal::units
