#pragma once
// Magnetometer calibration without a gimbal: the sensor turned by hand (or flown in
// figure-eights) in a homogeneous field. docs/magnetometer-free.md has the equations,
// conventions and sources.
//
// Model (raw y, in whatever unit the file has: counts or µT):
//     y = D·h + o + noise,   |h| = F (the local field strength),
// with D soft iron × gain (3×3) and o the hard iron (the ellipsoid's centre, raw
// unit). The calibration is the canonical  x = M·y + b  (b = −M·o) with M symmetric
// positive definite: |M(y − o)| = F for all h needs M² = (D·Dᵀ)⁻¹, which is all the
// samples determine; the rotation between x and h is not observable from
// magnetometer samples alone. F is `field_uT` (unit uT) or 1 (unit "normalised").
//
// Solution: an algebraic quadric fit (10 coefficients, smallest eigenvector of the
// scatter matrix; a sphere fit when the quadric is not an ellipsoid) as the start,
// then a maximum-likelihood refinement: with white noise of equal variance on the
// three raw axes, the log-likelihood is to first order −Σ r_i²/(2σ²) with
//     r_i = (|M(y_i − o)| − F) / |∇_y |M(y_i − o)||
// the Sampson distance of y_i to the ellipsoid (in the raw unit). 9 unknowns (6 of
// M, 3 of o) by Levenberg–Marquardt; covariances σ̂²·(JᵀJ)⁻¹ with σ̂ from the residual.
//
// With accelerometer samples (a_i, any unit: only their direction is used, so the
// samples should be taken while the sensor moves slowly; those with |a| within 5 % of
// the median are used, at most 10 000 evenly spread), the rotation R from the
// magnetometer's calibrated frame into the accelerometer's frame and the dip δ follow
// from the constant angle between gravity and the field (Vasconcelos et al. 2011,
// Kok & Schön 2016):   â_iᵀ·R·x_i = −F·sin δ  (â: unit specific force, "up").
// The calibration is then M_acc = R·M, b_acc = R·b, into the accelerometer's frame.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/fit.hpp>  // Termination

namespace imucal {

// The share of the sphere a set of directions covers: the sphere is cut into
// `bands` equal-area bands of z (z uniform on the sphere) × `bands` sectors of the
// azimuth, 100 equal-area cells by default; a cell is hit by one direction in it.
struct SphereCoverage {
  int cells = 0, hit = 0;
  double fraction = 0;  // hit / cells
  // Axis directions ("+x", "-z", …) whose nearest cells are less than half hit.
  std::vector<std::string> missing;
};
IMUCAL_EXPORT SphereCoverage sphere_coverage(std::span<const Eigen::Vector3d> directions, int bands = 10);

struct MagFreeOptions {
  std::optional<double> field_uT;  // |h|, µT; empty: normalised to 1
  bool use_accel = true;           // estimate R and δ when accelerometer samples are given
  double coverage_warn = 0.5;      // warn below this fraction of the sphere
  int max_iterations = 100;
  std::function<void(std::string_view)> log;  // diagnostics; silent when empty
  IMUCAL_EXPORT std::string validate() const;
};

struct MagFreeResult {
  Termination termination = Termination::invalid_input;
  std::string message;
  std::vector<std::string> warnings;
  std::string unit;       // "uT" or "normalised"
  std::size_t samples = 0;
  std::string start;      // "ellipsoid" or "sphere": the algebraic start used
  int iterations = 0;
  Eigen::Matrix3d soft_iron = Eigen::Matrix3d::Identity();  // M (symmetric), unit per raw unit
  Eigen::Matrix3d soft_iron_stddev = Eigen::Matrix3d::Zero();
  Eigen::Vector3d hard_iron_raw = Eigen::Vector3d::Zero();  // o, raw unit
  Eigen::Vector3d hard_iron_raw_stddev = Eigen::Vector3d::Zero();
  double residual_rms_raw = 0;   // Sampson distance rms = σ̂ per axis, raw unit
  double radius_raw = 0;         // geometric-mean radius of the ellipsoid, raw unit
  SphereCoverage coverage;       // of the calibrated directions
  // With accelerometer samples:
  bool aligned = false;
  Eigen::Matrix3d mag_to_accel = Eigen::Matrix3d::Identity();  // R: x_acc = R·x
  Eigen::Vector3d mag_to_accel_stddev_rad = Eigen::Vector3d::Zero();  // small angles about x, y, z
  double dip_rad = 0, dip_stddev_rad = 0;
  double dip_residual_rms_rad = 0;  // rms of the angle between â and x about its mean
  SensorCalibration calibration;    // kind mag, model "ellipsoid"; extra "stddev", "coverage", …

