#pragma once
// Identification of a servo's rate loop (gimbal-ctl identify): a periodic multisine
// rate reference, its frequency response from the commanded to the measured rate
// (H1 at the excited lines, coherence), the fit of
//   H(s) = K·ωn² / (s² + 2ζωn·s + ωn²) · e^(−sT)
// and the saturation seen at each amplitude. Pure maths, no I/O, no clock; SI units.

#include <array>
#include <complex>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <gimbal/export.hpp>
#include <gimbal/profile.hpp>
#include <gimbal/virtual_gimbal.hpp>
#include <imucal/error.hpp>

namespace gimbal {

// A periodic sum of sines on the lines k/period_s, Schroeder phases (low crest
// factor). Rate amplitudes are flat up to corner_hz and fall as 1/f above it (equal
// acceleration per line), scaled so the commanded acceleration peaks at peak_accel.
struct MultisineOptions {
  double period_s = 1.0;         // the frequency resolution is 1/period_s
  std::vector<double> lines_hz;  // each a multiple of 1/period_s, below the Nyquist frequency
  double corner_hz = 4.0;
  double peak_accel_rad_s2 = 7.0;  // of the commanded rate over one period
  double offset_rad_s = 0.0;       // mean rate: keeps the shaft turning one way (dry friction)
  double sample_rate_hz = 250.0;   // the references' rate; where peaks are searched

  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

struct Multisine {
  double period_s = 1.0, offset_rad_s = 0.0;
  std::vector<double> lines_hz, amplitude_rad_s, phase_rad;
  double peak_rate_rad_s = 0.0;    // max |rate| over a period (offset included)
  double peak_accel_rad_s2 = 0.0;  // max |d rate/dt| over a period

  GIMBAL_EXPORT double rate(double t_s) const noexcept;
  GIMBAL_EXPORT double accel(double t_s) const noexcept;
};

// Throws std::invalid_argument when options fail validate().
GIMBAL_EXPORT Multisine make_multisine(const MultisineOptions& options);

// About log-spaced lines from 1/period_s to f_max_hz on the grid k/period_s (each once).
GIMBAL_EXPORT std::vector<double> multisine_lines(double period_s, double f_max_hz, std::size_t count);

struct FrfPoint {
  double f_hz = 0.0;
  std::complex<double> h;  // measured / commanded
  double coherence = 0.0;  // γ² over the periods
  double sigma = 0.0;      // 1σ of Re h and of Im h, from the coherence
};

// H1 estimate at `lines_hz` from u (commanded) and y (measured) sampled uniformly at
// sample_rate_hz over whole periods of period_samples each (at least two periods;
// the caller drops the transient). σ² = |H|²(1 − γ²)/(2·n·γ²), n periods, floored
// at 1e-4·|H| so a noise-free record still weighs its lines finitely.
GIMBAL_EXPORT imucal::Result<std::vector<FrfPoint>> estimate_frf(std::span<const double> u, std::span<const double> y,
                                                                 double sample_rate_hz, std::size_t period_samples,
                                                                 std::span<const double> lines_hz);

struct RateLoopModel {
  // 2: K·ωn²/(s² + 2ζωn·s + ωn²)·e^(−sT); 1: K·ωn/(s + ωn)·e^(−sT) (ζ is NaN).
  int order = 2;
  double gain = 1.0, wn_rad_s = 0.0, zeta = 0.0, delay_s = 0.0;
  // 1σ of gain, ωn, ζ, T (Jacobian; scaled by the reduced χ² when it exceeds 1, so
  // a model that cannot follow the data says so in its sigmas).
  std::array<double, 4> sigma{};
  double bandwidth_hz = 0.0, bandwidth_sigma_hz = 0.0;  // where |H| = gain/√2
  double chi2 = 0.0, chi2_reduced = 0.0;
  std::size_t points = 0;

