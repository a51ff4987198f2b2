// Magnetometer on the gimbal, closed form (mag_fit.hpp).

#include <fmt/format.h>
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <imucal/kinematics.hpp>
#include <imucal/mag_fit.hpp>
#include <imucal/sensors.hpp>
#include <nlohmann/json.hpp>

#include "json_text.hpp"

namespace imucal {

std::string MagFitOptions::validate() const {
  const SensorInfo* info = find_sensor(sensor);
  if (!info || info->kind != SensorKind::mag) return "'" + sensor + "' is not a magnetometer (expected comp)";
  if (field_uT && (!(*field_uT > 0) || !std::isfinite(*field_uT))) return "the field strength must be > 0 uT";
  if (!(trim_start_s >= 0) || !(trim_end_s >= 0)) return "trim times must be >= 0";
  return reference.validate();
}

double heading_in_base_rad(const Eigen::Vector3d& x, double outer_rad, double inner_rad) {
  const Eigen::Vector3d w = C_inner_base(outer_rad, inner_rad).transpose() * x;
  return std::atan2(w.y(), w.x());
}

namespace {

constexpr double kMinObservability = 1e-3;
constexpr std::size_t kMinSamples = 50;

Eigen::Vector3d any_perpendicular(const Eigen::Vector3d& v) {
  const Eigen::Vector3d a = std::abs(v.x()) < 0.9 * v.norm() ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return v.cross(a).normalized();
}

}  // namespace

Result<MagFitResult> fit_magnetometer(const Motion& motion, std::span<const Eigen::Vector3d> raw,
                                      const MagFitOptions& o) {
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("fit_magnetometer: " + err);
  if (raw.size() != motion.size()) throw std::invalid_argument("fit_magnetometer: raw and motion sizes differ");
  std::vector<std::size_t> k;
  k.reserve(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i)
    if (raw[i].allFinite()) k.push_back(i);
  if (k.size() < kMinSamples)
    return fail(Errc::invalid_data, "too few magnetometer samples (" + std::to_string(k.size()) + ")");
  const auto N = static_cast<double>(k.size());
  const double F = o.field_uT.value_or(1.0);
  const std::string unit = o.field_uT ? "uT" : "normalised";

  // Centre the raw values: G stays well conditioned whatever the hard iron.
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (auto i : k) c += raw[i];
  c /= N;

  Eigen::Matrix4d G = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 4, 3> H[3];
  for (auto& h : H) h.setZero();
  std::vector<Eigen::Matrix3d> C(k.size());
  for (std::size_t j = 0; j < k.size(); ++j) {
    const auto& s = motion.state[k[j]];
    C[j] = C_inner_base(s.outer_rad, s.inner_rad);
    Eigen::Vector4d phi;
    phi << raw[k[j]] - c, 1.0;
    G.selfadjointView<Eigen::Upper>().rankUpdate(phi);
    for (int i = 0; i < 3; ++i) H[i].noalias() += phi * C[j].row(i);
  }
  G = G.selfadjointView<Eigen::Upper>();
  const Eigen::LDLT<Eigen::Matrix4d> Gs(G);
  if (Gs.info() != Eigen::Success || !(Gs.rcond() > 1e-14))
    return fail(Errc::invalid_data, "the magnetometer readings do not vary (is the sensor connected?)");
  Eigen::Matrix3d Q = N * Eigen::Matrix3d::Identity();
  for (const auto& h : H) Q -= h.transpose() * Gs.solve(h);
  Q = 0.5 * (Q + Q.transpose());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(Q);
  Eigen::Vector3d m = F * eig.eigenvectors().col(0);

  const auto solve_map = [&](const Eigen::Vector3d& mw) {
    Eigen::Matrix<double, 3, 4> W;
    for (int i = 0; i < 3; ++i) W.row(i) = Gs.solve(H[i] * mw).transpose();
    return W;
  };
  Eigen::Matrix<double, 3, 4> W = solve_map(m);
  const bool flip = o.right_handed ? W.leftCols<3>().determinant() < 0 : W.leftCols<3>().determinant() > 0;
  if (flip) {
    m = -m;
    W = -W;
  }
  AffineModel map;
  map.M = W.leftCols<3>();
  map.b = W.col(3) - map.M * c;

  MagFitResult out;
  MagFitSummary& sum = out.summary;
  sum.unit = unit;
  sum.samples = k.size();
  sum.observability = eig.eigenvalues()[1] / N;
  if (sum.observability < kMinObservability)
    sum.warnings.push_back(fmt::format(
        "the motion leaves the field direction nearly undetermined (observability {:.2e}); turn both gimbal axes",
        sum.observability));

  // Residuals and the joint covariance of (M, b, 2 tangent angles of m).
  const Eigen::Vector3d t1 = any_perpendicular(m), t2 = m.normalized().cross(t1);
  Eigen::Matrix<double, 3, 2> T;
  T << t1, t2;
  T *= F;
  Eigen::Matrix<double, 14, 14> JtJ = Eigen::Matrix<double, 14, 14>::Zero();
  Eigen::Vector3d ss = Eigen::Vector3d::Zero(), sa = Eigen::Vector3d::Zero();
  for (std::size_t j = 0; j < k.size(); ++j) {
    const Eigen::Vector3d y = raw[k[j]];
    const Eigen::Vector3d e = map.apply(y) - C[j] * m;
    ss += e.cwiseAbs2();
    sa += e.cwiseAbs();
    const Eigen::Matrix<double, 3, 2> Jm = -C[j] * T;
    Eigen::Matrix<double, 3, 14> J = Eigen::Matrix<double, 3, 14>::Zero();
    for (int i = 0; i < 3; ++i) {
      J.block<1, 3>(i, 3 * i) = (y - c).transpose();  // centred: better conditioned, same covariance of M
      J(i, 9 + i) = 1.0;
    }
    J.rightCols<2>() = Jm;
    JtJ.selfadjointView<Eigen::Upper>().rankUpdate(J.transpose());
  }
  JtJ = JtJ.selfadjointView<Eigen::Upper>();
  const double dof = 3 * N - 14;
  const double sigma2 = ss.sum() / dof;
  const Eigen::Matrix<double, 14, 14> cov = sigma2 * JtJ.ldlt().solve(Eigen::Matrix<double, 14, 14>::Identity());
  // b_reported = b_centred − M·c: its variance picks up M's.
  Eigen::Matrix<double, 12, 14> D = Eigen::Matrix<double, 12, 14>::Zero();
  D.leftCols<12>().setIdentity();
  for (int i = 0; i < 3; ++i) D.block<1, 3>(9 + i, 3 * i) = -c.transpose();
  const Eigen::Matrix<double, 12, 1> sd = (D * cov * D.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
  const Eigen::Matrix3d cov_m = T * cov.bottomRightCorner<2, 2>() * T.transpose();

  SensorCalibration& cal = out.calibration;
  cal.kind = SensorKind::mag;
  cal.unit = unit;
  cal.model = "affine";
  cal.map = map;
  cal.samples = k.size();
  cal.residual.rms = (ss / N).cwiseSqrt();
  cal.residual.mean_abs = sa / N;
  nlohmann::ordered_json jf = detail::vector_json(m);
  cal.extra["field_base"] = jf.dump();
  nlohmann::ordered_json jsd;
  jsd["matrix"] = {{sd[0], sd[1], sd[2]}, {sd[3], sd[4], sd[5]}, {sd[6], sd[7], sd[8]}};
  jsd["offset"] = {sd[9], sd[10], sd[11]};
  jsd["field_base"] = detail::vector_json(cov_m.diagonal().cwiseMax(0.0).cwiseSqrt());
  cal.extra["stddev"] = jsd.dump();
  cal.extra["field_norm"] = nlohmann::ordered_json(F).dump();

  out.field_base = m;
  sum.field_base = m;
  sum.field_base_stddev = cov_m.diagonal().cwiseMax(0.0).cwiseSqrt();
  sum.field_dip_rad = std::atan2(-m.z(), std::hypot(m.x(), m.y()));
  sum.field_heading_rad = std::atan2(m.y(), m.x());
  sum.residual_rms = std::sqrt(ss.sum() / (3 * N));
  sum.termination = Termination::converged;
  sum.message = "closed form";
  sum.calibration = cal;
  if (o.log) o.log(sum.brief());
  return out;
}

Result<MagFitResult> fit_magnetometer(const RunLog& log, const MagFitOptions& o) {
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("fit_magnetometer: " + err);
  const SensorInfo* info = find_sensor(o.sensor);
  if (!log.has_sensor(o.sensor)) return fail(Errc::invalid_data, "the log has no sensor '" + o.sensor + "'");
  auto motion = reference_motion(log, o.reference);
  if (!motion) return std::unexpected(motion.error());
  const RunLog::Column* cols[3] = {&log.at(info->columns[0]), &log.at(info->columns[1]), &log.at(info->columns[2])};
  const RunLog::Column* index = log.find("imu_data_index");
  const double t_first = motion->t_s.front() + o.trim_start_s, t_last = motion->t_s.back() - o.trim_end_s;
  std::vector<Eigen::Vector3d> raw(motion->size(), Eigen::Vector3d::Constant(std::nan("")));
  std::size_t saturated = 0, repeated = 0;
  for (std::size_t j = 0; j < motion->size(); ++j) {
    const std::size_t row = motion->row[j];
    if (motion->t_s[j] < t_first || motion->t_s[j] > t_last) continue;
    if (o.drop_repeated_imu_samples && index && row > 0 && (*index)[row] == (*index)[row - 1]) {
      ++repeated;
      continue;
    }
    const Eigen::Vector3d y((*cols[0])[row], (*cols[1])[row], (*cols[2])[row]);
    if (!y.allFinite()) continue;
    if (o.exclude_saturated && (y.minCoeff() <= -2048 || y.maxCoeff() >= 2047)) {
      ++saturated;
      continue;
    }
    raw[j] = y;
  }
  auto r = fit_magnetometer(*motion, raw, o);
  if (!r) return r;
  r->summary.saturated = saturated;
  r->summary.repeated = repeated;
  if (saturated > 0) r->summary.warnings.push_back(fmt::format("{} saturated magnetometer samples dropped", saturated));
  return r;
}

std::string MagFitSummary::brief() const {
  return fmt::format(
      "magnetometer: {} ({} samples); field in W ({:.3f}, {:.3f}, {:.3f}) {}, |m| {:.3f}, dip {:.2f} deg, "
      "heading {:.2f} deg; residual rms {:.4g} {}",
      to_string(termination), samples, field_base.x(), field_base.y(), field_base.z(), unit, field_base.norm(),
      field_dip_rad * kRadToDeg, field_heading_rad * kRadToDeg, residual_rms, unit);
}

std::string MagFitSummary::full() const {
  std::string s = brief() + "\n";
  const auto& c = calibration;
  s += fmt::format("\ncomp ({}): calibrated = M·raw + b, into S; angles in deg\n", unit);
  for (int i = 0; i < 3; ++i)
    s += fmt::format("  M[{}] = {:14.7e} {:14.7e} {:14.7e}   b = {:10.4f}\n", i, c.map.M(i, 0), c.map.M(i, 1),
                     c.map.M(i, 2), c.map.b[i]);
  const AffineDecomposition d = decompose(c.map.M);
  s += fmt::format(
      "  scale {:.6g} {:.6g} {:.6g} {}/count; non-orthogonality {:.4f} {:.4f} {:.4f}; "
      "mounting (Euler xyz) {:.3f} {:.3f} {:.3f}\n",
      d.scale[0], d.scale[1], d.scale[2], unit, d.nonorthogonality_rad[0] * kRadToDeg,
      d.nonorthogonality_rad[1] * kRadToDeg, d.nonorthogonality_rad[2] * kRadToDeg,
      d.mount_euler_xyz_rad[0] * kRadToDeg, d.mount_euler_xyz_rad[1] * kRadToDeg, d.mount_euler_xyz_rad[2] * kRadToDeg);
  s += fmt::format("  field stddev ({:.2g}, {:.2g}, {:.2g}) {}; observability {:.3f}\n", field_base_stddev.x(),
                   field_base_stddev.y(), field_base_stddev.z(), unit, observability);
  s += fmt::format("  residual rms per axis {:.4g} {:.4g} {:.4g} {}\n", c.residual.rms.x(), c.residual.rms.y(),
                   c.residual.rms.z(), unit);
  return s;
}

}  // namespace imucal
