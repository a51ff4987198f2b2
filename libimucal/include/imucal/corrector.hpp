#pragma once
// Applying a calibration inside another program's loop: load the JSON once, then
// correct each raw sample with no allocation, no lookup by name and no exceptions.
//
//   auto corr = imucal::ImuCorrector::load("cal.json");      // once
//   auto gyr1 = imucal::ImuCorrector::slot("gyr1");           // once; an error if unknown
//   Eigen::Vector3d w = corr->apply(*gyr1, raw_counts);       // per sample: M·raw + b
//
// Output is in the inner frame S, in the unit the calibration states for the sensor,
// unit(slot): "rad/s", "m/s^2", "uT", or "normalised" for a magnetometer fitted to
// unit field. Value type, cheap to copy; const member functions are safe to call
// from several threads at once.
//
// Optional terms (sensor_terms.hpp): apply(slot, raw, temperature_c, f) evaluates
// M(T)·raw + b(T) (+ G·f for a gyro with a g-sensitivity; f the specific force at
// the gyro in S, m/s², e.g. a calibrated accelerometer's output). The accelerometers'
// size effect needs ω and α and is not removed here.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>

namespace imucal {

class ImuCorrector {
 public:
  static constexpr int kSlots = 8;  // known_sensors() fits; the slot is its index there

  ImuCorrector() = default;
  // Takes the sensors of `c` that known_sensors() names; others are ignored. Throws
  // std::invalid_argument for a malformed optional-terms field (read_calibration()
  // rejects those already).
  IMUCAL_EXPORT explicit ImuCorrector(const Calibration& c);
  // read_calibration() + the constructor.
  IMUCAL_EXPORT static Result<ImuCorrector> load(const std::filesystem::path& path);

  // Index of a sensor name in known_sensors(). A name that is not there is an
  // Errc::invalid_data error whose message lists the known names.
  IMUCAL_EXPORT static Result<int> slot(std::string_view sensor);
  // Whether the calibration has the sensor of `slot` (false for any index outside 0..kSlots-1).
  bool has(int slot) const noexcept { return slot >= 0 && slot < kSlots && present_[slot]; }
  // Unit of apply()'s output for `slot`: the calibration's "unit" for the sensor
  // (its kind's SI unit when the Calibration left it empty); "" when !has(slot).
  std::string_view unit(int slot) const noexcept { return has(slot) ? std::string_view(unit_[slot]) : std::string_view(); }

  // Calibrated value M·raw + b; all NaN when !has(slot) (a known sensor the
  // calibration lacks).
  Eigen::Vector3d apply(int slot, const Eigen::Vector3d& raw) const noexcept {
    if (!has(slot)) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    return M_[slot] * raw + b_[slot];
  }
  void apply(int slot, const std::int16_t raw[3], double out_si[3]) const noexcept {
    const Eigen::Vector3d v = apply(slot, Eigen::Vector3d(raw[0], raw[1], raw[2]));
    out_si[0] = v[0], out_si[1] = v[1], out_si[2] = v[2];
  }
  // Calibrated value at temperature_c (ignored without a temperature model) with
  // the g-sensitivity correction G·specific_force (gyros that have one).
  Eigen::Vector3d apply(int slot, const Eigen::Vector3d& raw, double temperature_c,
                        const Eigen::Vector3d& specific_force = Eigen::Vector3d::Zero()) const noexcept {
    if (!has(slot)) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    Eigen::Vector3d v = M_[slot] * raw + b_[slot] + G_[slot] * specific_force;
    const int deg = temp_degree_[slot];
    if (deg == 0) return v;
    const double dt = temperature_c - temp_ref_c_[slot];
    double p = 1.0;
    for (int d = 0; d < deg; ++d) {
      p *= dt;
      v += p * (TM_[slot][d] * raw + Tb_[slot][d]);
    }
    return v;
  }
  bool has_temperature_model(int slot) const noexcept { return has(slot) && temp_degree_[slot] > 0; }
  // True without a temperature model; else whether temperature_c is inside the fitted range.
  bool in_temperature_range(int slot, double temperature_c) const noexcept {
    return !has_temperature_model(slot) || (temperature_c >= temp_min_c_[slot] && temperature_c <= temp_max_c_[slot]);
  }
  bool has_g_sensitivity(int slot) const noexcept { return has(slot) && !G_[slot].isZero(); }
  // τ: the sample stamped t was taken at t + τ (s); 0 for an absent sensor.
  double time_offset_s(int slot) const noexcept { return has(slot) ? tau_[slot] : 0.0; }

 private:
  std::array<Eigen::Matrix3d, kSlots> M_{};
  std::array<Eigen::Vector3d, kSlots> b_{};
  std::array<double, kSlots> tau_{};
  std::array<bool, kSlots> present_{};
  std::array<std::string, kSlots> unit_{};
  std::array<Eigen::Matrix3d, kSlots> G_{};
  std::array<int, kSlots> temp_degree_{};
  std::array<double, kSlots> temp_ref_c_{}, temp_min_c_{}, temp_max_c_{};
  std::array<std::array<Eigen::Matrix3d, 3>, kSlots> TM_{};  // kMaxTemperatureDegree
  std::array<std::array<Eigen::Vector3d, 3>, kSlots> Tb_{};
};

}  // namespace imucal
