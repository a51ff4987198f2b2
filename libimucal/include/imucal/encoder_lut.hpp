#pragma once
// Encoder error compensation: a lookup table indexed by the encoder reading, two
// estimators of it from a constant-rate run, and the table's file formats
// (CSV for tools, a C header for the servo firmware). Equations, the recording
// procedure and the measured figures: docs/encoder-compensation.md.
//
// Sign convention. e(c) is the error of the reading c, in counts:
//     e(c) = reading − true angle,      corrected = reading − e(reading)
// so corrected ≈ true angle. The table is indexed by the *reading*, the only
// angle the firmware knows. It is not the forward model's e(θ) of encoder.hpp
// evaluated at the reading: the two differ by ≈ e·de/dθ (≈ 0.1° for a 2° error),
// so the estimators model the error as a function of the reading.
//
// The mean of e over a revolution cannot be seen in a run (it is the encoder's
// zero offset, a separate calibration): every table made here has zero mean.
//
// Thread safety: all types are values; const member functions may be called
// concurrently. Nothing here prints or touches global state.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/export.hpp>

namespace imucal {

inline constexpr int kEncoderCountsPerRev = 4096;

enum class LutEstimator {
  seed,     // the 2013 procedure: detrend, cut revolutions, resample, average, 80 % rule, polynomial
  fourier,  // Fourier series in the reading + drift spline in time, all samples, Huber IRLS
};
IMUCAL_EXPORT std::string_view to_string(LutEstimator e) noexcept;
IMUCAL_EXPORT std::optional<LutEstimator> parse_lut_estimator(std::string_view s) noexcept;

// Where a table came from; written into the CSV metadata and the C header comment.
struct EncoderLutProvenance {
  std::string source_run;  // e.g. "run-x.csv" (a file name, not a path of the recording machine)
  std::string axis;        // "x" or "y"
  std::string estimator;   // e.g. "fourier K=8"
  // What the true motion was taken as (RateReference): e.g. "gyr1 (gyro about the
  // turning axis)" or "none (constant rate assumed)"; empty when not known.
  std::string rate_reference;
};

// One harmonic of a periodic error in the reading φ (rad):
//   cos_deg·cos(kφ) + sin_deg·sin(kφ) = amplitude_deg·sin(kφ + phase_rad)
// — the same amplitude/phase form as EncoderHarmonic of encoder.hpp.
struct HarmonicEstimate {
  int order = 1;
  double cos_deg = 0;
  double sin_deg = 0;
  IMUCAL_EXPORT double amplitude_deg() const noexcept;
  IMUCAL_EXPORT double phase_rad() const noexcept;
};

// The correction table: counts_per_rev entries e(c), c = 0 … counts_per_rev−1, in
// counts, kept both as double and quantised to int16 (what the firmware holds).
class IMUCAL_EXPORT EncoderLut {
 public:
  // The identity table: kEncoderCountsPerRev zeros.
  EncoderLut();
  // Throws std::invalid_argument unless 8 ≤ size ≤ 65536 and every entry is finite
  // with |e| ≤ 32767 counts. The mean is kept as given (estimators pass zero mean).
  explicit EncoderLut(std::vector<double> correction_counts, EncoderLutProvenance provenance = {});

  int counts_per_rev() const noexcept { return static_cast<int>(correction_counts_.size()); }
  double deg_per_count() const noexcept { return 360.0 / counts_per_rev(); }
  // e(c), counts.
  std::span<const double> correction_counts() const noexcept { return correction_counts_; }
  // round(e(c)), counts: the firmware table.
  std::span<const std::int16_t> quantised_counts() const noexcept { return quantised_; }
  bool is_identity() const noexcept;