  GIMBAL_EXPORT std::complex<double> response(double f_hz) const noexcept;
};

// The −3 dB frequency [Hz] of the second-order part.
GIMBAL_EXPORT double second_order_bandwidth_hz(double wn_rad_s, double zeta) noexcept;

// Weighted nonlinear least squares (Levenberg–Marquardt, several starts) on the
// complex points with coherence ≥ min_coherence (at least 5). order 2 or 1 fits that
// model; 0 fits both and keeps the second order only when its extra parameter is
// significant (F-test, ≈ 95 %), ζ < 1.5 and ωn known to 10 % (a loop with a far real pole, e.g. a PI
// whose zero cancels the motor pole, is a first order plus delay: the second-order
// fit then trades the far pole against the delay and determines neither).
GIMBAL_EXPORT imucal::Result<RateLoopModel> fit_rate_loop(std::span<const FrfPoint> points, double min_coherence = 0.5,
                                                          int order = 0);

// What one amplitude of the excitation did.
struct LevelReport {
  double peak_accel_cmd_rad_s2 = 0.0;  // of the commanded rate
  double peak_rate_cmd_rad_s = 0.0;
  double peak_accel_rad_s2 = 0.0;  // achieved: largest |Δ measured rate / Δt|
  double peak_rate_rad_s = 0.0;    // achieved
  double peak_current_a = 0.0;     // largest |current| (0 when not logged)
  double gain_ratio_min = 1.0;     // min over lines of |H| / |H of the smallest level|
  bool saturated = false;          // gain ratio below 1 − tolerance on a coherent line
  std::vector<FrfPoint> frf;
};

// Largest |Δy/Δt| of a uniformly sampled rate [rad/s²], ignoring the top `drop`
// share of the differences (single noisy samples).
GIMBAL_EXPORT double peak_accel(std::span<const double> rate_rad_s, double sample_rate_hz, double drop = 0.002);

// Largest |d rate/dt| [rad/s²] of the periodic part of y (whole periods of
// period_samples): the average over the periods, its Fourier series up to f_max_hz
// (with Lanczos σ factors against Gibbs' overshoot) differentiated on a grid 8x finer
// than the samples. Averaging and the band limit keep the measured rate's noise out
// of the peak.
GIMBAL_EXPORT double periodic_peak_accel(std::span<const double> y, double sample_rate_hz, std::size_t period_samples,
                                         double f_max_hz);

// The linearised, noise-free frequency response of the virtual gimbal's rate loop
// (sim/servo_model.cpp) from the reference the servo echoes at a sample to the rate
// it measures at that sample: the PI(D) at control_rate_hz on the 4 kHz explicit
// Euler plant (back-EMF, viscous friction; no limits, dry friction or cogging). At
// each sample the sim's gateway sets the reference, then runs the servo's control
// steps since the previous sample: the reference drives those steps, and the sample
// echoes it with the rate measured at the last one (so in the sim the reference acts
// up to 3 ms before the sample that echoes it: a negative delay). Exact for the
// sim's timing: the identification's truth.
GIMBAL_EXPORT std::complex<double> sim_rate_loop_response(const ServoModelOptions& servo, double f_hz,
                                                          double sample_rate_hz = 250.0);

// What one servo can follow, for checking a profile before it runs.
struct ServoCapability {
  double accel_limit_rad_s2 = 2000.0 * kDegToRad;  // the sim's / datasheet's a_max
  double rate_limit_rad_s = 600.0 * kDegToRad;
  double bandwidth_hz = 14.0;  // of the rate loop
};

struct ProfileIssue {
  std::size_t row = 0;   // 1-based profile row (PERIODIC) or sample (SEQ_*)
  std::size_t line = 0;  // its file line (0 when unknown)
  char axis = 'x';
  std::string what;  // "ramp 2500 deg/s^2 exceeds the acceleration limit of 1950 deg/s^2"
};

// Walks the rows (first pass; a repeat adds the step from the last row to the first)
// and names each one that asks more than `x`/`y` can follow:
//  - rate rows: the change from the previous row over the row's time (the ramp the
//    row asks for) above the acceleration limit; a rate above the rate limit; a row
//    that changes the rate and lasts less than half a period of the bandwidth
//    (1/(2·T) > bandwidth);
//  - angle rows: a move that even at the acceleration limit (accelerate, brake:
//    2·√(|Δθ|/a)) takes longer than the row, or whose mean rate is above the limit;
//  - SEQ_RATE: a step between samples over 1/rate_hz above the acceleration limit;
//    SEQ_ANGLE: the implied rate above the limit, its change above the acceleration limit.
// PERIODIC starts at rest (rate 0) at an unknown angle (no move checked for a first
// angle row); a SEQ file starts at its first sample (and rate). Consecutive flagged
// SEQ samples are reported as one issue.
GIMBAL_EXPORT std::vector<ProfileIssue> check_profile(const Profile& profile, const ServoCapability& x,
                                                      const ServoCapability& y);

}  // namespace gimbal
