// Synthetic hand-waved magnetometer recordings of known truth (mag_free.hpp).

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <imucal/kinematics.hpp>
#include <imucal/mag_free.hpp>
#include <numbers>
#include <random>

namespace imucal {

namespace {
constexpr double kGravity = 9.80665;
}  // namespace

Eigen::Vector3d HandWavedRun::raw_at(const Eigen::Matrix3d& C_WA) const {
  const Eigen::Vector3d h_acc = C_WA.transpose() * field_world_uT;
  const Eigen::Vector3d h_mag = mag_to_accel.transpose() * h_acc;
  return options.gain_counts_per_uT * (soft_iron * h_mag + hard_iron_uT);
}

HandWavedRun synthesize_hand_waved(const HandWavedOptions& o) {
  HandWavedRun run;
  run.options = o;
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0), sym(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const auto random_unit = [&] {
    const double z = sym(rng), a = 2 * kPi * uni(rng), r = std::sqrt(1 - z * z);
    return Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z);
  };
  // Truth: symmetric soft iron I + E, a hard iron of the given size, an optional mounting.
  Eigen::Matrix3d E;
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) E(i, j) = E(j, i) = o.soft_iron * sym(rng);
  run.soft_iron = Eigen::Matrix3d::Identity() + E;
  run.hard_iron_uT = o.hard_iron_uT * random_unit();
  if (o.mag_to_accel_deg != 0)
    run.mag_to_accel = Eigen::AngleAxisd(o.mag_to_accel_deg * kPi / 180, random_unit()).toRotationMatrix();
  const double dip = o.dip_deg * kPi / 180;
  run.field_world_uT = o.field_uT * Eigen::Vector3d(std::cos(dip), 0.0, -std::sin(dip));  // x north, z up
  const Eigen::Vector3d m_hat = run.field_world_uT.normalized();

  // The field's direction in the magnetometer's axes fills a cap of the given share
  // of the sphere (around a direction off the axes); the attitude about the field is free.
  const Eigen::Vector3d cap_axis = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const Eigen::Quaterniond to_cap = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), cap_axis);
  const double cover = std::clamp(o.coverage, 1e-6, 1.0);
  run.mag.reserve(o.samples);
  run.accel.reserve(o.samples);
  run.attitude.reserve(o.samples);
  for (std::size_t i = 0; i < o.samples; ++i) {
    const double z = 1 - 2 * cover * uni(rng), a = 2 * kPi * uni(rng), r = std::sqrt(std::max(0.0, 1 - z * z));
    const Eigen::Vector3d d_mag = to_cap * Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z);
    const Eigen::Vector3d d_acc = run.mag_to_accel * d_mag;
    const Eigen::Matrix3d R0 = Eigen::Quaterniond::FromTwoVectors(d_acc, m_hat).toRotationMatrix();
    const Eigen::Matrix3d C = Eigen::AngleAxisd(2 * kPi * uni(rng), m_hat).toRotationMatrix() * R0;
    run.attitude.push_back(C);
    Eigen::Vector3d y = run.raw_at(C);
    for (int k = 0; k < 3; ++k) y[k] += o.gain_counts_per_uT * o.noise_uT * gauss(rng);
    if (o.round_to_counts) y = y.array().round();
    run.mag.push_back(y);
    Eigen::Vector3d f = kGravity * C.transpose() * Eigen::Vector3d::UnitZ();
    for (int k = 0; k < 3; ++k) f[k] += o.accel_noise * gauss(rng);
    run.accel.push_back(f);
  }
  return run;
}

}  // namespace imucal
