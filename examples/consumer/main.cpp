// Computes the reference a perfect IMU on the gimbal would read, with the
// installed libraries: inner rotor at 30°, outer turning at 90 °/s.
#include <cstdio>

#include <gimbal/version.hpp>
#include <imucal/kinematics.hpp>

int main() {
  imucal::GimbalState<double> s;
  s.inner_rad = 30.0 * imucal::kDegToRad;
  s.outer_rate_rad_s = 90.0 * imucal::kDegToRad;
  const Eigen::Vector3d w = imucal::omega_inner(s);
  const Eigen::Vector3d f = imucal::specific_force_inner<double>(
      s, Eigen::Vector3d(0.04, 0, 0), Eigen::Vector3d::UnitZ(), imucal::kStandardGravity);
  std::printf("gimbal %s\nomega_S = %.6f %.6f %.6f rad/s\nf_S = %.6f %.6f %.6f m/s^2\n",
              gimbal::version().data(), w.x(), w.y(), w.z(), f.x(), f.y(), f.z());
  // ω_S = (cos30°, 0, sin30°)·π/2 — check it, so the test fails if the install is broken.
  const bool ok = std::abs(w.x() - 1.3603495231756633) < 1e-12 && std::abs(w.z() - 0.7853981633974483) < 1e-12;
  return ok ? 0 : 1;
}
