#pragma once
// The fit's engine: parameter layout, the Gauss–Newton / IRLS loop, the model
// sub-problems and the covariance. Private to libimucal.
//
// Parameter vector x (what the normal equations are in): per sensor the affine
// block (M row-major 9, b 3, accelerometers also the lever arm r 3), then the base
// tilt increment (2, when fitted), then one τ increment per log (when fitted).
// The model vector θ has the same layout with each sensor's block in its model's
// own parameters (seed_model.hpp); x = x(θ). New parameter blocks (e.g. encoder
// corrections) go into the tail beside tilt and τ: a column per residual row.

#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <imucal/fit.hpp>

#include "encoder_selfcal.hpp"
#include "normal_equations.hpp"
#include "samples.hpp"
#include "terms.hpp"

namespace imucal::detail {

struct SensorSpec {
  std::string name;
  SensorKind kind;
};

struct Block {
  std::size_t sensor = 0;  // index into the engine's sensors and LogSamples::y
  std::string name;
  SensorKind kind = SensorKind::gyro;
  bool accel = false;
  FitModel model = FitModel::affine;
  int x0 = 0;          // offset in x (affine block of 12 or 15)
  int t0 = 0, nt = 0;  // offset and size in θ
  AffineModel map;
  Eigen::Vector3d r = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma = Eigen::Vector3d::Ones();  // robust residual scale per axis
  TermBlock terms;  // optional terms (terms.hpp), in the tail
};

struct Layout {
  std::vector<Block> blocks;
  bool any_accel = false;
  bool need_force = false;  // some term needs the specific force (K, g_up)
  int tail_x0 = 0, tail_t0 = 0;
  int tilt = -1;         // x index of the tilt increment, -1 when not fitted
  std::vector<int> tau;  // x index of each log's τ increment, -1 when fixed
  int encoder = -1, encoder_n = 0;  // x index and count of the encoder-harmonic increments
  // Orders 1..encoder_orders are fitted: the first encoder_active of the encoder_n
  // columns; the others are held at zero (kept for the automatic choice of K).
  int encoder_orders = 0, encoder_active = 0;
  int P = 0, T = 0;      // sizes of x and θ
};

struct State {
  Eigen::Vector2d tilt = Eigen::Vector2d::Zero();
  std::vector<double> tau;
  Eigen::VectorXd encoder;  // encoder harmonics (rad), EncoderSelfCal's order
};

struct PassResult {
  NormalEquations ne{0};
  std::vector<double> cost;  // Σ loss per block, unit²
  std::vector<Eigen::Vector3d> sum_abs, sum_sq;
  std::vector<std::size_t> n;
  std::vector<std::vector<double>> abs_residuals;  // [3·block + axis], robust loss only
  std::size_t downweighted = 0;
  // Final pass only:
  std::vector<Eigen::VectorXd> scores;  // Σ Jᵀ·w·e per time block
  std::vector<int> score_log;
  std::vector<Eigen::Vector3d> ref_sum;  // excitation of the reference per block
  std::vector<Eigen::Matrix3d> ref_sq;
};

struct RunOutput {
  Termination termination = Termination::numerical_failure;
  std::string message;
  std::vector<std::string> warnings;
  int iterations = 0;
  double rcond = 0;
  Layout layout;
  State state;
  Eigen::VectorXd theta;  // sensor blocks absolute, tail zero (increments at the solution)
  // The final pass, at the solution. With final_all_orders its normal equations and
  // scores also hold the encoder orders not fitted (for the choice of K; the
  // covariance holds them at zero).
  PassResult final_pass;
  bool final_all_orders = false;
  int final_stride = 1;  // > 1: a thinned run (set_thin_only), its sums on a subset
  Eigen::MatrixXd cov_theta, cov_x;  // empty when stddev is off
};

class Engine {
 public:
  Engine(std::vector<LogSamples> logs, std::vector<SensorSpec> sensors, const FitOptions& o);
  // One full fit with the given model per sensor. `warm`: a result of this engine with
  // the same models to start from (its state, maps and robust scales).
  RunOutput run(const std::vector<FitModel>& models, const RunOutput* warm = nullptr);
  const std::vector<LogSamples>& logs() const { return logs_; }
  const std::vector<SensorSpec>& sensors() const { return sensors_; }
  // Encoder self-calibration (null: off); built over the same logs, in order. Orders
  // 1..orders of it are fitted (default: all).
  void set_encoder_selfcal(std::shared_ptr<const EncoderSelfCal> e) {
    selfcal_ = std::move(e);
    encoder_orders_ = selfcal_ ? selfcal_->harmonics() : 0;
  }
  void set_encoder_orders(int orders) { encoder_orders_ = orders; }
  // The final pass of run() accumulates the columns of every encoder order.
  void set_final_all_orders(bool on) { final_all_orders_ = on; }
  // run() stops after its thinned warm-up and ends with a thinned final pass: a cheap
  // fit on a ninth of a long log, for choices the full run then confirms (K).
  void set_thin_only(bool on) { thin_only_ = on; }
  bool thinnable() const { return thin_stride() > 1; }  // a long log: run() thins first
  int encoder_orders() const { return encoder_orders_; }
  // At the state of `ro` (the last run of this engine): one pass with the columns of
  // every order, and the choice of K (encoder_selfcal.hpp).
  EncoderOrderChoice choose_encoder_orders(const RunOutput& ro) const;

