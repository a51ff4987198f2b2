#pragma once
// Synthetic calibration runs whose encoders have a 2° periodic error, shared by the
// encoder compensation (tables from a seed run) and self-calibration (in the fit) tests.

#include <cstdint>

#include <imucal/encoder.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/synthetic.hpp>

namespace imucal::test {

// 2° peak over harmonics 1–3 (1.4° + 0.45° + 0.15°), the phases set per axis.
inline EncoderModel two_degree_encoder(double phase) {
  EncoderModel e;
  e.harmonics = {{1, 1.40 * kDegToRad, phase}, {2, 0.45 * kDegToRad, 2 * phase + 0.5}, {3, 0.15 * kDegToRad, 1.1}};
  e.noise_rms_rad = 0.06 * kDegToRad;
  return e;
}

// A multi-rate calibration run of the default IMU (no magnetometer) with realistic
// servo speed ripple and realistic encoders.
inline SyntheticOptions encoder_run_options(std::uint64_t seed, double duration_s) {
  SyntheticOptions o;
  o.seed = seed;
  o.sensors = default_imu_truth(seed);
  o.sensors.erase("comp");
  o.schedule = multi_rate_schedule(duration_s);
  o.ripple_rel = 0.01;
  o.encoder_x = realistic_encoder(0.0);
  o.encoder_y = realistic_encoder(0.0);
  return o;
}

// Gives both axes the 2° error, with different phases.
inline void add_two_degree_encoder_error(SyntheticOptions& o) {
  o.encoder_x = two_degree_encoder(0.3);
  o.encoder_y = two_degree_encoder(1.9);
}

}  // namespace imucal::test
