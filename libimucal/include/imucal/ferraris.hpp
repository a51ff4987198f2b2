#pragma once
// Ferraris six-position calibration, as imucal (mad-lab-fau/imucal,
// imucal/ferraris_calibration.py) computes it, equation by equation, so that the
// results compare number for number (docs/ferraris.md).
//
// Sections (imucal's names): six static poses x_p, x_a, y_p, y_a, z_p, z_a (that
// axis along +g / −g: the accelerometer reads +g / −g on it) and three rotations
// x_rot, y_rot, z_rot (one full turn about that axis; imucal expects −360°).
//
// In the input units (imucal's convention), U = column-stacked pose means:
//   accelerometer  b_a = diag(U_a⁺ + U_a⁻)/2,  U_d = U_a⁺ − U_a⁻,
//                  K_a = diag(sqrt(diag(U_d·U_dᵀ))/(2g)),  R_a = K_a⁻¹·U_d/(2g)
//                  a = R_a⁻¹·K_a⁻¹·(raw_a − b_a)
//   gyroscope      b_g = mean over all six poses' samples,  K_ga = (U_g⁺ − U_g⁻)/(2g)
//                  W_s[:, i] = Σ_rot_i (raw_g − K_ga·a − b_g) / rate,  W = W_s/angle
//                  K_g = diag(sqrt(diag(W·Wᵀ))),  R_g = K_g⁻¹·W
//                  ω_imucal = R_g⁻¹·K_g⁻¹·(raw_g − K_ga·a − b_g)   (deg/s)
// Our canonical form (calibration-format.md): accelerometer M = R_a⁻¹K_a⁻¹,
// b = −M·b_a; gyroscope (rad/s) P = c·R_g⁻¹K_g⁻¹ with c = π/180 (deg → rad),
// M = P, b = −P·b_g and g_sensitivity G = −P·K_ga (ω = M·raw + b + G·f, f the
// calibrated accelerometer output in m/s²).

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/imu_series.hpp>
#include <imucal/static_calibration.hpp>  // StaticInterval, the static detector

namespace imucal {

inline constexpr std::size_t kFerrarisSectionCount = 9;
// imucal's FERRARIS_SECTIONS, in its order.
inline constexpr std::array<std::string_view, kFerrarisSectionCount> kFerrarisSectionNames = {
    "x_p", "x_a", "y_p", "y_a", "z_p", "z_a", "x_rot", "y_rot", "z_rot"};
// Index of a section name in kFerrarisSectionNames; -1 if it is not one.
IMUCAL_EXPORT int ferraris_section_index(std::string_view name) noexcept;

// Each section: the sample intervals [begin, end) it is made of (imucal's section
// list gives one, a label column a run per contiguous stretch of the label).
using FerrarisSections = std::array<std::vector<StaticInterval>, kFerrarisSectionCount>;

// imucal's section-list JSON: {"x_p": {"start": S, "end": E}, ...}; samples S..E-1
// (pandas iloc[start:end]). Errc::invalid_data names a missing or unknown section,
// an empty one, or one outside the `samples` of the recording.
IMUCAL_EXPORT Result<FerrarisSections> parse_ferraris_section_list(std::string_view json, std::string_view name,
                                                                   std::size_t samples);
IMUCAL_EXPORT Result<FerrarisSections> read_ferraris_section_list(const std::filesystem::path& path,
                                                                  std::size_t samples);
// imucal's `part` column: one label per sample; empty labels (or "-") belong to no
// section. Errc::invalid_data names an unknown label (and its first sample) or a
// missing section.
IMUCAL_EXPORT Result<FerrarisSections> ferraris_sections_from_labels(const std::vector<std::string>& labels);

struct FerrarisDetectOptions {
  double window_s = 1.0;        // variance window of moving_variance_norm
  double threshold_factor = 10; // static: variance norm < factor × its 10 % quantile
  double min_pose_s = 1.0;      // shorter static intervals are not poses
  double pose_axis_min = 0.9;   // |mean_i| / |mean| at least this for an axis pose
  double rotation_axis_min = 0.9;  // |angle_i| / |angle| at least this for a rotation about i
  IMUCAL_EXPORT std::string validate() const;
};

struct FerrarisOptions {
  double gravity = 9.81;          // imucal's grav, in the accelerometer's output unit (m/s^2)
  double expected_angle = -360;   // imucal's expected_angle, in the gyroscope's input unit × s
  double rate_hz = 0;             // imucal's sampling_rate_hz; 0: the series' rate_hz()
  std::string acc_unit = "m/s^2"; // input units (imucal's from_acc_unit / from_gyr_unit)
  std::string gyr_unit = "deg/s"; // "deg/s", "rad/s" or anything else (e.g. "a.u."): see gyro_output_to_rad
  // A rotation whose integrated angle (deg/s or rad/s input) is further than this from
  // |expected_angle| is refused; other gyro units cannot be checked.
  double max_angle_error_deg = 45;
  FerrarisDetectOptions detect;   // used by find_ferraris_sections
  std::string accel_name = "acc1", gyro_name = "gyr1";
  IMUCAL_EXPORT std::string validate() const;
  // rad/s per unit of imucal's calibrated gyro output: 1 for rad/s input (then
  // expected_angle is in rad), else π/180 (imucal's output is deg/s).
  IMUCAL_EXPORT double gyro_output_to_rad() const;
};

// imucal's FerrarisCalibrationInfo: the seven parameters in its form and units.
struct FerrarisCalibrationInfo {
  Eigen::Matrix3d K_a = Eigen::Matrix3d::Identity(), R_a = Eigen::Matrix3d::Identity();
  Eigen::Vector3d b_a = Eigen::Vector3d::Zero();
  Eigen::Matrix3d K_g = Eigen::Matrix3d::Identity(), R_g = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d K_ga = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b_g = Eigen::Vector3d::Zero();
  std::string acc_unit = "m/s^2", gyr_unit = "deg/s";     // output units
  std::string from_acc_unit = "m/s^2", from_gyr_unit = "deg/s";
  std::string comment;  // empty: null
  std::string cal_type = "Ferraris";  // or "Turntable"

