#pragma once
// Whether a fitted calibration can be trusted: the quality gate of `gimbal-ctl
// calibrate` (docs/quality-gate.md). It judges one fit by
//  - its held-out residuals against the sensor's own noise: per axis, the RMS of
//    calibrated − reference over the noise figure σ_w = RMS(Δr)/√2, Δr the difference
//    of consecutive residuals (a model error is slow next to the sample rate, so the
//    difference keeps the white noise and drops it; a stuck axis, a wrong encoder or a
//    missing term leaves a residual many σ_w large);
//  - its parameter standard deviations (scale, misalignment, time offset);
//  - its identifiability: any parameter the motion does not determine fails.
// The held-out residuals come from apply_calibration() (validation.hpp) on a part of
// the run the fit did not see, or on a second run.

#include <string>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/fit.hpp>
#include <imucal/run_log.hpp>

namespace imucal {

struct GateLimits {
  // Held-out residual RMS over the noise figure, per axis. A white residual gives 1;
  // the reference's own noise (encoder quantisation through the differentiator, which
  // colours it) gives up to 1.41 on the synthetic gimbal runs, a 2° encoder error
  // fitted without self-calibration 2.2–4.8 (docs/quality-gate.md).
  double residual_to_noise_max = 1.8;
  double scale_stddev_ppm_max = 200.0;          // σ of each axis's scale, relative
  double misalignment_stddev_rad_max = 0.5e-3;  // σ of non-orthogonality and mounting angles
  double time_offset_stddev_s_max = 0.5e-3;     // σ of τ per log
  std::size_t min_samples = 500;                // held-out samples per sensor axis
  IMUCAL_EXPORT std::string validate() const;   // "" when valid
};

struct GateCheck {
  std::string sensor;  // "acc1", ... ; "run" for the time offset and convergence
  std::string what;    // "residual x", "scale y", "misalignment", "time offset", "unidentified", ...
  double value = 0, limit = 0;
  std::string unit;    // of value and limit ("" for ratios and counts)
  bool pass = false;
  std::string reason;  // why it failed, in words ("residual 23.1 × its noise: a model error")
};

struct GateVerdict {
  bool pass = false;
  std::vector<GateCheck> checks;
  // The failed checks' reasons, one per line ("" when it passed).
  IMUCAL_EXPORT std::string reasons() const;
  // One line per check: sensor, what, value, limit, PASS/FAIL; a verdict line last.
  IMUCAL_EXPORT std::string table() const;
};

// `held_out`: apply_calibration() of the fit's calibration on data it was not fitted to
// (the `<s>_<axis>_<unit>` and `<s>_ref_<axis>_<unit>` columns). Errors: invalid limits;
// a fitted gyro or accelerometer without its columns in `held_out`.
IMUCAL_EXPORT Result<GateVerdict> quality_gate(const FitSummary& fit, const RunLog& held_out,
                                               const GateLimits& limits = {});

}  // namespace imucal
