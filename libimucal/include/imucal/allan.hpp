#pragma once
// Noise characterisation of a static recording: the overlapping Allan deviation
// per axis and the standard noise terms fitted to it (IEEE Std 952-1997, Annex C).
//
//   σ²(τ) = 3Q²/τ² + N²/τ + (2 ln2/π)·B² + K²·τ/3
//
//   Q  quantisation noise            unit·s
//   N  white noise density           unit/√Hz   (angle / velocity random walk)
//   B  bias instability (flicker)    unit        (ADEV floor = 0.664·B)
//   K  bias (rate) random walk       unit·√Hz = unit/√s
//
// ADEV: overlapping estimator at log-spaced cluster sizes m (τ = m/f_s), from the
// cumulative sum, O(n) per τ. Its 1σ relative error is the IEEE 952 approximation
// δ(τ) = 1/√(2(n/m − 1)) from the number of independent clusters n/m.
// Fit: the model is linear in (Q², N², B², K²); weighted least squares on the
// relative misfit σ²_model/σ²_measured − 1 with weights 1/(2δ)², under c ≥ 0
// (exact NNLS by enumerating the 16 supports). Each coefficient's uncertainty is
// the WLS covariance inflated by the number of τ points per decade (neighbouring
// overlapping estimates are far from independent; calibrated by Monte Carlo); the
// 95 % interval on c = P² is c ± 1.96·sd, clipped at 0, then square-rooted.

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <imucal/export.hpp>

namespace imucal {

struct AllanOptions {
  int points_per_decade = 10;
  // Largest cluster as a fraction of the record: n/m ≥ 1/fraction independent clusters.
  double max_tau_fraction = 0.1;
  bool fit_quantisation = true;
  IMUCAL_EXPORT std::string validate() const;
};

struct AllanCurve {
  std::vector<double> tau_s;
  std::vector<double> adev;     // in the samples' unit
  std::vector<double> rel_err;  // δ(τ), 1σ relative error of adev
};

// `samples` at `rate_hz` (evenly spaced). Fewer than 8 samples: an empty curve.
// Throws std::invalid_argument for rate_hz ≤ 0 or invalid options.
IMUCAL_EXPORT AllanCurve allan_deviation(std::span<const double> samples, double rate_hz,
                                         const AllanOptions& options = {});

// A fitted term and its 95 % confidence interval (0 when the term is absent).
struct NoiseTerm {
  double value = 0, ci95_low = 0, ci95_high = 0;
};

struct NoiseTerms {
  NoiseTerm quantisation;      // Q, unit·s
  NoiseTerm white;             // N, unit/√Hz
  NoiseTerm bias_instability;  // B, unit
  NoiseTerm random_walk;       // K, unit/√s
  double fit_rms_rel = 0;      // RMS relative misfit of σ over the points
  // ADEV of the fitted model at τ.
  IMUCAL_EXPORT double adev(double tau_s) const;
};

IMUCAL_EXPORT NoiseTerms fit_noise_terms(const AllanCurve& curve, const AllanOptions& options = {});

struct AxisNoise {
  AllanCurve curve;
  NoiseTerms terms;
  double mean = 0;  // the static mean (bias) of the axis, unit
};

struct NoiseCharacterisation {
  std::string sensor;  // e.g. "gyr1"
  std::string unit;    // unit of the samples ("rad/s", "m/s^2", "uT" or "counts")
  double rate_hz = 0, duration_s = 0;
  std::size_t samples = 0;
  std::array<AxisNoise, 3> axes;

  // The sensor's entry of the calibration file's `noise` block (JSON text).
  IMUCAL_EXPORT std::string json(bool with_curves = true) const;
  IMUCAL_EXPORT std::string brief() const;
  IMUCAL_EXPORT std::string full() const;  // + the ADEV table
};

// Per axis of a static 3-axis recording. Throws std::invalid_argument for rate_hz ≤ 0.
IMUCAL_EXPORT NoiseCharacterisation characterise_noise(const std::vector<Eigen::Vector3d>& samples, double rate_hz,
                                                       const AllanOptions& options = {});

// Synthetic static noise of known terms, for tests and benchmarks: white noise
// (N), bias instability as flicker noise approximated by a sum of first-order
// Gauss–Markov processes with correlation times spaced by e from 1/(2f_s) to 10× the
// record (PSD ripple < 1 %), and a bias random walk (K). Q is not simulated.
struct NoiseTruth {
  double white = 0, bias_instability = 0, random_walk = 0;
  double bias = 0;
};
IMUCAL_EXPORT std::vector<double> synthetic_noise(const NoiseTruth& truth, double rate_hz, std::size_t n,
                                                  std::uint64_t seed);

}  // namespace imucal
