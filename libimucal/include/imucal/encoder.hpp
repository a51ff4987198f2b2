#pragma once
// The servo's magnetic encoder as a forward model: the one definition that the
// synthetic generator, the virtual gimbal and the lookup-table tests share.
//
// Reading of a true shaft angle θ (rad):
//   θ_read = θ + e(θ) + n,    e(θ) = Σ_k a_k · sin(k·θ + φ_k)
// quantised to `counts_per_rev` and wrapped to [0, counts_per_rev). n is white
// transition noise (rad rms). All-zero harmonics and noise give a perfect
// (quantised) encoder.

#include <cstdint>
#include <random>
#include <vector>

#include <imucal/export.hpp>

namespace imucal {

struct EncoderHarmonic {
  int order = 1;              // cycles per revolution
  double amplitude_rad = 0;   // a_k
  double phase_rad = 0;       // φ_k
};

struct EncoderModel {
  int counts_per_rev = 4096;
  std::vector<EncoderHarmonic> harmonics;
  double noise_rms_rad = 0;

  // e(θ), rad.
  IMUCAL_EXPORT double error_rad(double true_angle_rad) const;
  // Integer reading in [0, counts_per_rev); `rng` may be null when noise_rms_rad is 0.
  IMUCAL_EXPORT std::int32_t read_counts(double true_angle_rad, std::mt19937_64* rng) const;
  // Counts → rad in [0, 2π).
  double counts_to_rad(std::int32_t counts) const {
    return static_cast<double>(counts) * (6.283185307179586 / counts_per_rev);
  }
  // Peak of |e| over a revolution (sum of amplitudes bound), rad.
  IMUCAL_EXPORT double max_error_bound_rad() const;
};

}  // namespace imucal
