// Computes the reference a perfect IMU on the gimbal would read, with the
// installed libraries: inner rotor at 30°, outer turning at 90 °/s. It also calls
// out-of-line members of plain structs (ImuSeries, RunSummary, RecorderSummary,
// CalibrationBlob), which link only if the libraries export them (a shared build).
#include <cmath>
#include <cstdio>
#include <string>

#include <gimbal/control.hpp>
#include <gimbal/imu_calibration_blob.hpp>
#include <gimbal/recorder.hpp>
#include <gimbal/version.hpp>
#include <imucal/imu_series.hpp>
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
  bool ok = std::abs(w.x() - 1.3603495231756633) < 1e-12 && std::abs(w.z() - 0.7853981633974483) < 1e-12;

  imucal::ImuSeries series;
  series.t_s = {0.0, 0.004, 0.008, 0.012};
  const double rate_hz = series.rate_hz();  // 4 ms steps: 250 Hz
  gimbal::RecorderSummary rec;
  rec.rows = 250;
  rec.duration_s = 1.0;
  rec.csv_path = "run.csv";
  const gimbal::RunSummary run;
  gimbal::CalibrationBlob blob;
  blob.sensors.push_back(gimbal::BlobSensor{});
  std::printf("rate %.1f Hz\n%s\n%s\n", rate_hz, rec.brief().c_str(), run.brief().c_str());
  ok = ok && std::abs(rate_hz - 250.0) < 1e-9 && rec.brief() == "recorded 250 rows (1.0 s) to run.csv" &&
       run.brief().starts_with("finished after 0.00 s") && blob.find(blob.sensors[0].index) == &blob.sensors[0];
  return ok ? 0 : 1;
}