  // reading − e(reading mod N), counts; readings may be unwrapped (any int32).
  double correct_counts(std::int32_t reading_counts) const noexcept;
  // What the servo does with its integer table: reading − round(e(reading mod N)).
  std::int32_t correct_counts_firmware(std::int32_t reading_counts) const noexcept;
  // e at a (possibly unwrapped, non-integer) reading in degrees, linear between
  // entries and periodic in 360°. NaN gives NaN.
  double error_deg(double reading_deg) const noexcept;
  // reading_deg − error_deg(reading_deg): the unwrapped part is kept (721° stays near 721°).
  double correct_deg(double reading_deg) const noexcept {
    return reading_deg - error_deg(reading_deg);
  }
  // de/dreading (dimensionless) of the interpolated table at the reading.
  double error_slope(double reading_deg) const noexcept;
  // A rate the servo derived from the same encoder, corrected to first order:
  // rate·(1 − de/dreading). NaN gives NaN.
  double correct_rate_deg_s(double reading_deg, double rate_deg_s) const noexcept {
    return rate_deg_s * (1.0 - error_slope(reading_deg));
  }

  // Harmonics 1 … max_order of the (double) table, by DFT; throws
  // std::invalid_argument unless 1 ≤ max_order < counts_per_rev / 2.
  std::vector<HarmonicEstimate> harmonics(int max_order) const;
  // Peak-to-peak of e, degrees.
  double peak_to_peak_deg() const noexcept;

  // CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over quantised_counts() as
  // big-endian int16 — the S12 servo's memory order, so the firmware can check its
  // array in place.
  std::uint16_t crc16() const noexcept;

  const EncoderLutProvenance& provenance() const noexcept { return provenance_; }
  void set_provenance(EncoderLutProvenance provenance) { provenance_ = std::move(provenance); }

