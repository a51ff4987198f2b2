#include <cmath>
#include <imucal/encoder.hpp>

namespace imucal {

double EncoderModel::error_rad(double theta) const {
  double e = 0;
  for (const auto& h : harmonics) e += h.amplitude_rad * std::sin(h.order * theta + h.phase_rad);
  return e;
}

std::int32_t EncoderModel::read_counts(double theta, std::mt19937_64* rng) const {
  double read = theta + error_rad(theta);
  if (noise_rms_rad > 0 && rng) read += std::normal_distribution<double>(0.0, noise_rms_rad)(*rng);
  const double per_rad = counts_per_rev / 6.283185307179586;
  auto c = static_cast<std::int64_t>(std::floor(read * per_rad + 0.5));
  c %= counts_per_rev;
  if (c < 0) c += counts_per_rev;
  return static_cast<std::int32_t>(c);
}

double EncoderModel::max_error_bound_rad() const {
  double s = 0;
  for (const auto& h : harmonics) s += std::abs(h.amplitude_rad);
  return s;
}

}  // namespace imucal
