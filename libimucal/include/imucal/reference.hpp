#pragma once
// From a run log to the gimbal's reference motion in SI: the angles of both
// axes (encoder, unwrapped) and their rates and accelerations, per log row —
// the input of the reference kinematics (kinematics.hpp).

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/differentiator.hpp>
#include <imucal/encoder_lut.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/run_log.hpp>

namespace imucal {

// Where the reference rates come from.
enum class RateSource {
  encoder,  // smoothing differentiator on the encoder angles (default)
  servo,    // the servos' measured rates (x_w_meas, y_w_meas); accel still from the encoder
};
IMUCAL_EXPORT std::string_view to_string(RateSource s) noexcept;
IMUCAL_EXPORT std::optional<RateSource> parse_rate_source(std::string_view s) noexcept;

struct ReferenceOptions {
  RateSource rate_source = RateSource::encoder;
  DifferentiatorOptions differentiator;
  // Encoder lookup tables (encoder_lut.hpp) applied to x_angle_meas / y_angle_meas
  // before anything else, as the servo firmware would; null = none.
  std::shared_ptr<const EncoderLut> encoder_lut_x, encoder_lut_y;
  IMUCAL_EXPORT std::string validate() const;
};

struct Motion {
  std::vector<double> t_s;                 // row time, s
  std::vector<GimbalState<double>> state;  // SI
  std::vector<std::size_t> row;            // index of the log row each entry came from
  std::size_t size() const noexcept { return t_s.size(); }
};

// Rows whose t or encoder angles are missing are skipped. The rows' instants come from
// time_base() (t may be a receive time that jitters and repeats). Errors: missing
// columns (`t`, `x_angle_meas`, `y_angle_meas`; `x_w_meas`/`y_w_meas` for
// RateSource::servo), a time base that cannot be derived, too few rows.
IMUCAL_EXPORT Result<Motion> reference_motion(const RunLog& log, const ReferenceOptions& options = {});

}  // namespace imucal