  // imucal's calibrate(): accelerometer first, then the gyroscope with it.
  IMUCAL_EXPORT Eigen::Vector3d calibrate_acc(const Eigen::Vector3d& acc) const;
  IMUCAL_EXPORT Eigen::Vector3d calibrate_gyr(const Eigen::Vector3d& gyr, const Eigen::Vector3d& calibrated_acc) const;
};

// imucal's to_json (keys in its order, "_format_version" "2.0.0"), and its reader:
// a JSON object with "cal_type" "Ferraris" or "Turntable" and the seven arrays.
IMUCAL_EXPORT std::string format_imucal_json(const FerrarisCalibrationInfo& info);
IMUCAL_EXPORT Result<FerrarisCalibrationInfo> parse_imucal_json(std::string_view json, std::string_view name);
// Whether a JSON text looks like imucal's (an object with "cal_type"); cheap.
IMUCAL_EXPORT bool looks_like_imucal_json(std::string_view json);

// imucal's form → our Calibration (see the top); the sensors' extra "imucal_form"
// holds the imucal parameters, and a note says what was converted.
IMUCAL_EXPORT Calibration calibration_from_imucal(const FerrarisCalibrationInfo& info, std::string_view accel_name = "acc1",
                                                  std::string_view gyro_name = "gyr1");
// Our Calibration (a gyroscope and an accelerometer written by calibrate_ferraris or
// read from imucal) → imucal's form, from the gyroscope's "imucal_form" extra.
IMUCAL_EXPORT Result<FerrarisCalibrationInfo> imucal_form(const Calibration& c);

struct FerrarisRotation {
  Eigen::Vector3d angle = Eigen::Vector3d::Zero();  // W_s column: Σ corrected rate / rate, input unit × s
};

struct FerrarisResult {
  FerrarisCalibrationInfo info;  // imucal's form
  Calibration calibration;       // ours (SI), gravity = options.gravity
  FerrarisSections sections;     // the sections used
  std::array<FerrarisRotation, 3> rotations;
  double rate_hz = 0;
  std::vector<std::string> warnings;
  IMUCAL_EXPORT std::string summary() const;  // sections, angles, parameters: several lines
};

// Errc::invalid_data: a section empty or outside the series, no gyroscope, a
// rotation far from the expected angle, a singular pose matrix.
IMUCAL_EXPORT Result<FerrarisResult> calibrate_ferraris(const ImuSeries& series, const FerrarisSections& sections,
                                                        const FerrarisOptions& options = {});

// The six poses by the static detector (moving_variance_norm, static_intervals; the
// longest static interval per axis direction) and the rotations as the spans between
// static intervals whose integrated gyro (bias from the poses) is nearest
// |expected_angle| about one axis. `report` (if given) gets one line per section
// found. Errc::invalid_data names what is missing or far from the expected angle.
IMUCAL_EXPORT Result<FerrarisSections> find_ferraris_sections(const ImuSeries& series, const FerrarisOptions& options,
                                                              std::vector<std::string>* report = nullptr);

}  // namespace imucal
