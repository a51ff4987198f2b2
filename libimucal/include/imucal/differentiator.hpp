#pragma once
// Smoothing differentiator for encoder angles: a local polynomial least-squares
// fit (Savitzky–Golay) around every sample, evaluated at that sample.
//
// Why: the encoder is quantised to 4096 counts/rev (0.088°, σ_q = 0.025°) and has
// ~0.06° transition noise, so a first difference at 250 Hz has ≈ 20 °/s noise and
// a second difference is useless. A local polynomial fit over ±m samples trades
// noise against bias. Noise in the *reference rate* only adds variance to the
// fit (it sits on the target side of the regression), but a bias that follows
// the motion does not average out: a quadratic fit (centre rate noise
//   σ_rate = σ·√(3 / (m(m+1)(2m+1))) / Δt ≈ 0.40 °/s for σ = 0.065°, m = 13)
// mis-estimates the rate where the servo's acceleration switches on and off,
// and since those errors correlate with the rate change they bias gyro scale by
// ≈ 500 ppm on the multi-rate profile; a cubic has 2.3× the noise but ≈ 50 ppm
// bias, so the default is cubic. The angular acceleration enters the lever-arm
// term α×r as a *regressor*, where noise does bias the fit (errors in
// variables), so it uses a wider window: 0.12 s gives ≈ 0.3 mm lever-arm error
// on synthetic runs, against ≈ 10 mm at 0.06 s (noise) and ≈ 0.7 mm at 0.24 s
// (blurred ramps). Non-uniform time stamps (receive-time jitter) are fitted
// exactly in t; uniformly sampled data take a convolution fast path.
//
// Window ends: the window is shifted to stay inside the data (same number of
// points, evaluated off-centre), so the first and last samples stay usable.

#include <span>
#include <string>
#include <vector>

#include <imucal/export.hpp>

namespace imucal {

struct DifferentiatorOptions {
  double rate_window_s = 0.1;    // full width for value and first derivative
  double accel_window_s = 0.12;  // full width for the second derivative
  int order = 3;                 // polynomial degree, 2..4

  // Empty when valid, else a message naming the bad field.
  IMUCAL_EXPORT std::string validate() const;
};

struct Derivatives {
  std::vector<double> value;   // smoothed x
  std::vector<double> rate;    // dx/dt, units of x per s
  std::vector<double> accel;   // d²x/dt², units of x per s²
};

// t_s strictly increasing, same length as x, at least order+1 samples.
// Throws std::invalid_argument on a contract violation (sizes, non-increasing t).
IMUCAL_EXPORT Derivatives smooth_derivatives(std::span<const double> t_s, std::span<const double> x,
                                             const DifferentiatorOptions& options = {});

}  // namespace imucal