 private:
  void make_layout(const std::vector<FitModel>& models);
  // nq: encoder columns accumulated (-1: the active ones). enc_normal = false: the
  // encoder columns enter the right-hand side and the scores only, their rows of N
  // are left zero (the caller supplies them from an earlier pass).
  // stride > 1: a thinned pass over every stride-th chunk of kThinChunk samples
  // (the warm-up iterations of run()); its sums are not scaled.
  void pass(const State& st, bool weighted, bool final, PassResult& out, int nq = -1, bool enc_normal = true,
            int stride = 1) const;
  static constexpr std::size_t kThinChunk = 64;
  // run()'s warm-up: about this many samples, for at most this many iterations.
  static constexpr std::size_t kThinSamples = 16384;
  static constexpr int kMaxThinIterations = 20;
  int thin_stride() const;  // 1: the logs are short, no warm-up
  Eigen::VectorXd current_x() const;
  bool solve_affine(const NormalEquations& ne, Eigen::VectorXd& x, double& rcond) const;
  // Minimises the normal equations' quadratic over the models' parameters (NLopt);
  // returns x(θ) and sets theta. `previous` is the last iteration's θ, if any.
  Eigen::VectorXd solve_seed(const NormalEquations& ne, const Eigen::VectorXd& x_affine, const State& st,
                             const Eigen::VectorXd* previous, Eigen::VectorXd& theta, bool multi_start) const;
  void theta_to_x(const Eigen::VectorXd& theta, Eigen::VectorXd& x, Eigen::MatrixXd* J) const;
  void x_to_theta_start(const Eigen::VectorXd& x, Eigen::VectorXd& theta) const;
  void covariance(RunOutput& out) const;

  std::vector<LogSamples> logs_;
  std::vector<SensorSpec> sensors_;
  FitOptions options_;
  Layout layout_;
  std::shared_ptr<const EncoderSelfCal> selfcal_;
  int encoder_orders_ = 0;
  bool final_all_orders_ = false;
  bool thin_only_ = false;
  // pass(): the matched filter's per-row accelerometer terms, reused from pass to pass.
  mutable std::vector<SmoothAccelTerms> accel_terms_;
};

// How far τ may reach from a sample: the samples kept leave this much of the run.
inline double time_offset_edge_s(const FitOptions& o) {
  return o.fit_time_offset ? o.time_offset_bound_s : std::abs(o.time_offset_s);
}

Result<std::vector<SensorSpec>> sensor_specs(const RunLog& first, const FitOptions& o,
                                             std::vector<std::string>& warnings);

}  // namespace imucal::detail