  bool usable() const noexcept { return termination == Termination::converged; }
  IMUCAL_EXPORT std::string brief() const;
  IMUCAL_EXPORT std::string full() const;
};

// `mag` raw samples (non-finite ones skipped); `accel` empty or one sample per mag
// sample. Errc::invalid_data: fewer than 50 usable samples, readings that do not vary.
IMUCAL_EXPORT Result<MagFreeResult> fit_magnetometer_free(std::span<const Eigen::Vector3d> mag,
                                                          std::span<const Eigen::Vector3d> accel = {},
                                                          const MagFreeOptions& options = {});

// ---------------------------------------------------------------------------------
// A foreign recording: a numeric table (CSV, blanks, tabs or semicolons; '#' and '%'
// lines skipped; an empty field or "nan" is missing), with or without a header.
// With a header the columns are found by name (case and separators ignored, unit
// suffixes such as _ut, (uT), [counts] dropped): magnetometer comp_x, mag_x, mx,
// magnetometer_x, magnetic_field_x, field_x, b_x; accelerometer acc1_x, acc_x, accel_x,
// ax, accelerometer_x, …; time t, time, timestamp, time_s; imu_data_index. Without a
// header: 3 columns mag, 4 t+mag, 6 mag+accel, 7 t+mag+accel. `columns` overrides:
// 0-based indices t (−1: none), mag x y z, optionally accel x y z.
struct MagTableColumns {
  std::vector<int> indices;  // empty: by name / by count
  IMUCAL_EXPORT std::string validate() const;
};

struct MagTable {
  std::vector<double> t_s;                // empty without a time column
  std::vector<Eigen::Vector3d> mag;       // kept rows
  std::vector<Eigen::Vector3d> accel;     // empty without accelerometer columns
  std::string unit_hint;                  // "uT", "G", "mG", "counts" or "" (from the header)
  std::size_t rows = 0, missing = 0, repeated = 0, overflow = 0;
  std::vector<std::string> notes;         // what the reader found and dropped, one sentence each
};

// Rows with a missing or non-finite magnetometer value are dropped (counted as
// missing; a missing accelerometer value drops the row too when accelerometer
// columns exist); rows repeating the previous row's magnetometer values, or its
// imu_data_index, are dropped (repeated: a logger polling faster than the sensor);
// rows with the HMC5883L overflow value −4096 are dropped (overflow). Time stamps
// are not needed by the fit and may repeat or jitter (receive-time stamps).
IMUCAL_EXPORT Result<MagTable> parse_mag_table(std::string_view text, std::string_view name,
                                               const MagTableColumns& columns = {});
IMUCAL_EXPORT Result<MagTable> read_mag_table(const std::filesystem::path& path,
                                              const MagTableColumns& columns = {});

// ---------------------------------------------------------------------------------
// Synthetic hand-waved recording of known truth (tests, benchmarks, imucal-synth).
struct HandWavedOptions {
  std::size_t samples = 2000;
  double coverage = 0.6;           // the body-frame field directions fill a cap of this share of the sphere
  double field_uT = 50.0, dip_deg = 60.0;
  double hard_iron_uT = 30.0;      // |hard iron|, random direction
  double soft_iron = 0.05;         // symmetric soft iron I + E, |E_ij| up to this
  double gain_counts_per_uT = 10.9;  // HMC5883L at ±1.3 Ga
  double noise_uT = 0.2;           // HMC5883L ≈ 2 mG per axis and sample
  bool round_to_counts = true;
  double accel_noise = 0.01;       // m/s², on the accelerometer samples
  double mag_to_accel_deg = 0.0;   // rotation of the magnetometer's axes against the accelerometer's
  std::uint64_t seed = 1;
};

struct HandWavedRun {
  std::vector<Eigen::Vector3d> mag;    // raw counts (or µT when gain 1)
  std::vector<Eigen::Vector3d> accel;  // m/s², accelerometer frame, "up" when still
  std::vector<Eigen::Matrix3d> attitude;  // C_WA: accelerometer frame → world (z up)
  Eigen::Matrix3d soft_iron = Eigen::Matrix3d::Identity();  // S: field seen = S·h + hard iron
  Eigen::Vector3d hard_iron_uT = Eigen::Vector3d::Zero();
  Eigen::Matrix3d mag_to_accel = Eigen::Matrix3d::Identity();  // R: h_acc = R·h_mag
  Eigen::Vector3d field_world_uT = Eigen::Vector3d::Zero();   // north x, east y, up z
  HandWavedOptions options;
  // The truth's raw value for an attitude (no noise, no rounding).
  IMUCAL_EXPORT Eigen::Vector3d raw_at(const Eigen::Matrix3d& C_WA) const;
};
IMUCAL_EXPORT HandWavedRun synthesize_hand_waved(const HandWavedOptions& options = {});

}  // namespace imucal
