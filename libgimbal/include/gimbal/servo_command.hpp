#pragma once
// What the PC asks of the two servos, in SI, and the limits every command must
// respect. The value types the control layer streams and the profile layer
// generates; the wire form is <gimbal/protocol.hpp>'s Reference.

#include <cmath>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>

#include <gimbal/export.hpp>
#include <gimbal/protocol.hpp>
#include <imucal/error.hpp>

namespace gimbal {

inline constexpr double kDegToRad = std::numbers::pi / 180.0;
inline constexpr double kRadToDeg = 180.0 / std::numbers::pi;

// One servo's command. `value` unit per `mode`: angle rad (the user's angle, before
// the zero offset), rate rad/s, pwm duty in [−1, 1]; ignored for none.
struct ServoCommand {
  ControlMode mode = ControlMode::none;
  double value = 0.0;

  static constexpr ServoCommand none() noexcept { return {}; }
  static constexpr ServoCommand angle(double angle_rad) noexcept { return {ControlMode::angle, angle_rad}; }
  static constexpr ServoCommand rate(double rate_rad_s) noexcept { return {ControlMode::rate, rate_rad_s}; }
  static constexpr ServoCommand pwm(double duty) noexcept { return {ControlMode::pwm, duty}; }
  friend bool operator==(const ServoCommand&, const ServoCommand&) = default;
};

// Both servos' commands for one control tick.
struct GimbalCommand {
  ServoCommand x;  // outer axis
  ServoCommand y;  // inner axis
  friend bool operator==(const GimbalCommand&, const GimbalCommand&) = default;
};

// Limits of the gimbal (docs/spec/control-files.md): |rate| ≤ 360 deg/s by default,
// the slip rings allow at most 100 rpm (600 deg/s); the smaller one applies.
// Both axes turn endlessly, so angles are limited only when max_abs_angle_rad is finite.
struct ControlLimits {
  double max_rate_rad_s = 360.0 * kDegToRad;
  double slip_ring_max_rpm = 100.0;
  double max_abs_angle_rad = INFINITY;
  double max_pwm_duty = 1.0;

  // The rate limit that applies: min(max_rate_rad_s, slip rings).
  double rate_limit_rad_s() const noexcept {
    const double ring = slip_ring_max_rpm * 2.0 * std::numbers::pi / 60.0;
    return max_rate_rad_s < ring ? max_rate_rad_s : ring;
  }
  // Empty when valid; else what is wrong.
  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

// Errc::invalid_data naming `axis` ("x"/"y") and the limit when the command breaks a
// limit or its value is not finite. User-edge units (deg, deg/s) in the message.
GIMBAL_EXPORT imucal::Result<void> check_command(const ServoCommand& c, const ControlLimits& limits,
                                                 std::string_view axis);
GIMBAL_EXPORT imucal::Result<void> check_command(const GimbalCommand& c, const ControlLimits& limits);

// Encoder angle of each axis's user zero (the levelled position; `gimbal-ctl zero`).
// A user angle a is the encoder angle a + zero; recorded angles are encoder − zero.
struct ZeroOffsets {
  double x_rad = 0.0;
  double y_rad = 0.0;
  bool is_zero() const noexcept { return x_rad == 0.0 && y_rad == 0.0; }
  friend bool operator==(const ZeroOffsets&, const ZeroOffsets&) = default;
};

// SI command → wire reference: angles + zero wrapped to [0, 360000) mdeg, rates in
// mdeg/s, PWM in permille, none as 0 (rounded, saturated).
GIMBAL_EXPORT ServoReference to_wire(const ServoCommand& c, double zero_rad) noexcept;
GIMBAL_EXPORT Reference to_wire(const GimbalCommand& c, const ZeroOffsets& zero,
                                std::uint8_t config_counter) noexcept;

}  // namespace gimbal
