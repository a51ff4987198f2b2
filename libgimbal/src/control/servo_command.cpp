#include <cmath>

#include <fmt/format.h>
#include <gimbal/servo_command.hpp>
#include <gimbal/units.hpp>

namespace gimbal {

std::optional<std::string> ControlLimits::validate() const {
  if (!(max_rate_rad_s > 0) || !std::isfinite(max_rate_rad_s)) return "max_rate_rad_s must be finite and > 0";
  if (!(slip_ring_max_rpm > 0) || !std::isfinite(slip_ring_max_rpm)) return "slip_ring_max_rpm must be finite and > 0";
  if (!(max_abs_angle_rad > 0)) return "max_abs_angle_rad must be > 0 (infinity: no limit)";
  if (!(max_pwm_duty > 0 && max_pwm_duty <= 1)) return "max_pwm_duty must be in (0, 1]";
  return std::nullopt;
}

imucal::Result<void> check_command(const ServoCommand& c, const ControlLimits& limits, std::string_view axis) {
  using imucal::Errc;
  if (c.mode == ControlMode::none) return {};
  if (!std::isfinite(c.value))
    return imucal::fail(Errc::invalid_data, fmt::format("{}: {} value is not finite", axis, to_string(c.mode)));
  switch (c.mode) {
    case ControlMode::rate:
      if (std::abs(c.value) > limits.rate_limit_rad_s() * (1 + 1e-12))
        return imucal::fail(Errc::invalid_data,
                            fmt::format("{}: rate {:g} deg/s exceeds the limit of {:g} deg/s", axis,
                                        c.value * kRadToDeg, limits.rate_limit_rad_s() * kRadToDeg));
      break;
    case ControlMode::angle:
      if (std::abs(c.value) > limits.max_abs_angle_rad)
        return imucal::fail(Errc::invalid_data,
                            fmt::format("{}: angle {:g} deg exceeds the limit of {:g} deg", axis,
                                        c.value * kRadToDeg, limits.max_abs_angle_rad * kRadToDeg));
      break;
    case ControlMode::pwm:
      if (std::abs(c.value) > limits.max_pwm_duty)
        return imucal::fail(Errc::invalid_data, fmt::format("{}: PWM duty {:g} exceeds the limit of {:g}", axis,
                                                            c.value, limits.max_pwm_duty));
      break;
    case ControlMode::none: break;
  }
  return {};
}

imucal::Result<void> check_command(const GimbalCommand& c, const ControlLimits& limits) {
  if (auto r = check_command(c.x, limits, "x"); !r) return r;
  return check_command(c.y, limits, "y");
}

ServoReference to_wire(const ServoCommand& c, double zero_rad) noexcept {
  ServoReference r;
  r.mode = c.mode;
  switch (c.mode) {
    case ControlMode::none: r.value = 0; break;
    case ControlMode::angle: {
      std::int32_t mdeg = units::rad_to_mdeg(c.value + zero_rad) % 360'000;
      if (mdeg < 0) mdeg += 360'000;
      r.value = mdeg;
      break;
    }
    case ControlMode::rate: r.value = units::rad_s_to_mdeg_s(c.value); break;
    case ControlMode::pwm: r.value = units::duty_to_permille(c.value); break;
  }
  return r;
}

Reference to_wire(const GimbalCommand& c, const ZeroOffsets& zero, std::uint8_t config_counter) noexcept {
  return Reference{config_counter, to_wire(c.x, zero.x_rad), to_wire(c.y, zero.y_rad)};
}

}  // namespace gimbal
