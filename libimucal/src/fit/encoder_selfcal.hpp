#pragma once
// Encoder self-calibration inside the fit: the periodic errors of both encoders as
// parameters of the reference. Private to libimucal; docs/calibration-model.md
// ("Encoder self-calibration") has the model and its identifiability.
//
// Per axis a and harmonic k = 1..K, in the *reading* φ (as the lookup tables of
// encoder_lut.hpp):  e_a(φ) = Σ_k c_k·cos kφ + s_k·sin kφ (rad),  θ = φ − e_a(φ).
// The reference's angle, rate and acceleration are the smoothing differentiator
// (a linear operator D) applied to θ, and φ is data, so
//     state(p) = D[φ] − Σ_j p_j·D[b_j(φ)],     b_j ∈ {cos kφ, sin kφ}
// is exactly linear in p: D[b_j] is computed once per log, and the motion for any
// p is a sum. The reference (ω, α, C_SW) is nonlinear in the state; its Jacobian
// is chained through the same Hermite interpolation the fit evaluates at t + τ
// (reference_eval.hpp), so the Gauss–Newton fixed point is the least-squares one.

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/encoder_lut.hpp>
#include <imucal/fit.hpp>
#include <imucal/reference.hpp>
#include <imucal/run_log.hpp>

#include "reference_eval.hpp"

namespace imucal::detail {

class EncoderSelfCal {
 public:
  // Harmonics 1..K of the axes marked in `axes` ([0] outer/X, [1] inner/Y).
  EncoderSelfCal(int harmonics, std::array<bool, 2> axes);

  int harmonics() const { return K_; }
  bool axis_active(int a) const { return axes_[a]; }
  int active_axes() const { return static_cast<int>(axes_[0]) + static_cast<int>(axes_[1]); }
  // Parameters: 2 per active axis and order, ordered by order first
  // ([c_1, s_1] of each axis, then order 2, …), so orders 1..k are the prefix(k).
  int size() const { return Q_; }
  int prefix(int orders) const { return 2 * active_axes() * orders; }
  int index(int order, int axis, bool sin) const;  // -1 when the axis is not active
  int axis_of(int q) const { return axis_[q]; }
  int order_of(int q) const { return order_[q]; }
  bool is_sin(int q) const { return sin_[q]; }

  // Keeps one log's readings and base motion (in the order the engine holds its logs).
  // `motion` is reference_motion(log, ref) (table, if any, applied). The basis D[b_j]
  // of orders 1..exact_orders() is the differentiator's, exact; the other orders get
  // the chain rule at the smoothed angle (b(φ̂), b'·φ̂', b''·φ̂'² + b'·φ̂'': the
  // harmonic without the window's smoothing), which is all the choice of K needs and
  // costs no smoothing pass. Fit only prepared orders.
  void add_log(const RunLog& log, const Motion& motion, const ReferenceOptions& ref);
  // The exact basis for orders 1..orders, in every log added.
  void prepare(int orders);
  int exact_orders() const { return exact_; }

  // Sets motions[L].state = base − Σ p_j·D[b_j] over the first nq parameters (-1: all).
  void apply(const Eigen::VectorXd& p, std::vector<Motion*> motions, int nq = -1) const;

  // d(interpolated state at t)/dp for the first nq parameters, rows [θ_out, θ_in,
  // ω_out, ω_in, α_out, α_in].
  void state_jacobian(std::size_t L, const Motion& m, std::size_t hint, double t, int nq,
                      Eigen::Matrix<double, 6, Eigen::Dynamic>& J) const;

  // Fraction of 10° bins of the reading that axis a visits in log L's rows.
  static double coverage(const RunLog& log, const Motion& motion, int axis);

 private:
  int K_ = 0, Q_ = 0;
  std::array<bool, 2> axes_{};
  std::vector<int> axis_, order_;
  std::vector<bool> sin_;
  struct LogBasis {
    std::vector<GimbalState<double>> base;
    std::vector<double> d;  // [(row·Q + q)·3 + {value, rate, accel}]
    std::vector<double> t_s, phi[2];  // row times, readings (rad) of the active axes
  };
  void exact_column(LogBasis& lb, int q) const;
  std::vector<LogBasis> logs_;
  DifferentiatorOptions differentiator_;
  int exact_ = 0;
};

// d(ω_S, α_S, g·C_SW·up_W)/d(state) at an interpolated state: 9×6, rows ω(3), α(3),
// g_up(3); columns as EncoderSelfCal::state_jacobian.
Eigen::Matrix<double, 9, 6> reference_state_partials(const ShiftedState& st, const Eigen::Vector3d& up_W, double g);

struct RunOutput;
struct LogSamples;

// Harmonics 1..K of the axes that cover their revolution, over the engine's logs (same
// order), or null when no axis does. The axes left out are named in `notes`.
std::shared_ptr<EncoderSelfCal> make_encoder_selfcal(std::span<const RunLog> logs,
                                                     const std::vector<LogSamples>& samples, const FitOptions& o,
                                                     int K, std::vector<std::string>& notes);

// The automatic choice of K (FitOptions::kAutoEncoderHarmonics) from one pass with every
// order's columns at a fitted state: per order k the robust Wald statistic W_k of its
// 2 per axis coefficients (one Gauss–Newton step of the full model, sandwich
// covariance), and IC(K) = Σ_{k>K} W_k + (parameters of K)·ln(time blocks).
struct EncoderOrderChoice {
  int orders = 0;
  std::vector<double> wald;       // W_k, k = 1..Kmax
  std::vector<double> criterion;  // IC(K), K = 0..Kmax
  double penalty_per_order = 0;   // 2·(axes)·ln(blocks)
  bool ok = false;                // false: the full system could not be solved
};

// Harmonics with σ, tables and warnings into the summary; the JSON field
// "encoder_harmonics" into the calibration.
void report_encoder_selfcal(const RunOutput& ro, const EncoderSelfCal& e, const FitOptions& o, FitSummary& sum,
                            Calibration& cal);

// The fitted error of one axis as a table of counts_per_rev entries (counts),
// added to `base` (the table the reference already applied) when given.
EncoderLut encoder_lut_from_harmonics(const Eigen::VectorXd& coef_rad, int K, const EncoderLut* base,
                                      EncoderLutProvenance provenance);

}  // namespace imucal::detail