 private:
  std::vector<double> correction_counts_;
  std::vector<std::int16_t> quantised_;
  EncoderLutProvenance provenance_;
};

// Corrects a log column of encoder angles (deg, wrapped or unwrapped) in place with
// EncoderLut::correct_deg. NaN entries stay NaN. Apply a table in exactly one
// place: never to angles from a servo whose firmware already holds it.
IMUCAL_EXPORT void apply_lut_to_angles(std::span<double> angle_deg, const EncoderLut& lut);

// ---------------------------------------------------------------------------------
// Files.
//
// CSV, "encoder-lut/1": `# key: value` metadata lines (format first, then
// counts_per_rev, source_run, axis, estimator, rate_reference, crc16), the header
// `count,correction_counts,correction_deg`, then one row per count 0 … N−1.
// correction_counts is the double table written to round-trip exactly;
// correction_deg must agree with it (±1e-6°). The reader accepts CRLF and extra
// comment lines, checks the count sequence, and names file:line in every error.
inline constexpr const char* kEncoderLutFormat = "encoder-lut/1";

IMUCAL_EXPORT std::string format_lut_csv(const EncoderLut& lut);
IMUCAL_EXPORT Result<void> write_lut_csv(const std::filesystem::path& path, const EncoderLut& lut);
// `expected_counts_per_rev` 0 accepts any size the metadata (or row count) gives.
IMUCAL_EXPORT Result<EncoderLut> parse_lut_csv(std::string_view text, std::string_view name,
                                               int expected_counts_per_rev = kEncoderCountsPerRev);
IMUCAL_EXPORT Result<EncoderLut> read_lut_csv(const std::filesystem::path& path,
                                              int expected_counts_per_rev = kEncoderCountsPerRev);

struct LutHeaderOptions {
  // C identifier of the array; the macros are its upper-case form + _SIZE / _CRC16.
  std::string symbol = "encoder_lut";
  // Empty when valid, else what is wrong.
  IMUCAL_EXPORT std::string validate() const;
};

// A C89/C++ header: a comment with units, use, source run, estimator and CRC (no
// date, so the same table gives the same bytes), an include guard, <stdint.h>,
// SYMBOL_SIZE and SYMBOL_CRC16 macros and `static const int16_t symbol[N]`.
// Throws std::invalid_argument when options.validate() fails.
IMUCAL_EXPORT std::string format_lut_c_header(const EncoderLut& lut, const LutHeaderOptions& options = {});
IMUCAL_EXPORT Result<void> write_lut_c_header(const std::filesystem::path& path, const EncoderLut& lut,
                                              const LutHeaderOptions& options = {});
// Reads a header written by format_lut_c_header (the initialiser list between the
// braces), checks the element count against SYMBOL_SIZE and the CRC against
// SYMBOL_CRC16. The table's double values are the int16 values.
IMUCAL_EXPORT Result<EncoderLut> parse_lut_c_header(std::string_view text, std::string_view name);
IMUCAL_EXPORT Result<EncoderLut> read_lut_c_header(const std::filesystem::path& path);

// ---------------------------------------------------------------------------------
// Rate reference. Without one, the estimators take the true angle as the reading's
// smooth trend (a drift spline, knots ≥ 1 revolution apart): a speed ripple of the
// servo at a harmonic of the rotation (once per revolution: cogging, an eccentric
// load, an unbalanced rotor) is then the same function of time as that harmonic of
// the encoder error, and goes into the table. A rate reference is an independent
// measurement of the true motion: the estimators integrate it and subtract its
// deviation from a straight line from the readings before they model the error, so
// the ripple cancels. Its constant offset (a gyro's bias) does not matter: the drift
// spline takes it. Its scale does: a reference scale off by x % leaves x % of the
// ripple in the table (datasheet gyro scales are within ±3 %).
struct RateReference {
  // One value per sample of the run, rad/s at the reference's scale, either sign (the
  // estimators orient it by the readings); NaN: no value (the sample is skipped).
  std::vector<double> rate_rad_s;
  std::string label;  // e.g. "gyr1 (gyro about the turning axis)"; tables' rate_reference
};
// The provenance text of a table made without a reference.
inline constexpr const char* kNoRateReference = "none (constant rate assumed)";

// A gyro's raw columns (counts) as the reference for an axis turning while the other
// holds still: the raw vector projected on its mean direction (the turning axis, fixed
// in the IMU then), times scale_rad_s_per_count (datasheet_gyro_scale_rad_s()). A
// sample with a NaN or saturated (|raw| ≥ saturation_counts) component is NaN.
// `other_axis_deg` are the other servo's readings over the same samples (wrapped or
// not): when they span more than max_other_motion_deg the other axis turns too, the
// rotation axis moves in the IMU, and the result is Errc::invalid_data saying so.
// The spans must have one size (else std::invalid_argument).
IMUCAL_EXPORT Result<RateReference> gyro_rate_reference(std::span<const double> gyro_x, std::span<const double> gyro_y,
                                                        std::span<const double> gyro_z,
                                                        std::span<const double> other_axis_deg,
                                                        double scale_rad_s_per_count, std::string label,
                                                        double max_other_motion_deg = 2.0,
                                                        double saturation_counts = 32767);
// The datasheet scale of a gyro of known_sensors() at the project's range
// (sensor-defaults.md: gyr1 L3G4200D 8.75 mdps/LSB, gyr2 MPU-6050 131 LSB/(°/s)),
// rad/s per count; nullopt for any other name.
IMUCAL_EXPORT std::optional<double> datasheet_gyro_scale_rad_s(std::string_view sensor) noexcept;

// ---------------------------------------------------------------------------------
// Estimators. Input: one axis of a constant-rate run, t_s (s, strictly increasing)
// and angle_deg (raw encoder readings, deg, wrapped to [0,360) or unwrapped,
// quantised), and optionally a rate reference over the same samples. Rows where
// any is NaN are skipped. All spans must have the same size (else
// std::invalid_argument). Expected failures return Errc::invalid_data: fewer than
// min_revolutions, too few samples per revolution, a rate that is not constant, a
// time gap that breaks the unwrapping, every revolution dropped, a reference whose
// angle over the run's whole revolutions is not within 0.6–1.6 of the readings'
// (another axis, or a wrong scale such as another range setting).

struct EncoderLutOptions {
  int counts_per_rev = kEncoderCountsPerRev;
  double min_revolutions = 3.0;
  // The local rate (over quarter-revolution windows) must stay within this
  // fraction of the mean rate.
  double max_rate_deviation = 0.2;
  int min_samples_per_rev = 64;

