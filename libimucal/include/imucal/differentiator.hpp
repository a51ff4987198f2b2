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
// variables: the lever arm comes out short), so it uses a wider window. The
// window's blur of the ramps would bias the other way, but the fit's matched
// filter (fit.hpp; effective_kernels below) puts the same blur on the sensor
// side, so the window only trades noise against resolution: 0.24 s gives
// ≈ 0.13 mm lever-arm error on a perfect-encoder synthetic run, against 0.2 mm
// at 0.18 s and 0.8 mm at 0.12 s. (Without the matched filter 0.12 s was best,
// 0.3 mm there, but 2.8 mm on the virtual gimbal's sharper 2000 °/s² ramps.)
// Non-uniform time stamps (receive-time jitter) are fitted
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
  double accel_window_s = 0.24;  // full width for the second derivative
  int order = 3;                 // polynomial degree, 2..4

  // Empty when valid, else a message naming the bad field.
  IMUCAL_EXPORT std::string validate() const;
};

struct Derivatives {
  std::vector<double> value;   // smoothed x
  std::vector<double> rate;    // dx/dt, units of x per s
  std::vector<double> accel;   // d²x/dt², units of x per s²
};

// The smoothing the differentiator applies to the derivatives themselves, as
// centred tap weights on uniformly sampled signals (each set sums to 1):
//   rate_s  = Σ_j rate[j]·ω(t + j·Δt)   ≈ the `rate` smooth_derivatives returns for ω = dx/dt
//   accel_s = Σ_j accel[j]·α(t + j·Δt)  ≈ the `accel` it returns for α = d²x/dt²
// (summation by parts of the Savitzky–Golay weights). A measured rate or
// acceleration filtered with these compares like with like against the encoder
// reference: both carry the same smoothing, so the content the window removes
// (the corners of the servo's acceleration ramps) biases neither side (the
// matched filter of fit.hpp).
struct EffectiveKernels {
  std::vector<double> rate, accel;  // 2m+1 taps each, index m is the centre
  double dt_s = 0;                  // the step they are for: the median step of t_s
};
// For the time stamps given to smooth_derivatives (its window sizes follow their
// median step). Throws std::invalid_argument as smooth_derivatives does.
IMUCAL_EXPORT EffectiveKernels effective_kernels(std::span<const double> t_s, const DifferentiatorOptions& options = {});

// t_s strictly increasing, same length as x, at least order+1 samples.
// Throws std::invalid_argument on a contract violation (sizes, non-increasing t).
IMUCAL_EXPORT Derivatives smooth_derivatives(std::span<const double> t_s, std::span<const double> x,
                                             const DifferentiatorOptions& options = {});

}  // namespace imucal
