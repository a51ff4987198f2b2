#pragma once
// Magnetometer calibration on the gimbal: hard iron, soft iron and the alignment
// to the inner-rotor frame S, from the gimbal's known rotations. The gimbal is
// non-magnetic, so the field is a constant unknown vector m_W in the base frame:
//
//     C_SW(t)·m_W = M·y(t) + b        y: raw counts, M (3×3, soft iron + scale +
//                                     alignment), b (hard iron), m_W (3)
//
// Gauge: replacing m_W by Q·m_W can be absorbed into (M, b) only if C_SW(t)·Q =
// A·C_SW(t) for all reachable (θ_out, θ_in); with both axes turning this forces
// Q = λ·I. So every direction of m_W is observable — its heading too, since W is
// fixed to the base — and only the scale λ is not: |m_W| is fixed to the field
// strength given (µT) or to 1 ("normalised"), which leaves the sign λ = ±1; it is
// fixed by det M > 0 (a right-handed magnetometer; `right_handed = false` for a
// mirrored one). A tilt of the base is absorbed by m_W and needs no estimate.
//
// Solution (closed form, no iteration): for fixed m_W the problem is linear in
// (M, b), with the regressor Φ(t) = [y(t); 1] shared by the three rows. Projecting
// (M, b) out leaves the cost  m_Wᵀ·Q·m_W  with
//     Q = N·I − Σ_i H_iᵀ G⁻¹ H_i,   G = Σ_t Φ Φᵀ,  H_i = Σ_t Φ(t)·(row i of C_SW(t))
// (C_SW orthonormal), so m_W = |m|·(eigenvector of Q's smallest eigenvalue) and
// (M, b) follow from G⁻¹H_i·m_W. One pass over the samples, a 3×3 eigenproblem.
// The residual is in the calibrated unit (equation error); with noise on y the
// LS estimate of M shrinks by σ_y²/var(y) (≈ 5·10⁻⁵ for the HMC5883L on the
// gimbal), far below the heading budget.
// Uncertainty: the covariance of (M, b, the 2 tangent angles of m_W) from the
// joint Jacobian at the solution, σ² from the residual.

#include <Eigen/Core>
#include <cstddef>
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
#include <imucal/reference.hpp>
#include <imucal/run_log.hpp>

namespace imucal {

struct MagFitOptions {
  std::string sensor = "comp";
  // |m_W|, µT; empty: the field is normalised to 1 and the result's unit is "normalised".
  std::optional<double> field_uT;
  bool right_handed = true;    // sign gauge: det M > 0
  ReferenceOptions reference;  // only the angles are used
  bool drop_repeated_imu_samples = true;
  bool exclude_saturated = true;  // HMC5883L: −4096 (overflow) or an axis at −2048/2047
  double trim_start_s = 0.0, trim_end_s = 0.0;
  std::function<void(std::string_view)> log;  // diagnostics; silent when empty
  IMUCAL_EXPORT std::string validate() const;
};

struct MagFitSummary {
  Termination termination = Termination::invalid_input;
  std::string message;
  std::vector<std::string> warnings;
  std::size_t samples = 0, saturated = 0, repeated = 0;
  Eigen::Vector3d field_base = Eigen::Vector3d::Zero();  // m_W, in the result's unit
  Eigen::Vector3d field_base_stddev = Eigen::Vector3d::Zero();
  double field_dip_rad = 0;      // angle of m_W below W's x–y plane (positive: points down)
  double field_heading_rad = 0;  // atan2(m_W.y, m_W.x)
  double residual_rms = 0;       // over all axes, in the unit
  // Observability: Q's second-smallest eigenvalue per sample, over |m|² (0: the
  // motion leaves a direction of m_W undetermined; ≈ 0.5 for full two-axis motion).
  double observability = 0;
  SensorCalibration calibration;  // copy, for the texts
  std::string unit;

  bool usable() const noexcept { return termination == Termination::converged; }
  IMUCAL_EXPORT std::string brief() const;
  IMUCAL_EXPORT std::string full() const;
};

struct MagFitResult {
  // kind mag, unit "uT" or "normalised"; extra: "field_base" (m_W), "stddev".
  SensorCalibration calibration;
  Eigen::Vector3d field_base = Eigen::Vector3d::Zero();  // m_W in W
  MagFitSummary summary;
};

// From a run log: the reference angles (reference_motion) and the sensor's raw
// columns. Errors (Errc::invalid_data): missing columns or sensor, too few samples.
IMUCAL_EXPORT Result<MagFitResult> fit_magnetometer(const RunLog& log, const MagFitOptions& options = {});

// From a reference motion and one raw sample per motion entry (non-finite entries
// are skipped; `raw.size()` must equal `motion.size()`, else std::invalid_argument).
// Saturation, repeats and trimming are the caller's business here.
IMUCAL_EXPORT Result<MagFitResult> fit_magnetometer(const Motion& motion, std::span<const Eigen::Vector3d> raw,
                                                    const MagFitOptions& options = {});

// Heading of the calibrated field re-expressed in W, rad: atan2 of (C_SWᵀ·x).y, .x.
IMUCAL_EXPORT double heading_in_base_rad(const Eigen::Vector3d& calibrated, double outer_rad, double inner_rad);

}  // namespace imucal