  // Seed estimator.
  int seed_detrend_degree = 6;          // slow polynomial in time, after the best-fit line
  double seed_min_match_percent = 80;   // match = Pearson correlation with the average × 100
  int seed_smooth_degree = 24;          // polynomial in position fitted to the average
  int seed_max_iterations = 100;
  int seed_min_kept_revolutions = 2;

  // Fourier estimator (also used to evaluate tables in summaries).
  int harmonics = 8;                    // K
  double drift_knot_spacing_rev = 2.0;  // cubic B-spline in time for the slow motion, ≥ 1
  bool leakage_taper = true;            // Hann weights in time against speed-ripple leakage
  double huber_k = 1.345;               // in units of the robust residual scale
  int irls_max_iterations = 30;
  double irls_tolerance_deg = 1e-6;     // max change of a harmonic coefficient

  // Empty when valid, else what is wrong.
  IMUCAL_EXPORT std::string validate() const;
};

struct RevolutionStats {
  int index = 0;                 // 0-based, in time order
  double start_s = 0;            // time the reading crossed the revolution's start
  double duration_s = 0;
  bool kept = false;
  int dropped_in_iteration = 0;  // 0 when kept, else the 1-based averaging round that dropped it
  double match_percent = 0;      // against the final average
  double rms_deg = 0;            // RMS of (revolution − final average)
};

struct EncoderLutEstimate {
  LutEstimator estimator = LutEstimator::fourier;
  EncoderLut lut;
  // fourier: the fitted series; seed: the DFT of its table.
  std::vector<HarmonicEstimate> harmonics;
  double model_residual_rms_deg = 0;  // RMS residual of the estimator's own model
  double robust_sigma_deg = 0;        // fourier: 1.4826·MAD of the final residuals
  int iterations = 0;                 // seed: averaging rounds; fourier: IRLS iterations
  bool converged = true;              // fourier: IRLS met its tolerance
  std::vector<RevolutionStats> revolutions;  // seed only
  // RateReference::label, or kNoRateReference (also in lut.provenance()).
  std::string rate_reference = kNoRateReference;
  // With a reference: its angle over the run's whole revolutions / the readings'
  // (scale error and bias/rate together; 1 for a perfect reference); 0 without.
  double reference_ratio = 0;
};

// The seed's procedure (docs/encoder-compensation.md §3): unwrap; remove the
// best-fit line; fit and subtract a polynomial of seed_detrend_degree in time; cut
// revolutions where the reading crosses a multiple of 360°; resample each to
// counts_per_rev points equally spaced in time; average; drop the revolutions whose
// match with the average is below seed_min_match_percent and repeat until none is
// dropped; fit a polynomial of seed_smooth_degree in position; remove its mean.
IMUCAL_EXPORT Result<EncoderLutEstimate> estimate_lut_seed(std::span<const double> t_s,
                                                           std::span<const double> angle_deg,
                                                           const EncoderLutOptions& options = {},
                                                           const RateReference* reference = nullptr);

// Linear model over all samples (docs/encoder-compensation.md §4):
//   reading(t) = s(t) + Σ_{k=1..K} c_k cos kφ + s_k sin kφ + ε,   φ = reading mod 2π
// s(t) a cubic B-spline (knots every drift_knot_spacing_rev revolutions; it holds the
// zero angle, the rate and the slow drift), solved by weighted least squares with
// Huber IRLS weights (× a Hann taper when leakage_taper). Assumes that the speed
// ripple has no component at k·(rotation frequency): such a component is
// indistinguishable from harmonic k of the encoder error, unless a `reference` gives
// the true motion (then y = reading − the reference's deviation from a line).
IMUCAL_EXPORT Result<EncoderLutEstimate> estimate_lut_fourier(std::span<const double> t_s,
                                                              std::span<const double> angle_deg,
                                                              const EncoderLutOptions& options = {},
                                                           const RateReference* reference = nullptr);

// ---------------------------------------------------------------------------------
// Side-by-side evaluation of tables on a run (in-sample unless the run is a second
// recording). Each column corrects the readings with its table, then
//   residual_rms_deg: RMS of corrected angle − drift spline (what is left of the
//                     periodic error, speed ripple and noise);
//   harmonic_amplitude_deg: harmonics 1 … K still present, refitted with the
//                     Fourier model; periodic_rms_deg = √(Σ a_k²/2).
struct LutEvaluation {
  std::string label;  // "raw", "seed", "fourier" or a file name
  double residual_rms_deg = 0;
  double periodic_rms_deg = 0;
  std::vector<double> harmonic_amplitude_deg;  // orders 1 … K
  double table_peak_to_peak_deg = 0;           // 0 for raw
  int revolutions_kept = 0;                    // seed: kept of revolutions_total
  int revolutions_total = 0;
  int iterations = 0;
};

struct EncoderLutSummary {
  std::size_t samples = 0;
  double duration_s = 0;
  double mean_rate_deg_s = 0;
  double revolutions = 0;
  std::vector<LutEvaluation> columns;        // "raw" first
  std::vector<HarmonicEstimate> fourier_fit;  // when a fourier estimate was summarised
  std::vector<RevolutionStats> revolutions_seed;  // when a seed estimate was summarised
  std::string rate_reference = kNoRateReference;  // as in EncoderLutEstimate
  double reference_ratio = 0;

