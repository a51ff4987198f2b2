// fit_calibration(): logs → samples → engine runs → calibration, reports and the
// identifiability verdicts.

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/mag_fit.hpp>

#include "engine.hpp"
#include "mag_in_fit.hpp"

namespace imucal {

namespace {

using Json = nlohmann::ordered_json;
using detail::Block;
using detail::RunOutput;

// Excitation below which a reference direction counts as constant (the scale and
// offset of the axis measuring it cannot be told apart): a good profile varies every
// axis by tens of °/s and by ±g; the reference's own noise is < 1 °/s and < 0.05 m/s².
constexpr double kMinRateStd = 0.05;    // rad/s (2.9 °/s)
constexpr double kMinForceStd = 0.3;    // m/s²
// A parameter whose 1σ exceeds these is reported as poorly determined.
constexpr double kMaxScaleRelStd = 1e-2;
constexpr double kMaxAngleStd = 1e-2;   // rad
constexpr double kMaxGyroOffsetStd = 1e-2;   // rad/s
constexpr double kMaxAccelOffsetStd = 0.1;   // m/s²
constexpr double kMaxLeverStd = 1e-2;   // m
constexpr double kMaxTauStd = 5e-3;     // s
constexpr double kMaxTiltStd = 1e-2;    // rad

constexpr char kAxis[] = {'x', 'y', 'z'};

Json vec(const auto& v) {
  Json a = Json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}
Json mat(const Eigen::Matrix3d& m) {
  Json a = Json::array();
  for (int r = 0; r < 3; ++r) a.push_back(vec(m.row(r)));
  return a;
}

Eigen::Matrix<double, 9, 1> physical_vector(const Eigen::Matrix3d& M) {
  const AffineDecomposition d = decompose(M);
  Eigen::Matrix<double, 9, 1> v;
  v << d.scale, d.nonorthogonality_rad, d.mount_euler_xyz_rad;
  return v;
}

std::string axis_phrase(int i) {
  return i == 1 ? "axis y (along the inner rotor)" : fmt::format("axis {}", kAxis[i]);
}

void add_unique(std::vector<std::string>& v, const std::string& s) {
  if (std::find(v.begin(), v.end(), s) == v.end()) v.push_back(s);
}

FitResult build_result(const RunOutput& ro, const FitOptions& o, FitSummary base,
                       const detail::EncoderSelfCal* selfcal) {
  FitResult res;
  FitSummary& sum = res.summary;
  sum = std::move(base);
  sum.termination = ro.termination;
  sum.message = ro.message;
  sum.iterations = sum.tilt_iterations = ro.iterations;
  for (const auto& w : ro.warnings) sum.warnings.push_back(w);
  sum.downweighted = ro.final_pass.downweighted;
  Calibration& cal = res.calibration;
  cal.gravity_m_s2 = o.gravity_m_s2;
  cal.base_tilt_rad = ro.state.tilt;
  const auto& ly = ro.layout;
  const auto& pr = ro.final_pass;
  const bool have_cov = ro.cov_x.size() > 0;
  const auto sd_x = [&](int i) { return have_cov ? std::sqrt(std::max(ro.cov_x(i, i), 0.0)) : 0.0; };
  const auto sd_t = [&](int i) { return have_cov ? std::sqrt(std::max(ro.cov_theta(i, i), 0.0)) : 0.0; };

  sum.time_offsets_s = ro.state.tau;
  sum.time_offset_stddev_s.assign(ro.state.tau.size(), 0.0);
  for (std::size_t L = 0; L < ly.tau.size(); ++L)
    if (ly.tau[L] >= 0) sum.time_offset_stddev_s[L] = sd_x(ly.tau[L]);
  if (ly.tilt >= 0) sum.base_tilt_stddev_rad = Eigen::Vector2d(sd_x(ly.tilt), sd_x(ly.tilt + 1));

  for (std::size_t bi = 0; bi < ly.blocks.size(); ++bi) {
    const Block& b = ly.blocks[bi];
    SensorCalibration sc;
    sc.kind = b.kind;
    sc.unit = std::string(si_unit(b.kind));
    sc.model = std::string(to_string(b.model));
    sc.map = b.map;
    if (b.accel) sc.lever_arm_m = b.r;
    sc.time_offset_s = ro.state.tau.empty() ? 0.0 : ro.state.tau[0];
    const double n = static_cast<double>(std::max<std::size_t>(pr.n[bi], 1));
    sc.residual.mean_abs = pr.sum_abs[bi] / n;
    sc.residual.rms = (pr.sum_sq[bi] / n).cwiseSqrt();
    sc.samples = pr.n[bi];

    SensorReport rep;
    rep.kind = b.kind;
    rep.model = b.model;
    rep.cost = pr.cost[bi];
    rep.physical = decompose(b.map.M);
    std::vector<std::string> warnings;
    if (have_cov) {
      Eigen::Matrix<double, 9, 9> covM = ro.cov_x.block<9, 9>(b.x0, b.x0);
      for (int i = 0; i < 3; ++i) {
        for (int c = 0; c < 3; ++c) rep.matrix_stddev(i, c) = std::sqrt(std::max(covM(3 * i + c, 3 * i + c), 0.0));
        rep.offset_stddev[i] = sd_x(b.x0 + 9 + i);
      }
      if (b.accel) rep.lever_arm_stddev_m = Eigen::Vector3d(sd_x(b.x0 + 12), sd_x(b.x0 + 13), sd_x(b.x0 + 14));
      // Physical terms by linear propagation through decompose() (central differences).
      Eigen::Matrix<double, 9, 9> G;
      const double h = 1e-6 * b.map.M.cwiseAbs().maxCoeff();
      for (int j = 0; j < 9; ++j) {
        Eigen::Matrix3d Mp = b.map.M, Mm = b.map.M;
        Mp(j / 3, j % 3) += h;
        Mm(j / 3, j % 3) -= h;
        G.col(j) = (physical_vector(Mp) - physical_vector(Mm)) / (2 * h);
      }
      const Eigen::Matrix<double, 9, 9> covP = G * covM * G.transpose();
      for (int i = 0; i < 3; ++i) {
        rep.scale_stddev[i] = std::sqrt(std::max(covP(i, i), 0.0));
        rep.nonorthogonality_stddev_rad[i] = std::sqrt(std::max(covP(3 + i, 3 + i), 0.0));
        rep.mount_euler_stddev_rad[i] = std::sqrt(std::max(covP(6 + i, 6 + i), 0.0));
      }
    }
    if (b.model != FitModel::affine) {
      const Eigen::VectorXd& th = ro.theta;
      rep.seed_euler_xyz_rad = th.segment<3>(b.t0);
      rep.seed_scale = th.segment<3>(b.t0 + 3);
      rep.seed_offset = th.segment<3>(b.t0 + 6);
      rep.seed_euler_stddev_rad = Eigen::Vector3d(sd_t(b.t0), sd_t(b.t0 + 1), sd_t(b.t0 + 2));
      rep.seed_scale_stddev = Eigen::Vector3d(sd_t(b.t0 + 3), sd_t(b.t0 + 4), sd_t(b.t0 + 5));
      rep.seed_offset_stddev = Eigen::Vector3d(sd_t(b.t0 + 6), sd_t(b.t0 + 7), sd_t(b.t0 + 8));
    }

    // Identifiability 1: directions in which the reference hardly varies.
    if (pr.n[bi] > 1 && !pr.ref_sum.empty()) {
      const Eigen::Vector3d mean = pr.ref_sum[bi] / n;
      const Eigen::Matrix3d cov = pr.ref_sq[bi] / n - mean * mean.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
      const double limit = b.accel ? kMinForceStd : kMinRateStd;
      for (int e = 0; e < 3; ++e) {
        const double sd = std::sqrt(std::max(es.eigenvalues()[e], 0.0));
        if (sd >= limit) continue;
        const Eigen::Vector3d dir = es.eigenvectors().col(e);
        int i = 0;
        dir.cwiseAbs().maxCoeff(&i);
        const std::string what = b.accel ? "specific force along" : "rate about";
        const std::string unit_sd =
            b.accel ? fmt::format("{:.3f} m/s^2", sd) : fmt::format("{:.2f} deg/s", sd * kRadToDeg);
        if (std::abs(dir[i]) > 0.95) {
          add_unique(rep.unidentified, fmt::format("scale_{}", kAxis[i]));
          add_unique(rep.unidentified, fmt::format("offset_{}", kAxis[i]));
          warnings.push_back(fmt::format(
              "{}: scale and offset of {} not separable: the reference {} {} hardly varies (std {}); "
              "use a profile that changes it",
              b.name, axis_phrase(i), what, kAxis[i], unit_sd));
        } else {
          add_unique(rep.unidentified, "scale_offset_combination");
          warnings.push_back(fmt::format(
              "{}: scales and offsets not separable along the direction ({:+.2f}, {:+.2f}, {:+.2f}) of S: the "
              "reference {} it hardly varies (std {})",
              b.name, dir[0], dir[1], dir[2], what, unit_sd));
        }
      }
    }
    // Identifiability 2: parameters whose standard deviation is beyond use.
    if (have_cov) {
      const double max_off = b.accel ? kMaxAccelOffsetStd : kMaxGyroOffsetStd;
      for (int i = 0; i < 3; ++i) {
        const std::string sname = fmt::format("scale_{}", kAxis[i]);
        const double rel = rep.scale_stddev[i] / std::max(rep.physical.scale[i], 1e-300);
        if (rel > kMaxScaleRelStd && std::find(rep.unidentified.begin(), rep.unidentified.end(), sname) ==
                                         rep.unidentified.end()) {
          add_unique(rep.unidentified, sname);
          warnings.push_back(fmt::format("{}: scale of {} poorly determined (1 sigma {:.2f} %)", b.name,
                                         axis_phrase(i), rel * 100));
        }
        const std::string oname = fmt::format("offset_{}", kAxis[i]);
        if (rep.offset_stddev[i] > max_off &&
            std::find(rep.unidentified.begin(), rep.unidentified.end(), oname) == rep.unidentified.end()) {
          add_unique(rep.unidentified, oname);
          warnings.push_back(fmt::format("{}: offset of {} poorly determined (1 sigma {:.3g} {})", b.name,
                                         axis_phrase(i), rep.offset_stddev[i], sc.unit));
        }
        if (rep.lever_arm_stddev_m && (*rep.lever_arm_stddev_m)[i] > kMaxLeverStd) {
          add_unique(rep.unidentified, fmt::format("lever_arm_{}", kAxis[i]));
          warnings.push_back(fmt::format("{}: lever arm {} poorly determined (1 sigma {:.1f} mm)", b.name, kAxis[i],
                                         (*rep.lever_arm_stddev_m)[i] * 1e3));
        }
      }
      if (std::max(rep.nonorthogonality_stddev_rad.maxCoeff(), rep.mount_euler_stddev_rad.maxCoeff()) >
          kMaxAngleStd) {
        add_unique(rep.unidentified, "misalignment");
        warnings.push_back(fmt::format("{}: axis misalignment poorly determined (1 sigma up to {:.2f} deg)", b.name,
                                       std::max(rep.nonorthogonality_stddev_rad.maxCoeff(),
                                                rep.mount_euler_stddev_rad.maxCoeff()) *
                                           kRadToDeg));
      }
    }

    // Model-specific JSON fields beside matrix/offset (calibration-format.md).
    if (rep.seed_scale) {
      sc.extra["scale"] = vec(*rep.seed_scale).dump();
      sc.extra["orientation_euler_rad"] = vec(*rep.seed_euler_xyz_rad).dump();
      sc.extra["offset_model"] = vec(*rep.seed_offset).dump();
    } else {
      sc.extra["scale"] = vec(rep.physical.scale).dump();
      sc.extra["orientation_euler_rad"] = vec(rep.physical.mount_euler_xyz_rad).dump();
    }
    sc.extra["nonorthogonality_rad"] = vec(rep.physical.nonorthogonality_rad).dump();
    if (have_cov) {
      Json sd = Json::object();
      sd["matrix"] = mat(rep.matrix_stddev);
      sd["offset"] = vec(rep.offset_stddev);
      if (rep.lever_arm_stddev_m) sd["lever_arm_m"] = vec(*rep.lever_arm_stddev_m);
      sd["time_offset_s"] = sum.time_offset_stddev_s.empty() ? 0.0 : sum.time_offset_stddev_s[0];
      if (rep.seed_scale) {
        sd["scale"] = vec(*rep.seed_scale_stddev);
        sd["orientation_euler_rad"] = vec(*rep.seed_euler_stddev_rad);
        sd["offset_model"] = vec(*rep.seed_offset_stddev);
      } else {
        sd["scale"] = vec(rep.scale_stddev);
        sd["orientation_euler_rad"] = vec(rep.mount_euler_stddev_rad);
      }
      sd["nonorthogonality_rad"] = vec(rep.nonorthogonality_stddev_rad);
      sc.extra["stddev"] = sd.dump();
    }
    if (b.terms.ne) {
      detail::report_terms(b, ro, b.map, rep.terms, rep.terms_stddev, rep.unidentified, warnings);
      set_sensor_terms(sc, rep.terms, have_cov ? &rep.terms_stddev : nullptr);
    }
    if (!rep.unidentified.empty()) {
      Json u = Json::array();
      for (const auto& s : rep.unidentified) u.push_back(s);
      sc.extra["unidentified"] = u.dump();
    }
    if (!warnings.empty()) {
      Json w = Json::array();
      for (const auto& s : warnings) w.push_back(s);
      sc.extra["warnings"] = w.dump();
    }
    for (auto& w : warnings) sum.warnings.push_back(std::move(w));
    cal.sensors[b.name] = std::move(sc);
    sum.sensors[b.name] = std::move(rep);
  }
  if (have_cov) {
    if (ly.tilt >= 0) {
      cal.extra["base_tilt_stddev_rad"] = vec(sum.base_tilt_stddev_rad).dump();
      if (sum.base_tilt_stddev_rad.maxCoeff() > kMaxTiltStd)
        sum.warnings.push_back(fmt::format("base tilt poorly determined (1 sigma {:.1f} mrad)",
                                           sum.base_tilt_stddev_rad.maxCoeff() * 1e3));
    }
    for (std::size_t L = 0; L < ly.tau.size(); ++L)
      if (ly.tau[L] >= 0 && sum.time_offset_stddev_s[L] > kMaxTauStd)
        sum.warnings.push_back(fmt::format("log {}: time offset poorly determined (1 sigma {:.1f} ms)", L + 1,
                                           sum.time_offset_stddev_s[L] * 1e3));
  }
  if (ro.state.tau.size() > 1) {
    cal.extra["time_offset_per_log_s"] = vec(Eigen::Map<const Eigen::VectorXd>(
                                                 ro.state.tau.data(), static_cast<Eigen::Index>(ro.state.tau.size())))
                                             .dump();
    if (have_cov)
      cal.extra["time_offset_stddev_per_log_s"] =
          vec(Eigen::Map<const Eigen::VectorXd>(sum.time_offset_stddev_s.data(),
                                                static_cast<Eigen::Index>(sum.time_offset_stddev_s.size())))
              .dump();
  }
  if (selfcal) detail::report_encoder_selfcal(ro, *selfcal, o, sum, cal);
  sum.calibration = cal;
  return res;
}

int model_parameter_count(FitModel m, bool accel) { return (m == FitModel::affine ? 12 : 9) + (accel ? 3 : 0); }

std::string encoder_choice_text(const FitOptions& o, const detail::EncoderSelfCal* e, int orders,
                                const detail::EncoderOrderChoice& c, const std::vector<std::string>& notes) {
  if (o.encoder_harmonics == 0) return {};
  std::string axes;
  if (e)
    for (int a = 0; a < 2; ++a)
      if (e->axis_active(a)) axes += axes.empty() ? (a ? "y" : "x") : (a ? " and y" : " and x");
  if (o.encoder_harmonics > 0)
    return e ? fmt::format("encoder self-calibration: K = {} (given), servo {}", orders, axes)
             : "encoder self-calibration: off (no axis turns a full revolution)";
  if (o.reference.rate_source != RateSource::encoder)
    return "encoder self-calibration: off (the reference rates are the servos')";
  if (!e) {
    std::string s = "encoder self-calibration: off (no axis turns a full revolution";
    return s + (notes.empty() ? ")" : "; " + notes.front() + ")");
  }
  std::string s = fmt::format("encoder self-calibration: K = {} chosen automatically for servo {}", orders, axes);
  if (!c.wald.empty()) {
    s += " (evidence per order";
    for (double w : c.wald) s += fmt::format(" {:.3g}", w);
    s += fmt::format(" against {:.1f}; --encoder-harmonics K forces K, 0 turns it off)", c.penalty_per_order);
  }
  for (const auto& n : notes) s += "; " + n;
  return s;
}

}  // namespace

Result<FitResult> fit_calibration(const RunLog& log, const FitOptions& o) {
  return fit_calibration(std::span<const RunLog>(&log, 1), o);
}

Result<FitResult> fit_calibration(std::span<const RunLog> logs, const FitOptions& o) {
  if (const auto err = o.validate(); !err.empty()) return fail(Errc::invalid_data, err);
  if (logs.empty()) return fail(Errc::invalid_data, "no run log given");
  for (std::size_t L = 0; L < logs.size(); ++L)
    for (const char* col : {"t", "x_angle_meas", "y_angle_meas"})
      if (!logs[L].has(col))
        return fail(Errc::invalid_data, fmt::format("{}the log has no column '{}'",
                                                    logs.size() > 1 ? fmt::format("log {}: ", L + 1) : "", col));
  FitSummary base;
  base.model = o.model;
  base.logs = logs.size();
  auto specs = detail::sensor_specs(logs[0], o, base.warnings);
  if (!specs) return std::unexpected(specs.error());
  std::vector<std::string> names;
  for (const auto& s : *specs) names.push_back(s.name);

  const auto sel = detail::selection_options(o, detail::time_offset_edge_s(o), o.matched_filter);
  std::vector<detail::LogSamples> samples;
  std::vector<std::size_t> counts(names.size(), 0);
  std::vector<detail::SensorTally> tallies(names.size());
  for (std::size_t L = 0; L < logs.size(); ++L) {
    const std::string where = logs.size() > 1 ? fmt::format("log {}: ", L + 1) : "";
    for (const auto& n : names)
      if (!logs[L].has_sensor(n))
        return fail(Errc::invalid_data, where + "the log has no sensor '" + n + "' (columns " + n + "_x/_y/_z)");
    // An axis that reads one value throughout (a broken channel) makes the normal
    // equations singular; name it rather than report a singular fit.
    for (const auto& n : names)
      for (const char* ax : {"_x", "_y", "_z"}) {
        const RunLog::Column& c = logs[L].at(n + ax);
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (double v : c)
          if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
        if (lo == hi)
          return fail(Errc::invalid_data,
                      fmt::format("{}{}{} reads {:g} in every row: a stuck or broken axis (leave the sensor out with "
                                  "--sensors)",
                                  where, n, ax, lo));
      }
    detail::SelectionCounts c;
    auto s = detail::select_samples(logs[L], names, o.reference, sel, c);
    if (s && o.terms.temperature)
      if (auto t = detail::attach_temperatures(logs[L], *s, names, o.terms); !t) s = std::unexpected(t.error());
    if (!s) {
      Error e = s.error();
      e.message = where + e.message;
      return std::unexpected(e);
    }
    base.rows += logs[L].rows();
    base.repeated_rows += c.repeated_rows;
    base.index_jumps += c.index_jumps;
    base.saturated += c.saturated;
    base.settling += c.settling;
    for (std::size_t i = 0; i < names.size(); ++i) counts[i] += s->count[i], tallies[i] += c.per_sensor[i];
    samples.push_back(std::move(*s));
  }
  for (std::size_t i = 0; i < names.size(); ++i)
    if (counts[i] < 100)
      return fail(Errc::invalid_data, detail::too_few_samples(names[i], counts[i], 100, tallies[i]));
  if (o.terms.temperature)
    if (auto t = detail::check_temperature_spread(samples, names, o.terms); !t) return std::unexpected(t.error());
  if (base.index_jumps)
    base.warnings.push_back(fmt::format("imu_data_index jumped {} times: IMU samples were lost", base.index_jumps));

  // Encoder self-calibration: forced K, or (default) the orders the data support.
  const bool auto_k = o.encoder_harmonics == FitOptions::kAutoEncoderHarmonics;
  std::shared_ptr<detail::EncoderSelfCal> selfcal;
  std::vector<std::string> enc_notes;
  if (o.encoder_harmonics > 0)
    selfcal = detail::make_encoder_selfcal(logs, samples, o, o.encoder_harmonics, base.warnings);
  else if (auto_k && o.reference.rate_source == RateSource::encoder)
    selfcal = detail::make_encoder_selfcal(logs, samples, o, FitOptions::kMaxAutoEncoderHarmonics, enc_notes);
  detail::Engine engine(std::move(samples), *specs, o);
  engine.set_encoder_selfcal(selfcal);
  const std::size_t ns = specs->size();
  detail::EncoderOrderChoice choice;
  // The automatic K: fit without the encoder terms, then from one pass with every
  // order's columns the orders the data support; refit with them (from the fit so far)
  // and check again at the new solution, where the residual no longer holds the
  // periodic error, until the choice stands (at most three rounds).
  // A long log makes the rounds first on the run's thinned warm-up subset (a ninth of
  // the samples, so the choice there is a first guess), then once on all the data,
  // which confirms the guess or goes on from it.
  const auto choose_orders = [&](FitModel m) {
    const std::vector<FitModel> models(ns, m);
    engine.set_encoder_orders(0);
    engine.set_final_all_orders(true);
    const auto rounds = [&](RunOutput ro, bool keep_choice) {
      for (int attempt = 0; attempt < 3 && ro.termination == Termination::converged; ++attempt) {
        const detail::EncoderOrderChoice c = engine.choose_encoder_orders(ro);
        if (!c.ok) break;
        if (keep_choice) choice = c;
        if (c.orders == engine.encoder_orders()) break;
        selfcal->prepare(c.orders);
        engine.set_encoder_orders(c.orders);
        RunOutput next = engine.run(models, &ro);
        ro = std::move(next);
      }
      return ro;
    };
    RunOutput ro;
    if (engine.thinnable()) {
      engine.set_thin_only(true);
      RunOutput guess = rounds(engine.run(models), false);
      engine.set_thin_only(false);
      const bool usable = guess.termination == Termination::converged;
      if (!usable) engine.set_encoder_orders(0);
      ro = engine.run(models, usable ? &guess : nullptr);
    } else {
      ro = engine.run(models);
    }
    ro = rounds(std::move(ro), true);
    engine.set_final_all_orders(false);
    return ro;
  };
  const bool choosing = auto_k && selfcal;
  FitResult result;
  if (o.model != FitModel::best) {
    const RunOutput ro = choosing ? choose_orders(o.model) : engine.run(std::vector<FitModel>(ns, o.model));
    result = build_result(ro, o, base, selfcal.get());
  } else {
    if (choosing) choose_orders(FitModel::affine);
    // Every model; per sensor the lowest BIC = n·ln(cost/n) + k·ln(n). The plain lowest
    // residual would always pick affine, which contains both seed models.
    std::vector<ModelScore> scores;
    std::vector<FitModel> chosen(ns, FitModel::affine);
    std::vector<double> best_bic(ns, std::numeric_limits<double>::infinity());
    std::vector<RunOutput> runs;
    for (FitModel m : {FitModel::affine, FitModel::seed1, FitModel::seed2}) {
      runs.push_back(engine.run(std::vector<FitModel>(ns, m)));
      const RunOutput& ro = runs.back();
      for (std::size_t b = 0; b < ns; ++b) {
        const auto& blk = ro.layout.blocks[b];
        ModelScore s;
        s.sensor = blk.name;
        s.model = m;
        s.parameters = model_parameter_count(m, blk.accel);
        s.cost = ro.final_pass.cost[b];
        const double n = 3.0 * static_cast<double>(std::max<std::size_t>(ro.final_pass.n[b], 1));
        s.rms = (ro.final_pass.sum_sq[b] / (n / 3.0)).cwiseSqrt();
        s.bic = n * std::log(std::max(s.cost, 1e-300) / n) + s.parameters * std::log(n);
        if (ro.termination == Termination::converged && s.bic < best_bic[b]) best_bic[b] = s.bic, chosen[b] = m;
        scores.push_back(s);
      }
    }
    for (auto& s : scores)
      for (std::size_t b = 0; b < ns; ++b)
        if (s.sensor == (*specs)[b].name) s.chosen = s.model == chosen[b];
    std::size_t same = 3;
    for (std::size_t r = 0; r < 3; ++r) {
      bool all = true;
      for (std::size_t b = 0; b < ns; ++b) all = all && runs[r].layout.blocks[b].model == chosen[b];
      if (all) same = r;
    }
    const RunOutput ro = same < 3 ? std::move(runs[same]) : engine.run(chosen);
    result = build_result(ro, o, base, selfcal.get());
    result.summary.comparison = std::move(scores);
  }
  result.summary.model = o.model;
  result.summary.encoder_orders = selfcal ? engine.encoder_orders() : 0;
  result.summary.encoder_choice = encoder_choice_text(o, selfcal.get(), engine.encoder_orders(), choice, enc_notes);
  if (choosing && choice.ok) {
    Json js = Json::object();
    js["method"] = "auto: robust Wald statistic per order against a BIC penalty";
    js["max_orders"] = FitOptions::kMaxAutoEncoderHarmonics;
    js["chosen_orders"] = engine.encoder_orders();
    js["wald"] = choice.wald;
    js["penalty_per_order"] = choice.penalty_per_order;
    result.calibration.extra["encoder_harmonics_selection"] = js.dump();
    result.summary.calibration.extra["encoder_harmonics_selection"] = js.dump();
  }
  if (detail::wants_magnetometer(logs[0], o))
    if (auto m = detail::fit_magnetometer_on_motion(logs, engine, o, result); !m) return std::unexpected(m.error());
  if (o.log)
    for (const auto& w : result.summary.warnings) o.log(w);
  return result;
}

std::string FitSummary::brief() const {
  std::string s = fmt::format("fit {}: model {}, {} log{}, {} rows, {} sensors", to_string(termination),
                              to_string(model), logs, logs == 1 ? "" : "s", rows, calibration.sensors.size());
  if (!time_offsets_s.empty()) {
    s += ", tau";
    for (std::size_t i = 0; i < time_offsets_s.size(); ++i)
      s += fmt::format(" {:+.3f}±{:.3f} ms", time_offsets_s[i] * 1e3,
                       i < time_offset_stddev_s.size() ? time_offset_stddev_s[i] * 1e3 : 0.0);
  }
  if (repeated_rows) s += fmt::format(", {} repeated IMU rows dropped", repeated_rows);
  if (saturated) s += fmt::format(", {} saturated samples dropped", saturated);
  if (settling) s += fmt::format(", {} settling rows dropped", settling);
  if (downweighted) s += fmt::format(", {} residuals down-weighted", downweighted);
  if (!message.empty()) s += " (" + message + ")";
  return s;
}

std::string FitSummary::full() const {
  std::string s = brief() + "\n";
  for (const auto& w : warnings) s += "warning: " + w + "\n";
  if (!comparison.empty()) s += model_comparison_table(*this) + "\n";
  s += fit_table(*this);
  if (magnetometer) s += "\n" + magnetometer->full();
  return s;
}

}  // namespace imucal
