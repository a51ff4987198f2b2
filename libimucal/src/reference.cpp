#include <cmath>
#include <imucal/reference.hpp>
#include <imucal/time_base.hpp>

namespace imucal {

std::string_view to_string(RateSource s) noexcept {
  switch (s) {
    case RateSource::encoder: return "encoder";
    case RateSource::servo: return "servo";
  }
  return "?";
}

std::optional<RateSource> parse_rate_source(std::string_view s) noexcept {
  if (s == "encoder") return RateSource::encoder;
  if (s == "servo") return RateSource::servo;
  return std::nullopt;
}

std::string ReferenceOptions::validate() const { return differentiator.validate(); }

Result<Motion> reference_motion(const RunLog& log, const ReferenceOptions& options) {
  if (const auto err = options.validate(); !err.empty()) return fail(Errc::invalid_data, err);
  const bool servo = options.rate_source == RateSource::servo;
  std::vector<std::string_view> needed = {"t", "x_angle_meas", "y_angle_meas"};
  if (servo) needed.insert(needed.end(), {"x_w_meas", "y_w_meas"});
  for (auto name : needed)
    if (!log.has(name)) return fail(Errc::invalid_data, "the log has no column '" + std::string(name) + "'");

  auto tb = time_base(log);  // the rows' sample instants (time_base.hpp)
  if (!tb) return std::unexpected(tb.error());
  const auto& t = tb->instant_s;
  const auto& ax = log.at("x_angle_meas");
  const auto& ay = log.at("y_angle_meas");
  const RunLog::Column* wx = servo ? &log.at("x_w_meas") : nullptr;
  const RunLog::Column* wy = servo ? &log.at("y_w_meas") : nullptr;

  Motion m;
  std::vector<double> outer_rad, inner_rad;
  m.t_s.reserve(log.rows());
  m.row.reserve(log.rows());
  outer_rad.reserve(log.rows());
  inner_rad.reserve(log.rows());
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (!std::isfinite(t[i]) || !std::isfinite(ax[i]) || !std::isfinite(ay[i])) continue;
    if (servo && (!std::isfinite((*wx)[i]) || !std::isfinite((*wy)[i]))) continue;
    m.t_s.push_back(t[i]);
    m.row.push_back(i);
    outer_rad.push_back(ax[i]);  // deg until unwrapped below
    inner_rad.push_back(ay[i]);
  }
  const auto min_rows = static_cast<std::size_t>(4 * (options.differentiator.order + 1));
  if (m.t_s.size() < min_rows)
    return fail(Errc::invalid_data, "too few rows with time and both encoder angles (" +
                                        std::to_string(m.t_s.size()) + ")");

  if (options.encoder_lut_x) apply_lut_to_angles(outer_rad, *options.encoder_lut_x);
  if (options.encoder_lut_y) apply_lut_to_angles(inner_rad, *options.encoder_lut_y);
  // Idempotent on unwrapped angles; logs built in memory may still be wrapped.
  unwrap_deg(outer_rad);
  unwrap_deg(inner_rad);
  for (auto& v : outer_rad) v *= kDegToRad;
  for (auto& v : inner_rad) v *= kDegToRad;
  const Derivatives dx = smooth_derivatives(m.t_s, outer_rad, options.differentiator);
  const Derivatives dy = smooth_derivatives(m.t_s, inner_rad, options.differentiator);
  m.state.resize(m.t_s.size());
  for (std::size_t k = 0; k < m.t_s.size(); ++k) {
    auto& s = m.state[k];
    // The smoothed angle: same local fit as the rate, a third of the quantisation noise.
    s.outer_rad = dx.value[k];
    s.inner_rad = dy.value[k];
    s.outer_rate_rad_s = servo ? (*wx)[m.row[k]] * kDegToRad : dx.rate[k];
    s.inner_rate_rad_s = servo ? (*wy)[m.row[k]] * kDegToRad : dy.rate[k];
    s.outer_accel_rad_s2 = dx.accel[k];
    s.inner_accel_rad_s2 = dy.accel[k];
  }
  return m;
}

}  // namespace imucal