  // A few lines: the run and its rate reference (without one, that a ripple at a
  // harmonic of the rotation cannot be told from the error), then one column per
  // table (residual and periodic RMS).
  IMUCAL_EXPORT std::string brief() const;
  // brief() + remaining harmonics per column, fitted harmonics, revolution table.
  IMUCAL_EXPORT std::string full() const;
};

// Evaluates one table (nullptr: no correction, labelled as given); with a
// `reference`, on the readings minus its motion, as the estimators model them.
IMUCAL_EXPORT Result<LutEvaluation> evaluate_lut(std::span<const double> t_s,
                                                 std::span<const double> angle_deg,
                                                 const EncoderLut* lut, std::string label,
                                                 const EncoderLutOptions& options = {},
                                                 const RateReference* reference = nullptr);
// "raw" plus one column per estimate, in the order given.
IMUCAL_EXPORT Result<EncoderLutSummary> summarize_encoder_luts(
    std::span<const double> t_s, std::span<const double> angle_deg,
    std::span<const EncoderLutEstimate> estimates, const EncoderLutOptions& options = {},
    const RateReference* reference = nullptr);

// Per-revolution statistics as CSV:
// index,start_s,duration_s,kept,dropped_in_iteration,match_percent,rms_deg
IMUCAL_EXPORT std::string format_revolution_stats_csv(std::span<const RevolutionStats> stats);
IMUCAL_EXPORT Result<void> write_revolution_stats_csv(const std::filesystem::path& path,
                                                      std::span<const RevolutionStats> stats);

namespace detail {
// Unwraps a radian sequence in place (jumps > π are wraps). Kept here so the
// estimators do not depend on run_log's unwrap_deg.
IMUCAL_EXPORT void unwrap_rad(std::span<double> angle_rad) noexcept;
IMUCAL_EXPORT std::uint16_t crc16_ccitt(std::span<const std::uint8_t> bytes) noexcept;
}  // namespace detail

}  // namespace imucal
