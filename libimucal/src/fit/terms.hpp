#pragma once
// The fit's optional sensor terms (sensor_terms.hpp) inside the engine: their
// parameters, per-sample regressors and normal-equation sums. Private to libimucal.
//
// All three terms are linear in their parameters. They sit in the tail of x (after
// tilt and τ) as increments, like the reference's parameters: the engine solves for
// them together with M and b in the same normal equations, and one pass gives their
// exact value at fixed τ and tilt. Per block the parameters are, in order:
//   g-sensitivity  G row-major (9)                       gyros
//   size effect    δ_y (3), δ_z (3)                      accelerometers
//   temperature    per degree d: matrix (9, or 3 scales), offset (3)

#include <Eigen/Core>
#include <string>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/fit.hpp>
#include <imucal/run_log.hpp>
#include <imucal/sensor_terms.hpp>

#include "reference_eval.hpp"
#include "samples.hpp"

namespace imucal::detail {

struct RunOutput;
struct Block;

inline constexpr int kMaxTermNnz = 3 + 3 + kMaxTemperatureDegree * 4;

struct TermBlock {
  int xe = -1, ne = 0;             // x index of the first parameter, count
  int eg = -1, es = -1, et = -1;   // local offsets of g-sensitivity, size effect, temperature
  Eigen::Vector3d g_position = Eigen::Vector3d::Zero();
  int temp_degree = 0;
  bool temp_matrix = false;
  std::string temp_column;
  double temp_ref_c = 0, temp_min_c = 0, temp_max_c = 0, temp_std_c = 0;
  Eigen::VectorXd p;               // current values
  int per_degree() const { return (temp_matrix ? 9 : 3) + 3; }
};

// One sample's terms: per residual row the sparse regressors (local indices), the
// terms' current value (added to e) and their derivative along τ.
struct TermRows {
  int n[3] = {0, 0, 0};
  int idx[3][kMaxTermNnz];
  double v[3][kMaxTermNnz];
  Eigen::Vector3d value = Eigen::Vector3d::Zero();
  Eigen::Vector3d d_tau = Eigen::Vector3d::Zero();
};

// Sums of one block's term columns against themselves, the row's z = [y, 1] and
// the shared columns (accelerometer: lever arm 3, tilt 2, τ; gyro: τ).
struct TermAcc {
  Eigen::MatrixXd H, S;
  Eigen::MatrixXd Z[3];
  Eigen::VectorXd r;
  void reset(int ne);
  void add(int i, const TermRows& t, double w, const Eigen::Vector4d& z, const double* sv, int ns, double rhs);
  // Adds the sums into N and R; m0 = the block's affine x offset, sidx its shared columns.
  void scatter(const TermBlock& tb, int m0, const int* sidx, int ns, Eigen::MatrixXd& N, Eigen::VectorXd& R) const;
};

// Sets the block's term layout (not xe) from the options and, for temperature, from
// the logs' temperatures of this sensor.
void configure_terms(TermBlock& tb, const std::string& name, bool accel, std::size_t sensor,
                     const std::vector<LogSamples>& logs, const TermOptions& o);

void term_rows(const TermBlock& tb, bool accel, const ReferenceAt& ref, const Eigen::Vector3d& y, double temp_c,
               TermRows& out);

// The column's values at the motion's rows, centred moving average over smoothing_s
// (NaN where the window has no value). Errc::invalid_data when the log lacks it.
Result<std::vector<double>> smoothed_temperature(const RunLog& log, const Motion& m, const std::string& column,
                                                 double smoothing_s);

// Fills ls.temperature_c for the fit's sensors (samples without a temperature are
// excluded); errors name the log and the column.
Result<void> attach_temperatures(const RunLog& log, LogSamples& ls, const std::vector<std::string>& sensors,
                                 const TermOptions& o);

// Fails when a sensor's temperatures do not vary enough to fit any model in them.
Result<void> check_temperature_spread(const std::vector<LogSamples>& logs, const std::vector<std::string>& sensors,
                                      const TermOptions& o);

// The block's terms for the calibration and the report, with σ and identifiability.
void report_terms(const Block& b, const RunOutput& ro, const AffineModel& map, SensorTerms& terms,
                  SensorTerms& stddev, std::vector<std::string>& unidentified, std::vector<std::string>& warnings);

// The optional terms' table (fit_table's second part); empty when no sensor has any.
std::string terms_table(const FitSummary& s);

}  // namespace imucal::detail
